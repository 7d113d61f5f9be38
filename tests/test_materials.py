"""Materials, scaled groups, regimes and case files (docs/physics.md section 1)."""

from __future__ import annotations

import argparse
import math

import pytest

from toughcal.cases import BUILTIN_CASES, build_case, builtin_case_parameters, case_parameters
from toughcal.cli.common import add_case_arguments, resolve_case
from toughcal.materials import (
    Case,
    Fluid,
    Injection,
    Rock,
    case_regime,
    dimensionless_time,
    leak_off_parameter,
    log_transition_time,
    plane_strain_modulus,
    practical_regime,
    regime,
    scaled_toughness,
    scaled_viscosity,
    toughness_from_scaled,
    transition_time,
    viscosity_length_scale,
)
from toughcal.validation import InputError

PAPER_TAU = {"viscosity": "0.1216", "transition": "217.5", "toughness": "1.782e+06"}
PAPER_PRACTICAL = {"viscosity": "viscosity", "transition": "transition", "toughness": "toughness"}


def paper_case(name: str) -> Case:
    return build_case(builtin_case_parameters(name), name)


@pytest.mark.parametrize("name", sorted(PAPER_TAU))
def test_paper_tau_to_four_digits(name):
    # docs/physics.md section 6: tau = 0.1216, 217.5, 1.782e6 "to 4 digits" -- compared as printed.
    case = paper_case(name)
    assert f"{dimensionless_time(case):.4g}" == PAPER_TAU[name]


@pytest.mark.parametrize("name", sorted(PAPER_TAU))
def test_log_transition_time_equals_direct_power_form(name):
    # For these ordinary inputs the direct power form still fits in doubles (E'^13 ~ 1e134):
    # the log form must reproduce it to rounding (1e-12 relative).
    case = paper_case(name)
    e, mu, k = (
        plane_strain_modulus(case.rock),
        scaled_viscosity(case.fluid),
        scaled_toughness(case.rock),
    )
    q = case.injection.injection_rate
    direct = math.sqrt(mu**5 * e**13 * q**3 / k**18)
    assert transition_time(case) == pytest.approx(direct, rel=1e-12)


@pytest.mark.parametrize("name", sorted(PAPER_TAU))
def test_paper_regimes(name):
    # Strict boundaries 4.54e-2 / 2.59e6: all three are transitional; the practical reading
    # (a decade wider) gives viscosity / transition / toughness (issue 2 acceptance).
    case = paper_case(name)
    tau = dimensionless_time(case)
    assert regime(tau) == "transition"
    assert practical_regime(tau) == PAPER_PRACTICAL[name]
    assert case_regime(case) == "transition"
    assert case_regime(case, practical=True) == PAPER_PRACTICAL[name]


def test_regime_boundaries_without_leak_off():
    # Boundaries are inclusive (<= for M, >= for K); a 1% step across each flips the regime.
    assert regime(4.54e-2) == "viscosity"
    assert regime(4.54e-2 * 1.01) == "transition"
    assert regime(2.59e6) == "toughness"
    assert regime(2.59e6 / 1.01) == "transition"
    assert practical_regime(4.54e-1) == "viscosity"
    assert practical_regime(4.54e-1 * 1.01) == "transition"
    assert practical_regime(2.59e5) == "toughness"
    assert practical_regime(2.59e5 / 1.01) == "transition"
    assert regime(0.0) == "viscosity"  # t -> 0 starts at the M vertex
    assert regime(math.inf) == "toughness"


def test_leak_off_regime_map():
    # Points a factor 1e3 inside each region of the (tau, phi) map (docs/physics.md section 1).
    phi = 1e12
    # M~: tau phi^(9/14) >= 7.20e2 and tau phi^(-1/2) <= 4.18.
    tau = 4.18e-3 * phi**0.5
    assert tau * phi ** (9 / 14) > 7.2e5
    assert regime(tau, phi) == "leak-off viscosity"
    # K~: tau phi^(5/6) >= 4.81e2 and tau phi^(-1/2) >= 2.01e11.
    assert regime(2.01e14 * phi**0.5, phi) == "leak-off toughness"
    # With a tiny phi the leak-off edges are far away: the M and K regions are as without.
    assert regime(1e-3, 1e-30) == "viscosity"
    assert regime(1e8, 1e-30) == "toughness"
    # Early time with strong leak-off is still the M vertex; no NaN for 0 or inf.
    assert regime(0.0, phi) == "viscosity"
    assert regime(1.0, math.inf) in {"leak-off viscosity", "leak-off toughness", "transition"}
    with pytest.raises(InputError, match="tau"):
        regime(float("nan"))
    with pytest.raises(InputError, match="phi"):
        regime(1.0, -1.0)


@pytest.mark.parametrize(
    "rock_kwargs",
    [
        # t_mk ~ exp(+much): E'^13 and mu'^5 overflow any direct product.
        {"youngs_modulus": 1e300, "toughness": 1e-300},
        # t_mk ~ exp(-much).
        {"youngs_modulus": 1e-300, "toughness": 1e300},
    ],
)
def test_transition_time_does_not_overflow(rock_kwargs):
    case = Case(Rock(**rock_kwargs), Fluid(viscosity=1.0), Injection(1.0), time=1.0)
    log_value = log_transition_time(case)
    assert math.isfinite(log_value)
    value = transition_time(case)
    assert value in (0.0, math.inf)
    tau = dimensionless_time(case)
    assert tau in (0.0, math.inf)
    assert case_regime(case) in {"viscosity", "toughness"}
    # L* overflows too: it must say inf (or 0), never a clipped finite number.
    assert viscosity_length_scale(case) in (0.0, math.inf)


def test_scaled_groups():
    # K' = (32/pi)^(1/2) K_Ic, so K' = 3e6 is K_Ic = 0.940 MPa m^1/2 (docs/physics.md section 1).
    assert toughness_from_scaled(3e6) / 1e6 == pytest.approx(0.940, abs=5e-4)
    rock = Rock(youngs_modulus=1e10, toughness=1e6, poisson_ratio=0.25)
    assert plane_strain_modulus(rock) == pytest.approx(1e10 / (1 - 0.25**2), rel=1e-15)
    assert scaled_toughness(rock) == pytest.approx(math.sqrt(32 / math.pi) * 1e6, rel=1e-15)
    assert scaled_viscosity(Fluid(viscosity=0.1)) == pytest.approx(1.2, rel=1e-15)
    assert leak_off_parameter(paper_case("viscosity")) == 0.0


@pytest.mark.parametrize("nu", [-1.0, 0.5, 0.7, -2.0, float("nan")])
def test_poisson_ratio_range(nu):
    with pytest.raises(InputError, match="poisson_ratio"):
        Rock(youngs_modulus=1e10, toughness=1e6, poisson_ratio=nu)


@pytest.mark.parametrize(
    ("factory", "parameter"),
    [
        (lambda: Rock(youngs_modulus=0.0, toughness=1e6), "youngs_modulus"),
        (lambda: Rock(youngs_modulus=1e10, toughness=-1.0), "toughness"),
        (lambda: Rock(youngs_modulus=1e10, toughness=1e6, confining_stress=-1), "confining_stress"),
        (lambda: Fluid(viscosity=float("inf")), "viscosity"),
        (lambda: Fluid(viscosity=1e-3, leak_off=-1e-6), "leak_off"),
        (lambda: Injection(injection_rate=float("nan")), "injection_rate"),
        (lambda: Injection(injection_rate=True), "injection_rate"),
    ],
)
def test_dataclasses_refuse_bad_values(factory, parameter):
    with pytest.raises(InputError) as info:
        factory()
    assert info.value.parameter == parameter


# ----------------------------------------------------------------------------- case files


def write(tmp_path, text: str):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return str(path)


PAPER_TOML = """
name = "transition-file"
[rock]
plane_strain_modulus = 20e9
poisson_ratio = 0.3
scaled_toughness = 3e6
confining_stress = 20e6
pore_pressure = 10e6
[fluid]
scaled_viscosity = 0.01
[injection]
injection_rate = 0.01
time = 1000.0
"""


def test_case_file_reproduces_builtin(tmp_path):
    flat, sections = case_parameters(write(tmp_path, PAPER_TOML))
    case = build_case(flat)
    builtin = paper_case("transition")
    assert dimensionless_time(case) == pytest.approx(dimensionless_time(builtin), rel=1e-12)
    assert case.rock == builtin.rock and case.fluid == builtin.fluid
    assert set(sections) == {"rock", "fluid", "injection"}


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[rock\nyoungs_modulus = 1", "valid TOML"),
        ("[rock]\nyoungs_modulus = = 1", "valid TOML"),
        ("[rock]\nyoung_modulus = 1e10", "keys of [rock]"),
        ("[fluids]\nviscosity = 1e-3", "sections must be among"),
        ("[rock]\nviscosity = 1e-3", "belongs in section [fluid]"),
        ("rock = 3", "must be a [section] table"),
    ],
)
def test_case_file_errors(tmp_path, text, fragment):
    with pytest.raises(InputError) as info:
        case_parameters(write(tmp_path, text))
    assert info.value.parameter == "case"
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_case_file_missing_and_unknown_name(tmp_path):
    with pytest.raises(InputError, match="existing .toml"):
        case_parameters(str(tmp_path / "absent.toml"))
    with pytest.raises(InputError, match="viscosity, transition, toughness"):
        case_parameters("no-such-case")


def test_inconsistent_and_consistent_moduli():
    parameters = builtin_case_parameters("viscosity")
    e_prime = parameters["plane_strain_modulus"]
    consistent = dict(parameters, youngs_modulus=e_prime * (1 - 0.3**2))
    assert plane_strain_modulus(build_case(consistent).rock) == pytest.approx(e_prime, rel=1e-12)
    inconsistent = dict(parameters, youngs_modulus=1.1 * e_prime * (1 - 0.3**2))
    with pytest.raises(InputError) as info:
        build_case(inconsistent)
    assert info.value.parameter == "youngs_modulus"
    assert "plane_strain_modulus" in str(info.value)


@pytest.mark.parametrize(
    ("missing", "named"),
    [
        ("plane_strain_modulus", "youngs_modulus"),
        ("scaled_toughness", "toughness"),
        ("scaled_viscosity", "viscosity"),
        ("injection_rate", "injection_rate"),
        ("time", "time"),
    ],
)
def test_missing_parameter_is_named(missing, named):
    parameters = builtin_case_parameters("viscosity")
    del parameters[missing]
    with pytest.raises(InputError) as info:
        build_case(parameters)
    assert info.value.parameter == named
    assert "required" in str(info.value)


def test_scaled_viscosity_error_names_the_scaled_flag():
    parameters = dict(builtin_case_parameters("viscosity"), scaled_viscosity=-0.2)
    with pytest.raises(InputError) as info:
        build_case(parameters)
    assert info.value.parameter == "scaled_viscosity"


def test_boolean_values_are_refused(tmp_path):
    flat, _ = case_parameters(write(tmp_path, PAPER_TOML.replace("0.01\ntime", "true\ntime")))
    with pytest.raises(InputError) as info:
        build_case(flat)
    assert info.value.parameter == "injection_rate"


def _namespace(argv):
    parser = argparse.ArgumentParser()
    add_case_arguments(parser)
    return parser.parse_args(argv)


def test_flags_override_case_file(tmp_path):
    path = write(tmp_path, PAPER_TOML)
    # mu' 0.01 -> 0.2 turns the transition case into the viscosity case (tau ~ mu'^(-5/2)).
    case = resolve_case(_namespace(["--case", path, "--scaled-viscosity", "0.2"]))
    assert f"{dimensionless_time(case):.4g}" == PAPER_TAU["viscosity"]
    # A direct flag replaces the file's scaled form (no spurious inconsistency error).
    case = resolve_case(_namespace(["--case", path, "--viscosity", str(0.2 / 12)]))
    assert scaled_viscosity(case.fluid) == pytest.approx(0.2, rel=1e-12)
    case = resolve_case(_namespace(["--case", "toughness", "--time", "10"]))
    assert case.time == 10.0
    assert case.rock == paper_case("toughness").rock


def test_builtin_cases_are_the_papers():
    assert set(BUILTIN_CASES) == {"viscosity", "transition", "toughness"}
    for name in BUILTIN_CASES:
        case = paper_case(name)
        assert case.rock.confining_stress == 20e6 and case.rock.pore_pressure == 10e6
        assert scaled_toughness(case.rock) == pytest.approx(3e6, rel=1e-12)
