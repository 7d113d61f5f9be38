"""Case files and built-in cases, shared by every subcommand.

A case file is TOML with sections ``[rock]``, ``[fluid]``, ``[injection]`` (and, read by the
subcommands that need them, ``[mesh]`` and ``[strength]``). Keys are the long CLI flag names with
``_`` for ``-``: ``youngs_modulus`` or ``plane_strain_modulus``, ``poisson_ratio``, ``toughness``
or ``scaled_toughness``, ``confining_stress``, ``pore_pressure`` under ``[rock]``;
``viscosity`` or ``scaled_viscosity``, ``leak_off`` under ``[fluid]``; ``injection_rate`` and
``time`` under ``[injection]``.

The paper's three cases (docs/physics.md section 1) are built in as ``viscosity``, ``transition``
and
``toughness``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from toughcal.materials import (
    Case,
    Fluid,
    Injection,
    Rock,
    toughness_from_scaled,
    youngs_modulus_from_plane_strain,
)
from toughcal.validation import (
    InputError,
    check_finite,
    check_poisson_ratio,
    check_positive,
)

__all__ = [
    "CASE_PARAMETERS",
    "SECTIONS",
    "BUILTIN_CASES",
    "builtin_case_parameters",
    "read_case_file",
    "case_parameters",
    "build_case",
    "case_as_parameters",
]

#: Parameter -> TOML section for the physical parameters every subcommand shares.
CASE_PARAMETERS: dict[str, str] = {
    "youngs_modulus": "rock",
    "plane_strain_modulus": "rock",
    "poisson_ratio": "rock",
    "toughness": "rock",
    "scaled_toughness": "rock",
    "confining_stress": "rock",
    "pore_pressure": "rock",
    "viscosity": "fluid",
    "scaled_viscosity": "fluid",
    "leak_off": "fluid",
    "injection_rate": "injection",
    "time": "injection",
}
SECTIONS = ("rock", "fluid", "injection", "mesh", "strength")

# The paper's set-up (seed Section 2): E' and mu' as printed, K' = 3e6 (K_Ic = 0.940 MPa m^1/2),
# nu = 0.3, 20 MPa confining stress, 10 MPa pore pressure. The transition case uses mu' = 0.01,
# the only value that reproduces its stated tau = 217 (docs/physics.md section 1).
_PAPER_COMMON = {
    "poisson_ratio": 0.3,
    "scaled_toughness": 3.0e6,
    "confining_stress": 20.0e6,
    "pore_pressure": 10.0e6,
    "injection_rate": 0.01,
    "time": 1000.0,
    "leak_off": 0.0,
}
BUILTIN_CASES: dict[str, dict[str, float]] = {
    "viscosity": {**_PAPER_COMMON, "plane_strain_modulus": 20.0e9, "scaled_viscosity": 0.2},
    "transition": {**_PAPER_COMMON, "plane_strain_modulus": 20.0e9, "scaled_viscosity": 0.01},
    "toughness": {**_PAPER_COMMON, "plane_strain_modulus": 5.0e9, "scaled_viscosity": 0.01},
}


def builtin_case_parameters(name: str) -> dict[str, float]:
    """The flat parameter dictionary of a built-in case."""
    if name not in BUILTIN_CASES:
        raise InputError("case", name, f"must be one of {', '.join(BUILTIN_CASES)} or a .toml file")
    return dict(BUILTIN_CASES[name])


def read_case_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse a TOML case file into its sections, refusing unknown sections and keys."""
    path = Path(path)
    if not path.is_file():
        raise InputError(
            "case", str(path), "must be a built-in case name or an existing .toml file"
        )
    try:
        with path.open("rb") as handle:
            document = tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise InputError("case", str(path), "must be valid TOML", str(error)) from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError("case", str(path), "must be a readable TOML file", str(error)) from None
    sections: dict[str, dict[str, Any]] = {}
    for section, content in document.items():
        if section == "name" and isinstance(content, str):
            continue
        if section not in SECTIONS:
            raise InputError(
                "case", f"{path}: [{section}]", f"sections must be among {', '.join(SECTIONS)}"
            )
        if not isinstance(content, dict):
            raise InputError("case", f"{path}: {section}", "must be a [section] table")
        sections[section] = dict(content)
    for key, section in CASE_PARAMETERS.items():
        for other in ("rock", "fluid", "injection"):
            if other != section and key in sections.get(other, {}):
                raise InputError(
                    "case", f"{path}: [{other}] {key}", f"{key} belongs in section [{section}]"
                )
    for section in ("rock", "fluid", "injection"):
        for key in sections.get(section, {}):
            if CASE_PARAMETERS.get(key) != section:
                allowed = sorted(k for k, s in CASE_PARAMETERS.items() if s == section)
                raise InputError(
                    "case",
                    f"{path}: [{section}] {key}",
                    f"keys of [{section}] are {', '.join(allowed)}",
                )
    return sections


def case_parameters(case: str | None) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Flat physical parameters and the raw sections of a case name or file (empty for None)."""
    if case is None:
        return {}, {}
    if case in BUILTIN_CASES:
        return builtin_case_parameters(case), {}
    if not str(case).endswith(".toml") and not Path(case).exists():
        builtin_case_parameters(case)  # raises with the list of names
    sections = read_case_file(case)
    flat: dict[str, Any] = {}
    for section in ("rock", "fluid", "injection"):
        flat.update(sections.get(section, {}))
    return flat, sections


def _pick(
    parameters: dict[str, Any],
    direct: str,
    scaled: str,
    to_direct,
    required: bool,
) -> float | None:
    """Resolve a parameter given directly or through its scaled form, checking consistency."""
    value = parameters.get(direct)
    scaled_value = parameters.get(scaled)
    if value is not None:
        value = check_finite(direct, value)
    if scaled_value is not None:
        scaled_value = check_finite(scaled, scaled_value)
        converted = to_direct(scaled_value)
        if value is not None and not math.isclose(value, converted, rel_tol=1e-6):
            raise InputError(
                direct,
                value,
                f"must agree with {scaled} = {scaled_value:g} (which gives {converted:.6g}) "
                "to 1e-6, or give only one of them",
            )
        value = converted
    if value is None and required:
        raise InputError(
            direct,
            None,
            f"is required: give --{direct.replace('_', '-')} "
            f"or --{scaled.replace('_', '-')} (or a --case)",
        )
    return value


def build_case(
    parameters: dict[str, Any], name: str = "custom", *, require_time: bool = True
) -> Case:
    """Build a validated :class:`Case` from a flat dictionary of long parameter names."""
    unknown = sorted(set(parameters) - set(CASE_PARAMETERS))
    if unknown:
        raise InputError(unknown[0], parameters[unknown[0]], "is not a case parameter")
    poisson_ratio = parameters.get("poisson_ratio", 0.3)
    poisson_ratio = check_poisson_ratio(poisson_ratio)
    modulus = _pick(
        parameters,
        "youngs_modulus",
        "plane_strain_modulus",
        lambda e_prime: youngs_modulus_from_plane_strain(e_prime, poisson_ratio),
        required=True,
    )
    toughness = _pick(
        parameters, "toughness", "scaled_toughness", toughness_from_scaled, required=True
    )
    viscosity = _pick(
        parameters,
        "viscosity",
        "scaled_viscosity",
        lambda mu_prime: check_positive("scaled_viscosity", mu_prime, "Pa s") / 12.0,
        required=True,
    )
    rock = Rock(
        youngs_modulus=modulus,
        toughness=toughness,
        poisson_ratio=poisson_ratio,
        confining_stress=parameters.get("confining_stress", 0.0),
        pore_pressure=parameters.get("pore_pressure", 0.0),
    )
    fluid = Fluid(viscosity=viscosity, leak_off=parameters.get("leak_off", 0.0))
    if parameters.get("injection_rate") is None:
        raise InputError("injection_rate", None, "is required: give --injection-rate (or a --case)")
    injection = Injection(injection_rate=parameters["injection_rate"])
    time = parameters.get("time")
    if time is None:
        if require_time:
            raise InputError("time", None, "is required: give --time (or a --case)")
        time = 1.0
    return Case(rock=rock, fluid=fluid, injection=injection, time=time, name=name)


def case_as_parameters(case: Case) -> dict[str, float]:
    """The flat, unscaled parameters of a case (for summaries and sweep records)."""
    return {
        "youngs_modulus": case.rock.youngs_modulus,
        "poisson_ratio": case.rock.poisson_ratio,
        "toughness": case.rock.toughness,
        "confining_stress": case.rock.confining_stress,
        "pore_pressure": case.rock.pore_pressure,
        "viscosity": case.fluid.viscosity,
        "leak_off": case.fluid.leak_off,
        "injection_rate": case.injection.injection_rate,
        "time": case.time,
    }
