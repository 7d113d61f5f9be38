"""Flags shared by every subcommand, and how they become a :class:`~toughcal.materials.Case`."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from toughcal.cases import CASE_PARAMETERS, build_case, case_parameters
from toughcal.materials import Case
from toughcal.validation import InputError, SolverError

__all__ = [
    "add_case_arguments",
    "resolve_case",
    "case_sections",
    "print_json",
    "to_jsonable",
    "parse_point",
]

_HELP = {
    "youngs_modulus": "Young's modulus E (Pa)",
    "plane_strain_modulus": "plane-strain modulus E' = E/(1-nu^2) (Pa), instead of E",
    "poisson_ratio": "Poisson's ratio nu, in (-1, 0.5) (default 0.3)",
    "toughness": "mode I fracture toughness K_Ic (Pa m^1/2)",
    "scaled_toughness": "K' = (32/pi)^(1/2) K_Ic (Pa m^1/2), instead of K_Ic",
    "viscosity": "fluid dynamic viscosity mu (Pa s)",
    "scaled_viscosity": "mu' = 12 mu (Pa s), instead of mu",
    "leak_off": "Carter leak-off coefficient C_L (m/s^1/2, default 0)",
    "injection_rate": "injection rate Q0 (m^3/s)",
    "time": "injection time t (s)",
    "confining_stress": "confining (minimum) stress sigma0, compression positive (Pa)",
    "pore_pressure": "pore pressure, positive (Pa)",
}


class _FloatFlag(argparse.Action):
    """Store a float, turning a malformed number into a message that names the flag."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            value = float(values)
        except ValueError:
            raise InputError(self.dest, values, "must be a number") from None
        setattr(namespace, self.dest, value)


def add_case_arguments(parser: argparse.ArgumentParser, *, time_flag: bool = True) -> None:
    """Add ``--case`` and the physical flags of PHYSICS.md section 1 to ``parser``."""
    group = parser.add_argument_group("case (flags override --case)")
    group.add_argument(
        "--case",
        metavar="NAME|FILE.toml",
        help="built-in case (viscosity, transition, toughness: the paper's) or a TOML case file",
    )
    for name, help_text in _HELP.items():
        if name == "time" and not time_flag:
            continue
        group.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            action=_FloatFlag,
            default=None,
            metavar="X",
            help=help_text,
        )


def case_sections(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """The raw TOML sections of ``--case`` (empty for a built-in case or none)."""
    return case_parameters(getattr(args, "case", None))[1]


def resolve_case(args: argparse.Namespace, *, require_time: bool = True) -> Case:
    """Merge ``--case`` and the flags (flags win) into a validated case."""
    name = getattr(args, "case", None)
    parameters, _ = case_parameters(name)
    flagged = {
        key: getattr(args, key) for key in CASE_PARAMETERS if getattr(args, key, None) is not None
    }
    for key in flagged:
        # A flag replaces both the direct and the scaled form of its parameter in the case;
        # two flags for the same parameter (E and E') are kept, and checked for consistency.
        partner = _PARTNERS.get(key)
        if partner is not None and partner not in flagged:
            parameters.pop(partner, None)
    parameters.update(flagged)
    label = name if name else "custom"
    return build_case(parameters, name=str(label), require_time=require_time)


_PARTNERS = {
    "youngs_modulus": "plane_strain_modulus",
    "plane_strain_modulus": "youngs_modulus",
    "toughness": "scaled_toughness",
    "scaled_toughness": "toughness",
    "viscosity": "scaled_viscosity",
    "scaled_viscosity": "viscosity",
}


def parse_point(parameter: str, text: str) -> tuple[float, float]:
    """Parse ``X,Y`` into two finite floats."""
    parts = str(text).split(",")
    try:
        x, y = (float(part) for part in parts)
    except ValueError:
        raise InputError(parameter, text, "must be two numbers X,Y (m)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(parameter, text, "must be two finite numbers X,Y (m)")
    return x, y


def to_jsonable(value: Any, *, strict: bool = False, where: str = "output") -> Any:
    """Convert numpy scalars/arrays and nested containers into JSON-ready Python objects.

    Non-finite floats become ``None`` so that the output is strict JSON; with ``strict`` they
    raise :class:`~toughcal.validation.SolverError` naming the field instead (what the CLI's
    JSON and summary files use: a quantity that has no value must say so with an explicit
    ``None``, never by a NaN turned silently into null).
    """
    if isinstance(value, dict):
        return {
            str(key): to_jsonable(item, strict=strict, where=f"{where}.{key}")
            for key, item in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [
            to_jsonable(item, strict=strict, where=f"{where}[{index}]")
            for index, item in enumerate(value)
        ]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), strict=strict, where=where)
    if isinstance(value, (np.floating, float)):
        number = float(value)
        if math.isfinite(number):
            return number
        if strict:
            raise SolverError(f"{where} = {number!r}: a non-finite result is never printed")
        return None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def print_json(document: dict[str, Any]) -> None:
    """Print one strict JSON document; NaN or inf anywhere raises SolverError (exit 1)."""
    text = json.dumps(to_jsonable(document, strict=True), indent=2, allow_nan=False)
    sys.stdout.write(text + "\n")
