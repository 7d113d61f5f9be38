"""Material, fluid and injection parameters, their scaled groups and the propagation regime.

Inputs are frozen dataclasses validated in ``__post_init__``; derived groups are named functions
(docs/physics.md section 1). All quantities are SI. Stresses and pressures given to a :class:`Rock`
are positive magnitudes: ``confining_stress = 20e6`` is 20 MPa of compression.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from toughcal.validation import (
    InputError,
    check_nonnegative,
    check_poisson_ratio,
    check_positive,
)

__all__ = [
    "Rock",
    "Fluid",
    "Injection",
    "Case",
    "plane_strain_modulus",
    "youngs_modulus_from_plane_strain",
    "scaled_viscosity",
    "scaled_toughness",
    "toughness_from_scaled",
    "scaled_leak_off",
    "log_transition_time",
    "transition_time",
    "log_dimensionless_time",
    "dimensionless_time",
    "log_viscosity_length_scale",
    "viscosity_length_scale",
    "log_leak_off_parameter",
    "leak_off_parameter",
    "regime",
    "practical_regime",
    "case_regime",
    "STRICT_VISCOSITY_BOUNDARY",
    "STRICT_TOUGHNESS_BOUNDARY",
    "PRACTICAL_VISCOSITY_BOUNDARY",
    "PRACTICAL_TOUGHNESS_BOUNDARY",
    "REGIMES",
]

#: tau below which a zero-leak-off radial fracture is viscosity dominated (Dontsov 2016).
STRICT_VISCOSITY_BOUNDARY = 4.54e-2
#: tau above which it is toughness dominated.
STRICT_TOUGHNESS_BOUNDARY = 2.59e6
#: The paper's "practical" reading: each boundary one decade further into the transition.
PRACTICAL_VISCOSITY_BOUNDARY = 4.54e-1
PRACTICAL_TOUGHNESS_BOUNDARY = 2.59e5

# Leak-off edges of the (tau, phi) map, docs/physics.md section 1: (exponent of phi, low, high).
_K_TO_KTILDE = (5.0 / 6.0, 5.96e-8, 4.81e2)
_M_TO_MTILDE = (9.0 / 14.0, 7.41e-6, 7.20e2)
_MTILDE_TO_KTILDE = (-0.5, 4.18, 2.01e11)

REGIMES = ("viscosity", "toughness", "leak-off viscosity", "leak-off toughness", "transition")


@dataclass(frozen=True)
class Rock:
    """Linear elastic, isotropic rock with a mode I fracture toughness.

    youngs_modulus (Pa, > 0), poisson_ratio (-, in (-1, 0.5)), toughness K_Ic (Pa m^1/2, > 0),
    confining_stress sigma0 (Pa, >= 0, compression positive), pore_pressure (Pa, >= 0).
    """

    youngs_modulus: float
    toughness: float
    poisson_ratio: float = 0.3
    confining_stress: float = 0.0
    pore_pressure: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "youngs_modulus", check_positive("youngs_modulus", self.youngs_modulus, "Pa")
        )
        object.__setattr__(self, "poisson_ratio", check_poisson_ratio(self.poisson_ratio))
        object.__setattr__(
            self, "toughness", check_positive("toughness", self.toughness, "Pa m^1/2")
        )
        object.__setattr__(
            self,
            "confining_stress",
            check_nonnegative("confining_stress", self.confining_stress, "Pa"),
        )
        object.__setattr__(
            self, "pore_pressure", check_nonnegative("pore_pressure", self.pore_pressure, "Pa")
        )

    @classmethod
    def from_plane_strain_modulus(
        cls, plane_strain_modulus: float, toughness: float, poisson_ratio: float = 0.3, **kwargs
    ) -> Rock:
        """Build a rock from E' = E/(1-nu^2) instead of E."""
        poisson_ratio = check_poisson_ratio(poisson_ratio)
        modulus = youngs_modulus_from_plane_strain(plane_strain_modulus, poisson_ratio)
        return cls(
            youngs_modulus=modulus, toughness=toughness, poisson_ratio=poisson_ratio, **kwargs
        )


@dataclass(frozen=True)
class Fluid:
    """Newtonian fracturing fluid: dynamic viscosity mu (Pa s, > 0) and Carter leak-off C_L."""

    viscosity: float
    leak_off: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "viscosity", check_positive("viscosity", self.viscosity, "Pa s"))
        object.__setattr__(
            self, "leak_off", check_nonnegative("leak_off", self.leak_off, "m/s^1/2")
        )


@dataclass(frozen=True)
class Injection:
    """Injection at a constant rate Q0 (m^3/s, > 0) at the origin."""

    injection_rate: float

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "injection_rate",
            check_positive("injection_rate", self.injection_rate, "m^3/s"),
        )


@dataclass(frozen=True)
class Case:
    """A full problem: rock, fluid, injection and the final injection time (s, > 0)."""

    rock: Rock
    fluid: Fluid
    injection: Injection
    time: float
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        for attribute, kind in (("rock", Rock), ("fluid", Fluid), ("injection", Injection)):
            if not isinstance(getattr(self, attribute), kind):
                raise InputError(attribute, getattr(self, attribute), f"must be a {kind.__name__}")
        object.__setattr__(self, "time", check_positive("time", self.time, "s"))

    def with_time(self, time: float) -> Case:
        return replace(self, time=time)


# ----------------------------------------------------------------------------- scaled groups


def plane_strain_modulus(rock: Rock) -> float:
    """E' = E/(1 - nu^2) (Pa)."""
    return rock.youngs_modulus / (1.0 - rock.poisson_ratio**2)


def youngs_modulus_from_plane_strain(plane_strain_modulus: float, poisson_ratio: float) -> float:
    """E = E' (1 - nu^2) (Pa)."""
    modulus = check_positive("plane_strain_modulus", plane_strain_modulus, "Pa")
    return modulus * (1.0 - poisson_ratio**2)


def scaled_viscosity(fluid: Fluid) -> float:
    """mu' = 12 mu (Pa s)."""
    return 12.0 * fluid.viscosity


_TOUGHNESS_SCALE = math.sqrt(32.0 / math.pi)  # K' = 4 (2/pi)^(1/2) K_Ic


def scaled_toughness(rock: Rock) -> float:
    """K' = (32/pi)^(1/2) K_Ic (Pa m^1/2)."""
    return _TOUGHNESS_SCALE * rock.toughness


def toughness_from_scaled(scaled: float) -> float:
    """K_Ic from K' (Pa m^1/2)."""
    return check_positive("scaled_toughness", scaled, "Pa m^1/2") / _TOUGHNESS_SCALE


def scaled_leak_off(fluid: Fluid) -> float:
    """C' = 2 C_L (m/s^1/2)."""
    return 2.0 * fluid.leak_off


def log_transition_time(case: Case) -> float:
    """ln t_mk, with t_mk = (mu'^5 E'^13 Q0^3 / K'^18)^(1/2), computed in logarithms.

    The powers overflow doubles for ordinary inputs (E'^13 ~ 1e134), so the sum of logarithms is
    the only safe form.
    """
    return 0.5 * (
        5.0 * math.log(scaled_viscosity(case.fluid))
        + 13.0 * math.log(plane_strain_modulus(case.rock))
        + 3.0 * math.log(case.injection.injection_rate)
        - 18.0 * math.log(scaled_toughness(case.rock))
    )


def _exp_or_limit(log_value: float) -> float:
    """exp of a logarithm, returning inf (or 0) instead of overflowing (or underflowing)."""
    if log_value > 709.0:
        return math.inf
    if log_value < -745.0:
        return 0.0
    return math.exp(log_value)


def transition_time(case: Case) -> float:
    """t_mk (s); may be 0 or inf for extreme inputs (use :func:`log_transition_time`)."""
    return _exp_or_limit(log_transition_time(case))


def log_dimensionless_time(case: Case, time: float | None = None) -> float:
    """ln tau = ln(t / t_mk), finite for every valid case (``time`` defaults to ``case.time``)."""
    t = case.time if time is None else check_positive("time", time, "s")
    return math.log(t) - log_transition_time(case)


def dimensionless_time(case: Case, time: float | None = None) -> float:
    """tau = t / t_mk, in logarithms (0 and inf are returned as such, never NaN)."""
    return _exp_or_limit(log_dimensionless_time(case, time))


def log_viscosity_length_scale(case: Case) -> float:
    """ln L*, with L* = mu' E'^3 Q0 / K'^4."""
    return (
        math.log(scaled_viscosity(case.fluid))
        + 3.0 * math.log(plane_strain_modulus(case.rock))
        + math.log(case.injection.injection_rate)
        - 4.0 * math.log(scaled_toughness(case.rock))
    )


def viscosity_length_scale(case: Case) -> float:
    """L* = mu' E'^3 Q0 / K'^4 (m); inf (never a clipped number) if it overflows."""
    return _exp_or_limit(log_viscosity_length_scale(case))


def log_leak_off_parameter(case: Case) -> float:
    """ln phi, with phi = mu'^3 E'^11 C'^4 Q0 / K'^14 (-inf without leak-off)."""
    c_prime = scaled_leak_off(case.fluid)
    if c_prime == 0.0:
        return -math.inf
    return (
        3.0 * math.log(scaled_viscosity(case.fluid))
        + 11.0 * math.log(plane_strain_modulus(case.rock))
        + 4.0 * math.log(c_prime)
        + math.log(case.injection.injection_rate)
        - 14.0 * math.log(scaled_toughness(case.rock))
    )


def leak_off_parameter(case: Case) -> float:
    """phi = mu'^3 E'^11 C'^4 Q0 / K'^14 (0 without leak-off; inf if it overflows)."""
    return _exp_or_limit(log_leak_off_parameter(case))


# ----------------------------------------------------------------------------- regimes


def _log_of(parameter: str, value: float) -> float:
    """ln of a value in [0, inf] (0 -> -inf, inf -> inf); NaN and negatives are refused."""
    if isinstance(value, bool):
        raise InputError(parameter, value, "must be a number >= 0")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(parameter, value, "must be a number >= 0") from None
    if math.isnan(number) or number < 0.0:
        raise InputError(parameter, value, "must be a number in [0, inf]")
    if number == 0.0:
        return -math.inf
    return math.log(number)


def _log_group(log_tau: float, log_phi: float, exponent: float) -> float:
    """ln(tau phi^exponent); no leak-off (log_phi = -inf) sends it to -inf or +inf.

    At tau = 0 the fracture is at its start, where every leak-off group is taken as 0.
    """
    if log_tau == -math.inf:
        return -math.inf
    if log_phi == -math.inf:
        return -math.inf if exponent > 0 else math.inf
    if log_phi == math.inf:
        return math.inf if exponent > 0 else -math.inf
    return log_tau + exponent * log_phi


def _classify(tau: float, phi: float, widen: float) -> str:
    return _classify_logs(_log_of("tau", tau), _log_of("phi", phi), widen)


def _classify_logs(log_tau: float, log_phi: float, widen: float) -> str:
    if log_tau == -math.inf:
        return "viscosity"  # t -> 0: every radial fracture starts at the M vertex
    log_widen = math.log(widen)
    k_group = _log_group(log_tau, log_phi, _K_TO_KTILDE[0])
    m_group = _log_group(log_tau, log_phi, _M_TO_MTILDE[0])
    mk_group = _log_group(log_tau, log_phi, _MTILDE_TO_KTILDE[0])
    if (
        log_tau <= math.log(STRICT_VISCOSITY_BOUNDARY) + log_widen
        and m_group <= math.log(_M_TO_MTILDE[1]) + log_widen
    ):
        return "viscosity"
    if (
        log_tau >= math.log(STRICT_TOUGHNESS_BOUNDARY) - log_widen
        and k_group <= math.log(_K_TO_KTILDE[1]) + log_widen
    ):
        return "toughness"
    if (
        m_group >= math.log(_M_TO_MTILDE[2]) - log_widen
        and mk_group <= math.log(_MTILDE_TO_KTILDE[1]) + log_widen
    ):
        return "leak-off viscosity"
    if (
        k_group >= math.log(_K_TO_KTILDE[2]) - log_widen
        and mk_group >= math.log(_MTILDE_TO_KTILDE[2]) - log_widen
    ):
        return "leak-off toughness"
    return "transition"


def regime(tau: float, phi: float = 0.0) -> str:
    """Strict regime of a radial fracture from the edges of the (tau, phi) map.

    Without leak-off: ``viscosity`` if tau <= 4.54e-2, ``toughness`` if tau >= 2.59e6,
    ``transition`` otherwise. With leak-off the leak-off vertices M~ (``leak-off viscosity``,
    ``tau phi^(9/14) >= 7.20e2`` and ``tau phi^(-1/2) <= 4.18``) and K~ (``leak-off
    toughness``, ``tau phi^(5/6) >= 4.81e2`` and ``tau phi^(-1/2) >= 2.01e11``) join, and the M
    and K regions are also bounded by their leak-off edges (``tau phi^(9/14) <= 7.41e-6`` and
    ``tau phi^(5/6) <= 5.96e-8``). tau and phi may be 0 or inf (they are compared in logs).
    """
    return _classify(tau, phi, 1.0)


def practical_regime(tau: float, phi: float = 0.0) -> str:
    """The paper's practical reading: every vertex region one decade wider (4.54e-1, 2.59e5)."""
    return _classify(tau, phi, 10.0)


def case_regime(case: Case, time: float | None = None, *, practical: bool = False) -> str:
    """Regime of a case at ``time`` (default ``case.time``), robust to extreme inputs."""
    return _classify_logs(
        log_dimensionless_time(case, time),
        log_leak_off_parameter(case),
        10.0 if practical else 1.0,
    )
