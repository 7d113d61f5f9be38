"""Reference solutions for a radial (penny-shaped) hydraulic fracture driven at a constant rate.

Three solutions share one interface (docs/physics.md section 2):

* :class:`KVertex` -- toughness-dominated vertex, exact (Savitski and Detournay 2002, Int. J.
  Solids Struct. 39:6311; the uniform-pressure penny crack of Sneddon 1946 at K_I = K_Ic).
* :class:`MVertex` -- viscosity-dominated vertex, zero-order solution of Savitski and Detournay
  (2002) with their published coefficients.
* :class:`DontsovSolution` -- the approximate solution of Dontsov (2016), R. Soc. Open Sci.
  3:160737, valid across the M-K transition and with Carter leak-off (M~, K~), to about 1%.

Every method is vectorised over time: ``time`` is a scalar or a 1-D array of times (s, > 0) and
``rho = r/R`` a scalar or a 1-D array in [0, 1]. Profile methods return shape ``(len(time),
len(rho))`` when both are arrays, ``(len(time),)`` or ``(len(rho),)`` when one of them is a scalar,
and a float when both are. Net pressures are fluid pressure minus the confining stress
(positive opens the crack). All quantities are SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from scipy import special

from toughcal.materials import (
    Case,
    log_leak_off_parameter,
    log_transition_time,
    plane_strain_modulus,
    scaled_leak_off,
    scaled_toughness,
    scaled_viscosity,
)
from toughcal.reference.axisymmetric import net_pressure_from_opening_slope
from toughcal.reference.tip import tip_function
from toughcal.validation import InputError, SolverError

if TYPE_CHECKING:  # the annotations only; the module loads it on first use (see _spline)
    from scipy.interpolate import CubicSpline

__all__ = [
    "solution_fields",
    "PRESSURE_SAMPLE_RHO",
    "K_VERTEX_RADIUS_COEFFICIENT",
    "K_VERTEX_OPENING_COEFFICIENT",
    "K_VERTEX_PRESSURE_COEFFICIENT",
    "M_VERTEX_RADIUS_COEFFICIENT",
    "LEAK_OFF_VERTEX_RADIUS_COEFFICIENT",
    "LEAK_OFF_TOUGHNESS_VERTEX_OPENING_COEFFICIENT",
    "SUPPORTED_MAGNITUDES",
    "check_supported_case",
    "RadialState",
    "RadialSolution",
    "DontsovParameters",
    "KVertex",
    "MVertex",
    "DontsovSolution",
    "REFERENCE_SOLUTIONS",
    "reference_solution",
    "m_vertex_opening_shape",
    "m_vertex_opening_shape_slope",
    "m_vertex_pressure_shape",
    "opening_shape_integral",
    "leak_off_vertex_radius",
    "leak_off_toughness_vertex_opening",
]

#: rho at which a solution's "net pressure at the injection point" is sampled: the M and Dontsov
#: pressure profiles are log-singular at rho = 0 (docs/physics.md section 2).
PRESSURE_SAMPLE_RHO = 0.1

#: K vertex: R = (3/(sqrt(2) pi))^(2/5) (E' Q0 t/K')^(2/5) ~ 0.8546 (...)^(2/5).
K_VERTEX_RADIUS_COEFFICIENT = (3.0 / (math.sqrt(2.0) * math.pi)) ** 0.4
#: K vertex: w(0) = (3/(8 pi))^(1/5) (K'^4 Q0 t/E'^4)^(1/5) ~ 0.6537 (...)^(1/5).
K_VERTEX_OPENING_COEFFICIENT = (3.0 / (8.0 * math.pi)) ** 0.2
#: K vertex: p = (pi/8) (pi/12)^(1/5) (K'^6/(E' Q0 t))^(1/5) ~ 0.3004 (...)^(1/5).
K_VERTEX_PRESSURE_COEFFICIENT = (math.pi / 8.0) * (math.pi / 12.0) ** 0.2
#: M vertex (Savitski and Detournay 2002): R = 0.6955 L_m.
M_VERTEX_RADIUS_COEFFICIENT = 0.6955
# Savitski and Detournay (2002) zero-order M-vertex coefficients (published values).
_M_OPENING_A = (math.sqrt(70.0) / 3.0) * 0.6846
_M_OPENING_B = (4.0 * math.sqrt(5.0) / 9.0) * 0.07098
_M_OPENING_LOG = 0.09269 * 8.0 / math.pi
_M_PRESSURE_A, _M_PRESSURE_OMEGA, _M_PRESSURE_LOG = 0.3581, 2.479, 0.09269
#: Leak-off vertices M~ and K~ (storage negligible, R ~ t^(1/4)):
#: R = sqrt(2)/pi (Q0^2 t/C'^2)^(1/4).
LEAK_OFF_VERTEX_RADIUS_COEFFICIENT = math.sqrt(2.0) / math.pi
#: K~ vertex: w(0) = 0.4744 (K'^8 Q0^2 t/(E'^8 C'^2))^(1/8), elliptic profile.
LEAK_OFF_TOUGHNESS_VERTEX_OPENING_COEFFICIENT = math.sqrt(LEAK_OFF_VERTEX_RADIUS_COEFFICIENT / 2.0)

_LOG_2PI = math.log(2.0 * math.pi)
_LOG_2 = math.log(2.0)


# ============================================================================ shared machinery


@dataclass(frozen=True, eq=False)
class RadialState:
    """A reference solution at a series of times (all arrays of shape (n_times,), SI units).

    ``net_pressure_at_injection`` is sampled at rho = 0.1 (:data:`PRESSURE_SAMPLE_RHO`);
    ``alpha = d ln R / d ln t`` (4/9 at the M vertex, 2/5 at K, 1/4 at M~ and K~);
    ``efficiency`` is the fraction of the injected volume stored in the fracture.
    """

    time: np.ndarray
    tau: np.ndarray
    radius: np.ndarray
    opening_at_injection: np.ndarray
    net_pressure_at_injection: np.ndarray
    front_velocity: np.ndarray
    efficiency: np.ndarray
    alpha: np.ndarray


#: Magnitudes of E', mu', K', C' (when not 0), Q0 and t (SI) the reference solutions support:
#: far wider than any physical case, and narrow enough that every output (R, w, p, V, and the
#: logarithms of t_mk and phi) stays a normal double. Checked by tests/test_properties.py over
#: the whole range.
SUPPORTED_MAGNITUDES = (1e-100, 1e100)
#: Times at which a solution may be evaluated (s): wider than a case's final time, so that the
#: events of a run that ends at 1e-100 s still have a reference. Everything is computed in
#: logarithms; with the parameters inside SUPPORTED_MAGNITUDES every output stays finite.
EVALUATION_TIMES = (1e-300, 1e300)
_SUPPORTED_TEXT = "(the range the reference solutions support)"


def check_supported_case(case: Case) -> Case:
    """Refuse a case whose scaled groups leave :data:`SUPPORTED_MAGNITUDES` (InputError)."""
    if not isinstance(case, Case):
        raise InputError("case", case, "must be a toughcal.materials.Case")
    low, high = SUPPORTED_MAGNITUDES
    groups = (
        ("plane_strain_modulus", plane_strain_modulus(case.rock), "Pa"),
        ("scaled_viscosity", scaled_viscosity(case.fluid), "Pa s"),
        ("scaled_toughness", scaled_toughness(case.rock), "Pa m^1/2"),
        ("injection_rate", case.injection.injection_rate, "m^3/s"),
        ("time", case.time, "s"),
    )
    leak_off = scaled_leak_off(case.fluid)
    if leak_off != 0.0:
        groups += (("scaled_leak_off", leak_off, "m/s^1/2"),)
    for parameter, value, unit in groups:
        if not low <= value <= high:
            raise InputError(
                parameter, value, f"must be in [{low:g}, {high:g}] {unit} {_SUPPORTED_TEXT}"
            )
    return case


def _float_array(parameter: str, value, numbers: str, vector: str) -> np.ndarray:
    """``value`` as a float array of at most one dimension, else an InputError: "must be a
    number or an array of <numbers>", "must be a scalar or a 1-D array <vector>"."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(parameter, value, f"must be a number or an array of {numbers}") from None
    if array.ndim > 1:
        raise InputError(parameter, value, f"must be a scalar or a 1-D array {vector}")
    return array


def _time_array(time) -> tuple[np.ndarray, bool]:
    """Times as a 1-D float array (and whether a scalar was given); refuses bad values."""
    array = _float_array("time", time, "numbers (s)", "of times (s)")
    if not np.all(np.isfinite(array)) or np.any(array <= 0.0):
        raise InputError("time", time, "must be finite and > 0 s")
    low, high = EVALUATION_TIMES
    if np.any(array < low) or np.any(array > high):
        raise InputError("time", time, f"must be in [{low:g}, {high:g}] s {_SUPPORTED_TEXT}")
    return np.atleast_1d(array), array.ndim == 0


def _rho_array(rho) -> tuple[np.ndarray, bool]:
    """rho = r/R as a 1-D float array in [0, 1] (and whether a scalar was given)."""
    array = _float_array("rho", rho, "numbers in [0, 1]", "in [0, 1]")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0) or np.any(array > 1.0):
        raise InputError("rho", rho, "must be in [0, 1]")
    return np.atleast_1d(array), array.ndim == 0


def _shape_profile(values: np.ndarray, time_scalar: bool, rho_scalar: bool):
    """(n_t, n_rho) -> the documented broadcast shape."""
    if time_scalar and rho_scalar:
        return float(values[0, 0])
    if time_scalar:
        return values[0]
    if rho_scalar:
        return values[:, 0]
    return values


def _exp_or_limit(log_values: np.ndarray) -> np.ndarray:
    """exp of an array of logarithms, inf/0 (without warnings) where it over/underflows."""
    with np.errstate(over="ignore", under="ignore"):
        return np.exp(log_values)


def _shape_series(values: np.ndarray, time_scalar: bool):
    return float(values[0]) if time_scalar else values


class RadialSolution:
    """The interface shared by the radial reference solutions.

    Subclasses implement the ``_...`` methods on validated 1-D arrays (times > 0 s, rho in
    [0, 1]); the public methods check the inputs and shape the outputs.
    """

    #: Short name (registry key) and the published source.
    kind = ""
    source = ""

    def __init__(self, case: Case):
        check_supported_case(case)
        self.case = case
        self.plane_strain_modulus = plane_strain_modulus(case.rock)
        self.scaled_viscosity = scaled_viscosity(case.fluid)
        self.scaled_toughness = scaled_toughness(case.rock)
        self.scaled_leak_off = scaled_leak_off(case.fluid)
        self.injection_rate = case.injection.injection_rate
        self.log_transition_time = log_transition_time(case)

    # -- the interface
    def tau(self, time):
        """Dimensionless time tau = t / t_mk (inf or 0 where it leaves the doubles)."""
        t, scalar = _time_array(time)
        return _shape_series(_exp_or_limit(np.log(t) - self.log_transition_time), scalar)

    def radius(self, time):
        """Fracture radius R(t) (m)."""
        t, scalar = _time_array(time)
        return _shape_series(self._radius(t), scalar)

    def opening(self, time, rho):
        """Opening w(t, rho) (m); shape (n_times, n_rho) for arrays (see module docstring)."""
        t, time_scalar = _time_array(time)
        r, rho_scalar = _rho_array(rho)
        return _shape_profile(self._opening(t, r), time_scalar, rho_scalar)

    def net_pressure(self, time, rho):
        """Net pressure p(t, rho) = p_f - sigma0 (Pa); same shapes as :meth:`opening`."""
        t, time_scalar = _time_array(time)
        r, rho_scalar = _rho_array(rho)
        return _shape_profile(self._net_pressure(t, r), time_scalar, rho_scalar)

    def front_velocity(self, time):
        """Front speed V = dR/dt = alpha R/t (m/s)."""
        t, scalar = _time_array(time)
        return _shape_series(self._alpha(t) * self._radius(t) / t, scalar)

    def efficiency(self, time):
        """Fraction of the injected volume stored in the fracture (1 without leak-off)."""
        t, scalar = _time_array(time)
        return _shape_series(self._efficiency(t), scalar)

    def opening_at_injection(self, time):
        """Opening at the injection point, w(t, rho = 0) (m)."""
        t, scalar = _time_array(time)
        return _shape_series(self._opening(t, np.zeros(1))[:, 0], scalar)

    def net_pressure_at_injection(self, time):
        """Net pressure 'at the injection point', sampled at rho = 0.1 (Pa)."""
        t, scalar = _time_array(time)
        return _shape_series(self._net_pressure(t, np.array([PRESSURE_SAMPLE_RHO]))[:, 0], scalar)

    def state(self, time) -> RadialState:
        """All scalar outputs at the given times as a :class:`RadialState` of 1-D arrays."""
        t, _ = _time_array(time)
        radius = self._radius(t)
        alpha = self._alpha(t)
        return RadialState(
            time=t,
            tau=_exp_or_limit(np.log(t) - self.log_transition_time),
            radius=radius,
            opening_at_injection=self._opening(t, np.zeros(1))[:, 0],
            net_pressure_at_injection=self._net_pressure(t, np.array([PRESSURE_SAMPLE_RHO]))[:, 0],
            front_velocity=alpha * radius / t,
            efficiency=self._efficiency(t),
            alpha=alpha,
        )

    # -- to implement
    def _radius(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _opening(self, t: np.ndarray, rho: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _net_pressure(self, t: np.ndarray, rho: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _alpha(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _efficiency(self, t: np.ndarray) -> np.ndarray:
        return np.ones_like(t)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(case={self.case.name!r})"


# ============================================================================ vertices


class KVertex(RadialSolution):
    """Toughness-dominated vertex, exact for a zero-viscosity fluid and zero leak-off.

    Savitski and Detournay (2002): ``R = (3/(sqrt(2) pi))^(2/5) (E' Q0 t/K')^(2/5)``, elliptic
    opening ``w = (3/(8 pi))^(1/5) (K'^4 Q0 t/E'^4)^(1/5) (1 - rho^2)^(1/2)`` and uniform net
    pressure ``p = (pi/8)(pi/12)^(1/5) (K'^6/(E' Q0 t))^(1/5)`` (Sneddon's penny crack at
    K_I = K_Ic). The case's leak-off, if any, is ignored.
    """

    kind = "k-vertex"
    source = "Savitski and Detournay (2002), toughness vertex"

    def _radius(self, t):
        e, k, q = self.plane_strain_modulus, self.scaled_toughness, self.injection_rate
        log_scale = math.log(e) + math.log(q) - math.log(k) + np.log(t)
        return K_VERTEX_RADIUS_COEFFICIENT * np.exp(0.4 * log_scale)

    def _opening(self, t, rho):
        e, k, q = self.plane_strain_modulus, self.scaled_toughness, self.injection_rate
        log_scale = 0.2 * (4.0 * (math.log(k) - math.log(e)) + math.log(q) + np.log(t))
        centre = K_VERTEX_OPENING_COEFFICIENT * np.exp(log_scale)
        return centre[:, None] * np.sqrt((1.0 - rho) * (1.0 + rho))[None, :]

    def _net_pressure(self, t, rho):
        e, k, q = self.plane_strain_modulus, self.scaled_toughness, self.injection_rate
        log_scale = 0.2 * (6.0 * math.log(k) - math.log(e) - math.log(q) - np.log(t))
        uniform = K_VERTEX_PRESSURE_COEFFICIENT * np.exp(log_scale)
        return np.repeat(uniform[:, None], rho.size, axis=1)

    def _alpha(self, t):
        return np.full_like(t, 0.4)


def m_vertex_opening_shape(rho) -> np.ndarray:
    """Savitski and Detournay's zero-order M-vertex opening W(rho) (w = eps_m L_m 0.6955 W).

    ``W = [(sqrt(70)/3) 0.6846 + (4 sqrt(5)/9) 0.07098 (13 rho - 6)] (1 - rho)^(2/3)
    + 0.09269 (8/pi) [(1 - rho^2)^(1/2) - rho arccos(rho)]``; W(0) ~ 1.7220.
    """
    rho = np.asarray(rho, dtype=float)
    one_minus = 1.0 - rho
    return (_M_OPENING_A + _M_OPENING_B * (13.0 * rho - 6.0)) * np.cbrt(one_minus) ** 2 + (
        _M_OPENING_LOG * (np.sqrt(one_minus * (1.0 + rho)) - rho * np.arccos(rho))
    )


def m_vertex_opening_shape_slope(rho, one_minus_rho=None) -> np.ndarray:
    """dW/drho of :func:`m_vertex_opening_shape` (singular as (1 - rho)^(-1/3) at the tip)."""
    rho = np.asarray(rho, dtype=float)
    one_minus = 1.0 - rho if one_minus_rho is None else np.asarray(one_minus_rho, dtype=float)
    cube_root = np.cbrt(one_minus)
    return (
        13.0 * _M_OPENING_B * cube_root**2
        - (2.0 / 3.0) * (_M_OPENING_A + _M_OPENING_B * (13.0 * rho - 6.0)) / cube_root
        - _M_OPENING_LOG * np.arccos(rho)
    )


def m_vertex_pressure_shape(rho) -> np.ndarray:
    """Savitski and Detournay's zero-order M-vertex net pressure Pi(rho) (p = eps_m E' Pi).

    ``Pi = 0.3581 [2.479 - 2/(3 (1 - rho)^(1/3))] - 0.09269 [ln(rho/2) + 1]``; +inf at rho = 0
    and -inf at rho = 1 (returned as such).
    """
    rho = np.asarray(rho, dtype=float)
    out = np.empty(rho.shape)
    inside = (rho > 0.0) & (rho < 1.0)
    r = rho[inside]
    out[inside] = _M_PRESSURE_A * (
        _M_PRESSURE_OMEGA - 2.0 / (3.0 * np.cbrt(1.0 - r))
    ) - _M_PRESSURE_LOG * (np.log(r / 2.0) + 1.0)
    out[rho <= 0.0] = np.inf
    out[rho >= 1.0] = -np.inf
    return out


class MVertex(RadialSolution):
    """Viscosity-dominated vertex, zero-order solution of Savitski and Detournay (2002).

    ``L_m = (E' Q0^3 t^4/mu')^(1/9)``, ``eps_m = (mu'/(E' t))^(1/3)``, ``R = 0.6955 L_m``,
    ``w = eps_m L_m 0.6955 W(rho)`` (so ``w(0) = 1.1977 (mu'^2 Q0^3 t/E'^2)^(1/9)``),
    ``p = eps_m E' Pi(rho)`` (:func:`m_vertex_opening_shape`, :func:`m_vertex_pressure_shape`).
    The truncated W and Pi agree with each other to about 1% in the bulk (the pressure of W
    by the elasticity integral is within 0.9% of Pi for rho in [0.05, 0.8], 2.6% at 0.9).
    The case's leak-off, if any, is ignored.
    """

    kind = "m-vertex"
    source = "Savitski and Detournay (2002), zero-order viscosity vertex"

    def _log_length(self, t):
        e, mu, q = self.plane_strain_modulus, self.scaled_viscosity, self.injection_rate
        return (math.log(e) - math.log(mu) + 3.0 * math.log(q) + 4.0 * np.log(t)) / 9.0

    def _log_strain(self, t):
        return (
            math.log(self.scaled_viscosity) - math.log(self.plane_strain_modulus) - np.log(t)
        ) / 3.0

    def _radius(self, t):
        return M_VERTEX_RADIUS_COEFFICIENT * np.exp(self._log_length(t))

    def _opening(self, t, rho):
        scale = M_VERTEX_RADIUS_COEFFICIENT * np.exp(self._log_length(t) + self._log_strain(t))
        return scale[:, None] * m_vertex_opening_shape(rho)[None, :]

    def _net_pressure(self, t, rho):
        scale = self.plane_strain_modulus * np.exp(self._log_strain(t))
        return scale[:, None] * m_vertex_pressure_shape(rho)[None, :]

    def _alpha(self, t):
        return np.full_like(t, 4.0 / 9.0)


def _leak_off_coefficient(case: Case) -> float:
    check_supported_case(case)
    c_prime = scaled_leak_off(case.fluid)
    if c_prime <= 0.0:
        raise InputError("leak_off", case.fluid.leak_off, "must be > 0 for the leak-off vertices")
    return c_prime


def leak_off_vertex_radius(case: Case, time) -> np.ndarray | float:
    """Radius of the leak-off vertices M~ and K~: ``R = sqrt(2)/pi (Q0^2 t/C'^2)^(1/4)``.

    All the injected fluid has leaked off (Carter): ``Q0 t = (pi^2/2) C' t^(1/2) R^2``.
    """
    c_prime = _leak_off_coefficient(case)
    t, scalar = _time_array(time)
    q = case.injection.injection_rate
    log_value = 0.5 * (math.log(q) - math.log(c_prime)) + 0.25 * np.log(t)
    value = LEAK_OFF_VERTEX_RADIUS_COEFFICIENT * np.exp(log_value)
    return _shape_series(value, scalar)


def leak_off_toughness_vertex_opening(case: Case, time, rho):
    """K~ vertex opening ``0.4744 (K'^8 Q0^2 t/(E'^8 C'^2))^(1/8) (1 - rho^2)^(1/2)`` (m)."""
    c_prime = _leak_off_coefficient(case)
    t, time_scalar = _time_array(time)
    r, rho_scalar = _rho_array(rho)
    log_ratio = math.log(scaled_toughness(case.rock)) - math.log(plane_strain_modulus(case.rock))
    log_scale = (
        8.0 * log_ratio + 2.0 * (math.log(case.injection.injection_rate) - math.log(c_prime))
    ) / 8.0 + np.log(t) / 8.0
    centre = LEAK_OFF_TOUGHNESS_VERTEX_OPENING_COEFFICIENT * np.exp(log_scale)
    values = centre[:, None] * np.sqrt((1.0 - r) * (1.0 + r))[None, :]
    return _shape_profile(values, time_scalar, rho_scalar)


# ============================================================================ Dontsov (2016)


def opening_shape_integral(tip_exponent, shape_exponent) -> np.ndarray:
    """``B0 = 2^(-lambda) Int_0^1 rho (1 - rho)^delta (1 + rho)^lambda drho`` (closed form).

    Equal to ``2^(1+delta) [B0(1/2; lambda+2, 1+delta) - B0(1/2; lambda+1, 2+delta)]`` with the
    upper incomplete beta ``B0(x; a, b) = Int_x^1 u^(a-1) (1-u)^(b-1) du`` (docs/physics.md section
    2),
    evaluated by scipy's regularised incomplete beta. For delta = lambda = 1/2: 2^(-1/2)/3.
    """
    delta = np.asarray(tip_exponent, dtype=float)
    lam = np.asarray(shape_exponent, dtype=float)
    first = special.betainc(delta + 1.0, lam + 2.0, 0.5) * special.beta(delta + 1.0, lam + 2.0)
    second = special.betainc(delta + 2.0, lam + 1.0, 0.5) * special.beta(delta + 2.0, lam + 1.0)
    return 2.0 ** (1.0 + delta) * (first - second)


@dataclass(frozen=True, eq=False)
class DontsovParameters:
    """Internal variables of the Dontsov solution at a series of times (arrays (n_times,)).

    ``toughness_number`` K^ and ``leak_off_number`` C^ are the tip numbers at s = R;
    ``exponent_parameter`` D; the opening is ``w0 (1 - rho)^tip_exponent (1 + rho)^shape_exponent``
    with tip exponent ``delta = (1 + D)/2`` and shape exponent lambda; ``volume_integral`` is the
    B of the global volume balance ``Q0 t = 2 pi R^2 w_a B``. Beyond the table (``in_table``
    False) the values are those at the table's end, continued by the vertex power laws.
    """

    tau: np.ndarray
    alpha: np.ndarray
    toughness_number: np.ndarray
    leak_off_number: np.ndarray
    exponent_parameter: np.ndarray
    tip_exponent: np.ndarray
    shape_exponent: np.ndarray
    volume_integral: np.ndarray
    efficiency: np.ndarray
    in_table: np.ndarray


@dataclass(frozen=True, eq=False)
class _Evaluation:
    """Dimensionless state for given (z, ln C^, alpha): see :func:`_evaluate`."""

    log_toughness_number: np.ndarray
    leak_off_number: np.ndarray
    exponent_parameter: np.ndarray
    tip_function: np.ndarray
    tip_exponent: np.ndarray
    shape_exponent: np.ndarray
    volume_integral: np.ndarray
    efficiency: np.ndarray
    log_tau: np.ndarray
    log_scaled_radius: np.ndarray
    leak_off_residual: np.ndarray


_EFFICIENCY_ITERATIONS = 30


def _shape_exponent(k4: np.ndarray, efficiency: np.ndarray) -> np.ndarray:
    """Dontsov's lambda = 0.487 (1-K^4) eta + 0.397 (1-K^4)(1-eta) + 0.5 K^4."""
    return 0.487 * (1.0 - k4) * efficiency + 0.397 * (1.0 - k4) * (1.0 - efficiency) + 0.5 * k4


def _storage_efficiency(delta, k4, leak):
    """Solve eta = B0(delta, lambda(eta)) / (B0 + leak) by secant steps.

    Returns ``(eta, lambda, B0)`` with B0 evaluated at that lambda and ``eta = B0/(B0 + leak)``.

    The map is a strong contraction (slope ~1e-2) and nearly linear, so two plain steps and
    one or two secant steps reach 1e-14; without leak-off eta = 1 in one step.
    """
    eta_old = np.ones(delta.shape)
    lam = _shape_exponent(k4, eta_old)
    stored = opening_shape_integral(delta, lam)
    eta = stored / (stored + leak)
    if not np.any(leak > 0.0):
        return eta, lam, stored
    residual_old = eta - eta_old
    for _ in range(_EFFICIENCY_ITERATIONS):
        lam = _shape_exponent(k4, eta)
        stored = opening_shape_integral(delta, lam)
        residual = stored / (stored + leak) - eta
        if np.max(np.abs(residual)) < 1e-14:
            return eta + residual, lam, stored
        denominator = residual - residual_old
        safe = np.abs(denominator) > 1e-300
        step = np.where(
            safe, residual * (eta - eta_old) / np.where(safe, denominator, 1.0), -residual
        )
        eta_old, residual_old = eta, residual
        eta = np.clip(eta - step, 0.0, 1.0)
    raise SolverError(
        f"storage efficiency did not converge: residual {np.max(np.abs(residual)):.3e}"
    )


def _evaluate(z, log_leak_off_number, alpha) -> _Evaluation:
    """The Dontsov (2016) relations for given tip numbers and exponent alpha.

    ``z`` parametrises the toughness number, ``K^3 = 1/(1 + exp(-z))``, so that K^ -> 1 keeps its
    precision (``1 - K^3 = 1/(1 + exp(z))``). With ``l = R/L*``, ``L* = mu' E'^3 Q0/K'^4``, the
    tip relation at s = R, ``alpha l^(3/2)/tau = g/K^3``, and the volume balance
    ``l^(5/2) = tau K^/(2 pi B)`` give ``tau = alpha^(5/2) K^9 / ((2 pi B)^(3/2) g^(5/2))`` and
    ``l = alpha K^4/(2 pi B g)`` (so R = l^/(16 phi) L* with l^ = C^4 g^2/K^10, docs/physics.md
    section 2), and the leak-off number obeys ``C^4 2 pi B g^3 = 16 phi alpha K^14``, whose log
    residual (without ln phi) is ``leak_off_residual``. The storage efficiency and lambda are
    solved together (lambda depends on the efficiency, which depends on B).
    """
    z = np.asarray(z, dtype=float)
    log_c = np.asarray(log_leak_off_number, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    z, log_c, alpha = np.broadcast_arrays(z, log_c, alpha)
    log_k = -np.logaddexp(0.0, -z) / 3.0
    c = np.exp(log_c)
    g, d = tip_function(log_k, c)
    delta = 0.5 * (1.0 + d)
    k4 = np.exp(4.0 * log_k)
    leak = c * alpha**1.5 * special.beta(2.0 * alpha, 1.5)
    efficiency, lam, stored = _storage_efficiency(delta, k4, leak)
    big_b = stored + leak
    log_b = np.log(big_b) + _LOG_2PI
    log_g = np.log(g)
    log_alpha = np.log(alpha)
    log_tau = 2.5 * log_alpha + 9.0 * log_k - 1.5 * log_b - 2.5 * log_g
    log_radius = log_alpha + 4.0 * log_k - log_b - log_g
    with np.errstate(invalid="ignore"):
        residual = 4.0 * log_c + log_b + 3.0 * log_g - 14.0 * log_k - math.log(16.0) - log_alpha
    return _Evaluation(
        log_toughness_number=log_k,
        leak_off_number=c,
        exponent_parameter=d,
        tip_function=g,
        tip_exponent=delta,
        shape_exponent=lam,
        volume_integral=big_b,
        efficiency=efficiency,
        log_tau=log_tau,
        log_scaled_radius=log_radius,
        leak_off_residual=residual,
    )


def _derivative(values: np.ndarray, step: float) -> np.ndarray:
    """Fourth-order finite differences on a uniform grid (one-sided at the two ends)."""
    f = values
    d = np.empty_like(f)
    d[2:-2] = (f[:-4] - 8.0 * f[1:-3] + 8.0 * f[3:-1] - f[4:]) / (12.0 * step)
    d[0] = (-25.0 * f[0] + 48.0 * f[1] - 36.0 * f[2] + 16.0 * f[3] - 3.0 * f[4]) / (12.0 * step)
    d[1] = (-3.0 * f[0] - 10.0 * f[1] + 18.0 * f[2] - 6.0 * f[3] + f[4]) / (12.0 * step)
    d[-1] = (25.0 * f[-1] - 48.0 * f[-2] + 36.0 * f[-3] - 16.0 * f[-4] + 3.0 * f[-5]) / (
        12.0 * step
    )
    d[-2] = (3.0 * f[-1] + 10.0 * f[-2] - 18.0 * f[-3] + 6.0 * f[-4] - f[-5]) / (12.0 * step)
    return d


@dataclass(frozen=True, eq=False)
class _TransitionTable:
    """alpha(tau) and the solution's path, tabulated for one leak-off parameter phi."""

    log_phi: float
    log_tau: np.ndarray
    alpha: np.ndarray
    z: np.ndarray
    log_leak_off_number: np.ndarray
    valid_log_tau: tuple[float, float]
    passes: int
    last_change: float
    alpha_spline: CubicSpline
    z_spline: CubicSpline
    leak_off_spline: CubicSpline | None

    @property
    def leak_off(self) -> bool:
        return self.log_phi > -math.inf


_GRID_STEP = 0.2  # of the path parameter (z or ln C^): alpha to ~1e-7 with 4th-order differences
_ALPHA_TOLERANCE = 1e-8  # below the ~1e-7 discretisation error of alpha
_MAX_PASSES = 40
#: The solver's range of tau without leak-off (docs/physics.md section 2); the vertex power laws
#: continue the solution outside it.
VALID_LOG_TAU = (math.log(1e-30), math.log(1e30))
_MARGIN = math.log(10.0)  # the table reaches one decade beyond the range it serves


def _leak_off_range(log_phi: float) -> tuple[float, float]:
    """tau range to tabulate with leak-off: deep into M at the start and into K~ at the end."""
    low = min(VALID_LOG_TAU[0], math.log(1e-6 * 7.41e-6) - (9.0 / 14.0) * log_phi)
    high = max(
        VALID_LOG_TAU[1],
        math.log(1e6 * 4.81e2) - (5.0 / 6.0) * log_phi,
        math.log(1e6 * 2.01e11) + 0.5 * log_phi,
    )
    return low, high


def _fixed_point(parameter: np.ndarray, solve_path, log_phi: float):
    """Iterate alpha = d ln R/d ln t along the path (about five to fifteen passes)."""
    alpha = np.full(parameter.shape, 4.0 / 9.0)
    state = None
    for passes in range(1, _MAX_PASSES + 1):
        state = solve_path(alpha, state)
        updated = _derivative(state.log_scaled_radius, _GRID_STEP) / _derivative(
            state.log_tau, _GRID_STEP
        )
        change = float(np.max(np.abs(updated - alpha)))
        alpha = updated
        if not np.all(np.isfinite(alpha)):
            raise SolverError(f"Dontsov alpha table (ln phi = {log_phi:g}) became non-finite")
        if change < _ALPHA_TOLERANCE:
            return alpha, solve_path(alpha, state), passes, change
    raise SolverError(
        f"Dontsov alpha table (ln phi = {log_phi:g}) did not converge in {_MAX_PASSES} passes: "
        f"last change of alpha {change:.3e} (tolerance {_ALPHA_TOLERANCE:g})"
    )


def _solve_toughness_on_path(log_c: np.ndarray, alpha: np.ndarray, log_phi: float, start):
    """For each ln C^ find z with leak_off_residual = ln phi (bisection, then Newton)."""
    if start is None:
        low = np.full(log_c.shape, -200.0)
        high = np.full(log_c.shape, 200.0)
        for _ in range(24):
            middle = 0.5 * (low + high)
            above = _evaluate(middle, log_c, alpha).leak_off_residual - log_phi > 0.0
            low = np.where(above, middle, low)
            high = np.where(above, high, middle)
        z = 0.5 * (low + high)
    else:
        z = start.copy()
    step = 1e-6
    for _ in range(8):
        residual = _evaluate(z, log_c, alpha).leak_off_residual - log_phi
        if np.max(np.abs(residual)) < 1e-11:
            break
        slope = (_evaluate(z + step, log_c, alpha).leak_off_residual - log_phi - residual) / step
        z = z - residual / slope
    final = _evaluate(z, log_c, alpha)
    worst = float(np.max(np.abs(final.leak_off_residual - log_phi)))
    if not worst < 1e-9:
        raise SolverError(f"Dontsov leak-off path: tip relation residual {worst:.3e} > 1e-9")
    return z, final


def _spline(x: np.ndarray, y: np.ndarray) -> CubicSpline:
    # heavy: scipy.interpolate is 0.1 s of start-up, loaded with the first transition table
    from scipy.interpolate import CubicSpline

    return CubicSpline(x, y, extrapolate=True)


@lru_cache(maxsize=32)
def _transition_table(log_phi: float) -> _TransitionTable:
    """Build (once per phi) the alpha table by fixed point along the solution's path."""
    if log_phi == -math.inf:
        # Zero leak-off: the path is parametrised by z (K^ from 0 to 1).
        low, high = VALID_LOG_TAU[0] - _MARGIN, VALID_LOG_TAU[1] + _MARGIN
        z = np.arange(-30.0, 30.0 + 0.5 * _GRID_STEP, _GRID_STEP)
        log_c = np.full(z.shape, -np.inf)

        def solve_path(alpha, _previous):
            return _evaluate(z, log_c, alpha)

        alpha, state, passes, change = _fixed_point(z, solve_path, log_phi)
        path_z = z
        valid = VALID_LOG_TAU
    else:
        # Leak-off: the path is parametrised by ln C^ (0 -> infinity along the growth).
        low, high = _leak_off_range(log_phi)
        low, high = low - _MARGIN, high + _MARGIN
        c_low = 0.25 * log_phi + (7.0 / 18.0) * low - 4.0
        c_high = (5.0 / 16.0) * log_phi + 0.375 * high + 6.0
        for _attempt in range(4):
            log_c = np.arange(c_low, c_high + 0.5 * _GRID_STEP, _GRID_STEP)
            memo = {}

            def solve_path(alpha, _previous, log_c=log_c, memo=memo):
                z_path, evaluation = _solve_toughness_on_path(log_c, alpha, log_phi, memo.get("z"))
                memo["z"] = z_path
                return evaluation

            alpha, state, passes, change = _fixed_point(log_c, solve_path, log_phi)
            path_z = memo["z"]
            covered_low = state.log_tau[0] <= low
            covered_high = state.log_tau[-1] >= high
            if covered_low and covered_high:
                break
            c_low -= 0.0 if covered_low else 10.0
            c_high += 0.0 if covered_high else 10.0
        else:
            raise SolverError(f"Dontsov leak-off table does not cover tau for ln phi = {log_phi}")
        valid = (low + _MARGIN, high - _MARGIN)
    log_tau = state.log_tau
    if not np.all(np.diff(log_tau) > 0.0):
        raise SolverError(f"Dontsov table: tau is not monotone along the path (ln phi {log_phi})")
    if log_tau[0] > low or log_tau[-1] < high:
        raise SolverError(f"Dontsov table does not cover the tau range (ln phi {log_phi})")
    leak_spline = _spline(log_tau, log_c) if log_phi > -math.inf else None
    for array in (log_tau, alpha, path_z, log_c):
        array.setflags(write=False)
    return _TransitionTable(
        log_phi=log_phi,
        log_tau=log_tau,
        alpha=alpha,
        z=path_z,
        log_leak_off_number=log_c,
        valid_log_tau=valid,
        passes=passes,
        last_change=change,
        alpha_spline=_spline(log_tau, alpha),
        z_spline=_spline(log_tau, path_z),
        leak_off_spline=leak_spline,
    )


def _solve_at(table: _TransitionTable, log_tau: np.ndarray) -> tuple[_Evaluation, np.ndarray]:
    """Solve the Dontsov relations at given tau (inside the table), alpha interpolated.

    Newton's method from the tabulated path: on z alone without leak-off, on (z, ln C^) with
    leak-off (finite-difference Jacobian). Raises :class:`SolverError` with the residual.
    """
    alpha = table.alpha_spline(log_tau)
    z = table.z_spline(log_tau)
    step = 1e-7
    if not table.leak_off:
        log_c = np.full(log_tau.shape, -np.inf)
        for _ in range(12):
            evaluation = _evaluate(z, log_c, alpha)
            residual = evaluation.log_tau - log_tau
            if np.max(np.abs(residual)) < 1e-12:
                break
            slope = (_evaluate(z + step, log_c, alpha).log_tau - evaluation.log_tau) / step
            z = z - residual / slope
        evaluation = _evaluate(z, log_c, alpha)
        worst = float(np.max(np.abs(evaluation.log_tau - log_tau)))
    else:
        log_c = table.leak_off_spline(log_tau)
        log_phi = table.log_phi
        for _ in range(12):
            evaluation = _evaluate(z, log_c, alpha)
            r1 = evaluation.log_tau - log_tau
            r2 = evaluation.leak_off_residual - log_phi
            if max(np.max(np.abs(r1)), np.max(np.abs(r2))) < 1e-12:
                break
            dz = _evaluate(z + step, log_c, alpha)
            dc = _evaluate(z, log_c + step, alpha)
            a11 = (dz.log_tau - evaluation.log_tau) / step
            a21 = (dz.leak_off_residual - evaluation.leak_off_residual) / step
            a12 = (dc.log_tau - evaluation.log_tau) / step
            a22 = (dc.leak_off_residual - evaluation.leak_off_residual) / step
            determinant = a11 * a22 - a12 * a21
            z = z - (a22 * r1 - a12 * r2) / determinant
            log_c = log_c - (a11 * r2 - a21 * r1) / determinant
        evaluation = _evaluate(z, log_c, alpha)
        worst = float(
            max(
                np.max(np.abs(evaluation.log_tau - log_tau)),
                np.max(np.abs(evaluation.leak_off_residual - log_phi)),
            )
        )
    if not worst < 1e-9:
        raise SolverError(f"Dontsov solution did not converge: log residual {worst:.3e} > 1e-9")
    return evaluation, alpha


# Vertex power laws used beyond the table: exponents of R, w(0) and of the efficiency in t.
_M_CONTINUATION = (4.0 / 9.0, 1.0 / 9.0, 0.0)
_K_CONTINUATION = (2.0 / 5.0, 1.0 / 5.0, 0.0)
_KTILDE_CONTINUATION = (1.0 / 4.0, 1.0 / 8.0, -3.0 / 8.0)


@dataclass(frozen=True, eq=False)
class _DontsovPoints:
    """Physical state at a series of times (internal)."""

    parameters: DontsovParameters
    log_radius: np.ndarray
    log_opening_centre: np.ndarray


class DontsovSolution(RadialSolution):
    """Dontsov (2016) approximate radial hydraulic fracture, M-K transition and Carter leak-off.

    Opening ``w = w0 (1 - rho)^delta (1 + rho)^lambda`` with ``w0 2^lambda = w_a(R)``, the
    opening of the semi-infinite tip solution at s = R (Dontsov and Peirce 2015 tip function,
    :mod:`toughcal.reference.tip`) for the front speed ``V = alpha R/t``; the global volume
    balance ``Q0 t = 2 pi R^2 w_a B`` (with the Carter leak-off volume for ``R ~ t^alpha``)
    closes the system. ``alpha = d ln R/d ln t`` depends on tau (and phi) alone; it is
    tabulated once per phi by fixed point along the solution's path (4th-order differences,
    passes until alpha changes by < 1e-8) and interpolated (cubic spline in ln tau), and the
    relations are then solved exactly at each requested time by Newton's method.

    Limits: tau -> infinity gives the K vertex exactly (K~ with leak-off); tau -> 0 gives
    R = 0.6944 L_m (Savitski and Detournay: 0.6955). Outside tau = 1e-30..1e30 (wider with
    leak-off, so that the table ends deep in the M and K~ regions) the solution is continued by
    the vertex power laws from the table's end (M: R ~ t^(4/9), w ~ t^(1/9); K: t^(2/5), t^(1/5);
    K~: t^(1/4), t^(1/8), efficiency ~ t^(-3/8)), which keeps it continuous.

    The net pressure is the axisymmetric elasticity integral of the opening
    (:func:`toughcal.reference.axisymmetric.net_pressure_from_opening_slope`); it is +inf at
    rho = 0 (w'(0) != 0: logarithmic singularity) and -inf at rho = 1 (delta > 1/2).
    """

    kind = "dontsov"
    source = "Dontsov (2016), R. Soc. Open Sci. 3:160737"

    def __init__(self, case: Case):
        super().__init__(case)
        log_phi = log_leak_off_parameter(case)
        if log_phi > -math.inf and abs(log_phi) > 300.0:
            raise InputError(
                "leak_off",
                case.fluid.leak_off,
                "gives a leak-off parameter phi outside 1e-130..1e130 (the solver's range)",
                f"phi = exp({log_phi:.4g})",
            )
        self.log_leak_off_parameter = log_phi
        self.table = _transition_table(log_phi)

    # -- solution at times
    def _points(self, t: np.ndarray) -> _DontsovPoints:
        """The solve at times ``t``; the last answer is kept (front_velocity asks twice)."""
        key = t.tobytes()
        cached = getattr(self, "_last_points", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        points = self._solve_points(t)
        self._last_points = (key, points)
        return points

    def _solve_points(self, t: np.ndarray) -> _DontsovPoints:
        table = self.table
        log_time = np.log(t)
        log_tau = log_time - self.log_transition_time
        low, high = table.valid_log_tau
        evaluated_at = np.clip(log_tau, low, high)
        inside = (log_tau >= low) & (log_tau <= high)
        unique, inverse = np.unique(evaluated_at, return_inverse=True)
        evaluation, alpha = _solve_at(table, unique)
        take = {
            name: getattr(evaluation, name)[inverse]
            for name in (
                "log_toughness_number",
                "leak_off_number",
                "exponent_parameter",
                "tip_exponent",
                "shape_exponent",
                "volume_integral",
                "efficiency",
            )
        }
        alpha = alpha[inverse].copy()
        log_k = take["log_toughness_number"]
        log_time_evaluated = evaluated_at + self.log_transition_time
        e, k, q = self.plane_strain_modulus, self.scaled_toughness, self.injection_rate
        log_radius = 0.4 * (
            math.log(q)
            + math.log(e)
            - math.log(k)
            + log_time_evaluated
            + log_k
            - np.log(take["volume_integral"])
            - _LOG_2PI
        )
        log_opening_tip = math.log(k) - math.log(e) + 0.5 * log_radius - log_k  # w_a(R)
        log_opening = log_opening_tip - take["shape_exponent"] * _LOG_2
        efficiency = take["efficiency"].copy()
        # Vertex continuation beyond the table.
        below = log_tau < low
        above = log_tau > high
        large = _KTILDE_CONTINUATION if table.leak_off else _K_CONTINUATION
        for mask, (r_exp, w_exp, eta_exp) in ((below, _M_CONTINUATION), (above, large)):
            if np.any(mask):
                shift = log_tau[mask] - evaluated_at[mask]
                log_radius[mask] += r_exp * shift
                log_opening[mask] += w_exp * shift
                efficiency[mask] *= np.exp(eta_exp * shift)
                alpha[mask] = r_exp
        parameters = DontsovParameters(
            tau=_exp_or_limit(log_tau),
            alpha=alpha,
            toughness_number=np.exp(log_k),
            leak_off_number=take["leak_off_number"],
            exponent_parameter=take["exponent_parameter"],
            tip_exponent=take["tip_exponent"],
            shape_exponent=take["shape_exponent"],
            volume_integral=take["volume_integral"],
            efficiency=efficiency,
            in_table=inside,
        )
        return _DontsovPoints(parameters, log_radius, log_opening)

    def state(self, time) -> RadialState:
        """All scalar outputs at ``time`` (one solve per time; see :class:`RadialState`)."""
        t, _ = _time_array(time)
        points = self._points(t)
        radius = np.exp(points.log_radius)
        parameters = points.parameters
        scale = self.plane_strain_modulus * np.exp(points.log_opening_centre - points.log_radius)
        pressure = (
            scale
            * _dontsov_pressure_shape(
                parameters.tip_exponent, parameters.shape_exponent, np.array([PRESSURE_SAMPLE_RHO])
            )[:, 0]
        )
        return RadialState(
            time=t,
            tau=parameters.tau,
            radius=radius,
            opening_at_injection=np.exp(points.log_opening_centre),
            net_pressure_at_injection=pressure,
            front_velocity=parameters.alpha * radius / t,
            efficiency=parameters.efficiency,
            alpha=parameters.alpha,
        )

    def parameters(self, time) -> DontsovParameters:
        """Internal variables (K^, C^, D, delta, lambda, B, alpha, efficiency) at ``time``."""
        t, _ = _time_array(time)
        return self._points(t).parameters

    def _radius(self, t):
        return np.exp(self._points(t).log_radius)

    def _alpha(self, t):
        return self._points(t).parameters.alpha

    def _efficiency(self, t):
        return self._points(t).parameters.efficiency

    def _opening(self, t, rho):
        points = self._points(t)
        delta = points.parameters.tip_exponent[:, None]
        lam = points.parameters.shape_exponent[:, None]
        centre = np.exp(points.log_opening_centre)[:, None]
        r = rho[None, :]
        inside = r < 1.0
        safe = np.where(inside, r, 0.0)
        shape = np.exp(delta * np.log1p(-safe) + lam * np.log1p(safe))
        return centre * np.where(inside, shape, 0.0)

    def _net_pressure(self, t, rho):
        points = self._points(t)
        delta = points.parameters.tip_exponent
        lam = points.parameters.shape_exponent
        scale = self.plane_strain_modulus * np.exp(
            points.log_opening_centre - points.log_radius
        )  # E' w0 / R
        out = np.empty((t.size, rho.size))
        interior = (rho > 0.0) & (rho < 1.0)
        if np.any(interior):
            out[:, interior] = scale[:, None] * _dontsov_pressure_shape(delta, lam, rho[interior])
        out[:, rho <= 0.0] = np.inf
        out[:, rho >= 1.0] = -np.inf
        return out

    def __repr__(self) -> str:
        return f"DontsovSolution(case={self.case.name!r}, ln_phi={self.log_leak_off_parameter:g})"


_PRESSURE_CHUNK = 2**20  # nodes x rho x times evaluated at once


def _dontsov_pressure_shape(delta: np.ndarray, lam: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """p R/(E' w0) for w/w0 = (1 - s)^delta (1 + s)^lambda; shape (n_times, n_rho)."""
    out = np.empty((delta.size, rho.size))
    per_time = max(1, _PRESSURE_CHUNK // (300 * max(rho.size, 1)))
    for start in range(0, delta.size, per_time):
        d = delta[start : start + per_time, None, None]
        lm = lam[start : start + per_time, None, None]

        def slope(s, one_minus_s, d=d, lm=lm):
            return np.exp((d - 1.0) * np.log(one_minus_s) + (lm - 1.0) * np.log1p(s)) * (
                lm * one_minus_s - d * (1.0 + s)
            )

        out[start : start + per_time] = net_pressure_from_opening_slope(rho, slope)
    return out


# ============================================================================ factory

#: kind -> solution class (the registry behind :func:`reference_solution`).
REFERENCE_SOLUTIONS: dict[str, type[RadialSolution]] = {
    DontsovSolution.kind: DontsovSolution,
    KVertex.kind: KVertex,
    MVertex.kind: MVertex,
}


def reference_solution(case: Case, kind: str = "dontsov") -> RadialSolution:
    """The reference solution ``kind`` (``dontsov``, ``k-vertex`` or ``m-vertex``) for ``case``."""
    try:
        solution_class = REFERENCE_SOLUTIONS[kind]
    except (KeyError, TypeError):
        raise InputError("kind", kind, f"must be one of {', '.join(REFERENCE_SOLUTIONS)}") from None
    return solution_class(case)


def solution_fields(solution: RadialSolution, time: float) -> dict[str, float]:
    """The scalar fields of ``solution`` at one time, as plain floats (what ``toughcal radial
    --json`` and the study report): radius (m), opening and net pressure at the injection point
    (m, Pa), efficiency, front velocity (m/s) and alpha."""
    state = solution.state(time)
    return {
        "radius": float(state.radius[0]),
        "opening_at_injection": float(state.opening_at_injection[0]),
        "net_pressure_at_injection": float(state.net_pressure_at_injection[0]),
        "efficiency": float(state.efficiency[0]),
        "front_velocity": float(state.front_velocity[0]),
        "alpha": float(state.alpha[0]),
    }
