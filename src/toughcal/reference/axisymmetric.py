"""Net pressure of an axisymmetric (penny-shaped) crack from its opening profile.

The axisymmetric elasticity integral (docs/physics.md section 2; e.g. Savitski and Detournay 2002):

    p(rho) = -(E' / (2 pi R)) PV Int_0^1 M(rho, s) dw/ds ds,

    M(rho, s) = K(s^2/rho^2)/rho + rho E(s^2/rho^2)/(s^2 - rho^2)   (s < rho)
              = s E(rho^2/s^2)/(s^2 - rho^2)                        (s > rho),

with K, E the complete elliptic integrals of parameter m. Near s = rho the kernel behaves as
``1/(2 (s - rho)) - ln|s - rho|/(4 rho)``: a Cauchy principal value plus a logarithmic
singularity. The opening slope dw/ds is moreover singular at the tip (``(1 - s)^(delta - 1)``).

Quadrature: the interval is cut into a part symmetric about rho, ``s = rho +- e`` with
``0 < e < min(rho, 1 - rho)``, where the two Cauchy halves are added node by node and cancel
exactly (leaving only the integrable logarithm), and the rest of [0, 1]. Each part is integrated
with a tanh-sinh (double-exponential) rule, which is exponentially convergent for integrands
analytic inside the interval whatever their algebraic or logarithmic endpoint singularities.
All distances to the singular points (s - rho, 1 - s) are formed without cancellation.
On the K-vertex width (uniform pressure) and on w = (1 - rho^2)^(3/2) (pressure
``(3 pi E'/16)(1 - 3 rho^2/2)``, Sneddon) the default rule is exact to ~1e-14 in the bulk.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
from scipy import special

from toughcal.validation import InputError

__all__ = ["tanh_sinh_rule", "ring_kernel", "net_pressure_from_opening_slope"]

#: Opening slope dw/ds (for R = 1) as a function of ``(s, one_minus_s)`` arrays; its result may
#: carry extra leading dimensions (for instance one per time) that broadcast against the nodes.
OpeningSlope = Callable[[np.ndarray, np.ndarray], np.ndarray]


@lru_cache(maxsize=8)
def tanh_sinh_rule(step: float = 1.0 / 16.0, extent: float = 4.0):
    """Tanh-sinh nodes on (0, 1): ``(x, 1 - x, weights)``, each of shape (n,).

    ``x = (1 + tanh(pi/2 sinh t))/2`` for ``t = -extent .. extent`` in steps of ``step``; the
    complement ``1 - x`` is computed directly, so nodes within 1e-60 of an end keep their
    distance to it. ``extent = 4`` puts the outermost nodes ~1e-37 from the ends, so that the
    neglected end pieces of an ``x^(-1/2)`` singularity are below 1e-18.
    """
    t = np.arange(-extent, extent + 0.5 * step, step)
    u = 0.5 * np.pi * np.sinh(t)
    x = special.expit(2.0 * u)
    complement = special.expit(-2.0 * u)
    weights = step * np.pi * np.cosh(t) * x * complement  # dx/dt = (pi/4) cosh t sech^2 u
    for array in (x, complement, weights):
        array.setflags(write=False)
    return x, complement, weights


def ring_kernel(rho, s, s_minus_rho) -> np.ndarray:
    """The kernel ``M(rho, s)`` of the axisymmetric elasticity integral.

    ``rho`` in (0, 1], ``s`` in [0, 1] and the signed distance ``s_minus_rho`` (passed separately
    so that it is exact close to the singularity; it must not be 0) broadcast together.
    """
    rho, s, d = np.broadcast_arrays(
        np.asarray(rho, dtype=float), np.asarray(s, dtype=float), np.asarray(s_minus_rho, float)
    )
    out = np.empty(rho.shape)
    outer = d > 0.0  # s > rho: parameter rho^2/s^2
    r, ss, dd = rho[outer], s[outer], d[outer]
    complement = dd * (ss + r) / ss**2  # 1 - rho^2/s^2
    out[outer] = ss * special.ellipe(1.0 - complement) / (dd * (ss + r))
    inner = ~outer  # s < rho: parameter s^2/rho^2
    r, ss, dd = rho[inner], s[inner], -d[inner]
    complement = dd * (r + ss) / r**2  # 1 - s^2/rho^2
    out[inner] = special.ellipkm1(complement) / r - r * special.ellipe(1.0 - complement) / (
        dd * (r + ss)
    )
    return out


def _interior_pressure(rho: np.ndarray, slope: OpeningSlope, rule) -> np.ndarray:
    """Dimensionless pressure at 0 < rho < 1; rho has shape (n,)."""
    x, complement, weights = rule
    r = rho[:, None]
    half_width = np.minimum(r, 1.0 - r)
    e = half_width * x
    e_complement = half_width * complement  # half_width - e, exact near the outer end
    # Symmetric part: s = rho + e and s = rho - e, Cauchy halves cancel node by node.
    s_plus = r + e
    one_minus_s_plus = (1.0 - r - half_width) + e_complement
    s_minus = (r - half_width) + e_complement
    one_minus_s_minus = (1.0 - r) + e
    symmetric = ring_kernel(r, s_plus, e) * slope(s_plus, one_minus_s_plus) + ring_kernel(
        r, s_minus, -e
    ) * slope(s_minus, one_minus_s_minus)
    part_symmetric = np.sum(symmetric * (weights * half_width), axis=-1)
    # Remainder: [2 rho, 1] for rho < 1/2, [0, 2 rho - 1] otherwise.
    inner_side = r < 0.5
    start = np.where(inner_side, 2.0 * r, 0.0)
    end = np.where(inner_side, 1.0, 2.0 * r - 1.0)
    length = end - start
    s = start + length * x
    one_minus_s = (1.0 - end) + length * complement
    remainder = ring_kernel(r, s, s - r) * slope(s, one_minus_s)
    part_remainder = np.sum(remainder * (weights * length), axis=-1)
    return -(part_symmetric + part_remainder) / (2.0 * np.pi)


def _centre_pressure(slope: OpeningSlope, rule) -> np.ndarray:
    """p(0) = -(1/4) Int_0^1 w'(s)/s ds (the kernel at rho = 0 is pi/(2 s))."""
    x, complement, weights = rule
    return -0.25 * np.sum(slope(x, complement) / x * weights, axis=-1)


def net_pressure_from_opening_slope(
    rho, opening_slope: OpeningSlope, *, step: float = 1.0 / 16.0
) -> np.ndarray:
    """Dimensionless net pressure ``p R / E'`` at ``rho`` (in [0, 1)) of an opening profile.

    ``opening_slope(s, one_minus_s)`` returns dw/ds of the opening ``w(s)/R`` at ``s = r/R``;
    both arguments arrive with shape (n_rho, n_nodes) and the result may carry leading
    dimensions ``L`` (e.g. one per time), so the output has shape ``L + rho.shape``. Multiply by
    ``E'`` (and use w/R) to get Pa. At rho = 0 the value is finite only if w'(0) = 0 (otherwise
    the integral is log-divergent; the caller must treat that case). Compression of the crack
    faces (fluid pushing them apart) is positive.
    """
    rho = np.asarray(rho, dtype=float)
    if rho.size and (not np.all(np.isfinite(rho)) or rho.min() < 0.0 or rho.max() >= 1.0):
        raise InputError("rho", rho, "must be in [0, 1) for the pressure integral")
    rule = tanh_sinh_rule(step)
    flat = rho.reshape(-1)
    interior = flat > 0.0
    pieces = {}
    if np.any(interior):
        pieces["interior"] = _interior_pressure(flat[interior], opening_slope, rule)
    if np.any(~interior):
        pieces["centre"] = _centre_pressure(
            lambda s, oms: opening_slope(s[None, :], oms[None, :])[..., 0, :], rule
        )
    lead = next(iter(pieces.values())).shape[:-1] if "interior" in pieces else None
    if lead is None:
        lead = pieces["centre"].shape
    out = np.empty(lead + flat.shape)
    if "interior" in pieces:
        out[..., interior] = pieces["interior"]
    if "centre" in pieces:
        out[..., ~interior] = pieces["centre"][..., None]
    return out.reshape(lead + rho.shape)
