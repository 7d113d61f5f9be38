"""Near-tip asymptotes of a hydraulic fracture and Dontsov's approximate universal tip function.

Sources: the vertex asymptotes (K: Rice 1968; M: Desroches et al. 1994; M~: Lenoach 1995) and the
approximate tip solution with toughness, viscosity and Carter leak-off of Dontsov and Peirce
(2015) as used by Dontsov (2016), R. Soc. Open Sci. 3:160737, in the form of docs/physics.md
section 2.

The tip solution relates, at a distance ``s`` behind a front moving at speed ``V``, the opening
``w`` through ``mu' V s^2 / (E' w^3) = g(K^, C^)`` with the toughness number
``K^ = K' s^(1/2) / (E' w)`` in (0, 1] and the leak-off number ``C^ = 2 C' s^(1/2) / (V^(1/2) w)``
>= 0. Everything here is a pure, vectorised function of dimensionless arrays.

Precision: the toughness number is passed as ``log_toughness_number = ln K^`` (<= 0) so that
``1 - K^m`` stays accurate as K^ -> 1 (the toughness vertex), where the naive ``1 - K^3``
underflows; the leak-off integral uses a convergent series in ``1/C^`` for large C^.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "VISCOSITY_TIP_CONSTANT",
    "LEAK_OFF_VISCOSITY_TIP_CONSTANT",
    "LEAK_OFF_SCALING",
    "one_minus_power",
    "tip_volume_function",
    "tip_coefficient_toughness",
    "tip_coefficient_leak_off",
    "tip_exponent_parameter",
    "tip_function",
]

#: beta_m = 2^(1/3) 3^(5/6): M-vertex tip asymptote w = beta_m (mu' V/E')^(1/3) s^(2/3).
VISCOSITY_TIP_CONSTANT = 2.0 ** (1.0 / 3.0) * 3.0 ** (5.0 / 6.0)
#: beta_m~ = 4 / (15^(1/4) (sqrt(2) - 1)^(1/4)): M~-vertex tip asymptote (Lenoach 1995).
LEAK_OFF_VISCOSITY_TIP_CONSTANT = 4.0 / (15.0**0.25 * (math.sqrt(2.0) - 1.0) ** 0.25)
#: b0 = 3 beta_m~^4 / (4 beta_m^3) (about 0.9912), the leak-off scaling inside D.
LEAK_OFF_SCALING = 3.0 * LEAK_OFF_VISCOSITY_TIP_CONSTANT**4 / (4.0 * VISCOSITY_TIP_CONSTANT**3)

# Above this C^ the closed form of the tip volume function cancels badly (its terms grow as
# C^3 while the result falls as 1/C); the series in 1/C converges geometrically there.
_SERIES_THRESHOLD = 10.0
_SERIES_TERMS = 24  # (1/10)^24: far below double precision


def one_minus_power(log_base: np.ndarray, power: float) -> np.ndarray:
    """``1 - x^power`` for ``x = exp(log_base)`` in (0, 1], accurate also as x -> 1."""
    return -np.expm1(power * np.asarray(log_base, dtype=float))


def tip_volume_function(log_toughness_number, leak_off_number) -> np.ndarray:
    """``F(K, C) = 3 Int_K^1 x^3/(C + x) dx``, the bracket of Dontsov's ``f(K, C, c1)``.

    Expanded it is ``1 - K^3 - (3/2) C (1 - K^2) + 3 C^2 (1 - K) - 6 C^3 artanh((1 - K)/(2C + 1 +
    K))`` (docs/physics.md section 2); ``F(K, 0) = 1 - K^3``. For ``C > 10`` the equivalent series
    ``3 sum_{n>=1} (-1)^(n+1) (1 - K^(n+3)) / ((n+3) C^n)`` is used.

    ``log_toughness_number``: ln K (<= 0); ``leak_off_number``: C (>= 0). Arrays broadcast.
    """
    log_k = np.asarray(log_toughness_number, dtype=float)
    c = np.asarray(leak_off_number, dtype=float)
    log_k, c = np.broadcast_arrays(log_k, c)
    toughness = np.exp(log_k)
    one_minus_k = one_minus_power(log_k, 1.0)
    small = c <= _SERIES_THRESHOLD
    result = np.empty(log_k.shape)
    # Closed form (no cancellation problem while C <= 10).
    cs, ks, lks, omk = c[small], toughness[small], log_k[small], one_minus_k[small]
    with np.errstate(divide="ignore", invalid="ignore"):
        log_ratio = np.log1p(omk / (cs + ks))  # ln((C + 1)/(C + K))
    log_ratio = np.where(cs > 0.0, log_ratio, 0.0)
    result[small] = (
        one_minus_power(lks, 3.0)
        - 1.5 * cs * one_minus_power(lks, 2.0)
        + 3.0 * cs**2 * omk
        - 3.0 * cs**3 * log_ratio
    )
    # Series in 1/C (Horner), C > 10.
    large = ~small
    if np.any(large):
        inverse = 1.0 / c[large]
        lkl = log_k[large]
        series = np.zeros(inverse.shape)
        for n in range(_SERIES_TERMS, 0, -1):
            sign = 1.0 if n % 2 else -1.0
            series = series * inverse + sign * 3.0 * one_minus_power(lkl, n + 3.0) / (n + 3.0)
        result[large] = series * inverse
    return result


def tip_coefficient_toughness(exponent_parameter) -> np.ndarray:
    """``C1(D) = 4 (1 - 2D) tan(pi D) / (D (1 - D))`` (tends to 4 pi as D -> 0)."""
    d = np.asarray(exponent_parameter, dtype=float)
    # tan(pi D)/D = pi sinc(D)/cos(pi D): finite at D = 0.
    return 4.0 * np.pi * (1.0 - 2.0 * d) * np.sinc(d) / (np.cos(np.pi * d) * (1.0 - d))


def tip_coefficient_leak_off(exponent_parameter) -> np.ndarray:
    """``C2(D) = 16 (1 - 3D) tan(3 pi D/2) / (3 D (2 - 3D))`` (tends to 4 pi as D -> 0)."""
    d = np.asarray(exponent_parameter, dtype=float)
    numerator = 8.0 * np.pi * (1.0 - 3.0 * d) * np.sinc(1.5 * d)
    return numerator / (np.cos(1.5 * np.pi * d) * (2.0 - 3.0 * d))


def tip_exponent_parameter(log_toughness_number, leak_off_number) -> np.ndarray:
    """``D = (beta_m^3/3) f(K, b0 C, beta_m^3/3) (1 + b0 C) = F(K, b0 C) (1 + b0 C) / 3``.

    D sets the tip exponent ``delta = (1 + D)/2``: D = 1/3 at the M vertex, 1/4 at M~, 0 at the
    K and K~ vertices. Without leak-off ``D = (1 - K^3)/3``.
    """
    scaled = LEAK_OFF_SCALING * np.asarray(leak_off_number, dtype=float)
    return tip_volume_function(log_toughness_number, scaled) * (1.0 + scaled) / 3.0


def tip_function(log_toughness_number, leak_off_number):
    """Dontsov's approximate tip function ``g(K^, C^)`` and its exponent parameter ``D``.

    ``g = f(K^, C^ b^, C1(D)) = F(K^, C^ b^) / (3 C1(D))`` with ``b^ = C2(D)/C1(D)``. Returns the
    pair ``(g, D)`` as arrays broadcast from the inputs (``ln K^ <= 0``, ``C^ >= 0``).
    """
    d = tip_exponent_parameter(log_toughness_number, leak_off_number)
    c1 = tip_coefficient_toughness(d)
    ratio = tip_coefficient_leak_off(d) / c1
    g = tip_volume_function(log_toughness_number, np.asarray(leak_off_number) * ratio) / (3.0 * c1)
    return g, d
