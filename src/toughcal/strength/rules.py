"""Tensile-strength fields for the tensile-strength propagation rule.

- :func:`uniform_strength`: the distinct element codes' default, sigma_t = a K_Ic / sqrt(d).
- :func:`read_strength_field` / :func:`write_strength_csv`: per-element strengths as CSV
  (columns ``element_id,x,y,area,tensile_strength``; element ids are mesh order, 0-based).

The calibrated relation lives in :mod:`toughcal.strength.relation`, the per-element geometric
correction in :mod:`toughcal.strength.correction` (:func:`geometric_factor`); both are assembled
per element by :func:`strength_field`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from toughcal.strength.correction import corrected_strength, geometric_factor
from toughcal.strength.files import read_strength_field
from toughcal.strength.relation import load_relation, mesh_family, relation_family
from toughcal.validation import InputError, check_positive, register

__all__ = [
    "STRENGTH_RULES",
    "register_strength_rule",
    "geometric_factor",
    "strength_field",
    "uniform_strength",
]


def uniform_strength(mesh, toughness: float, factor: float = 1.0) -> np.ndarray:
    """sigma_t = a K_Ic / sqrt(d) on every cell, d = sqrt(mean cell area) (Pa)."""
    toughness = check_positive("toughness", toughness, "Pa m^1/2")
    factor = check_positive("strength_factor", factor)
    return np.full(mesh.n_cells, factor * toughness / math.sqrt(mesh.element_size))


def strength_field(
    mesh,
    rock,
    injection_point=(0.0, 0.0),
    ahead_pressure: str = "fracture",
    corrected: bool = False,
    relation=None,
    family: str | None = None,
) -> np.ndarray:
    """Per-element calibrated tensile strength (Pa) for a radial fracture from ``injection_point``.

    Element j gets the relation of its mesh family evaluated at its distance r_j from the
    injection point (``toughcal.strength.relation``): assignable before the run, as a distinct
    element code needs. ``family`` overrides the mesh family (``relation_family(mesh, model)``:
    ``"blocks"`` for the block-and-joint model). ``corrected`` adds the per-element geometric
    correction. In the pore convention the values may be negative (the honest strength of that
    convention).
    """

    relation = relation or load_relation()
    offsets = mesh.centroids - np.asarray(injection_point, dtype=float)
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    if corrected:
        return corrected_strength(
            mesh, rock, injection_point, ahead_pressure, relation, family=family
        )
    return relation.tensile_strength(
        family or mesh_family(mesh),
        rock.toughness,
        mesh.element_size,
        distance,
        ahead_pressure,
        rock.confining_stress,
        rock.pore_pressure,
    )


# -- the registry of strength rules --------------------------------------------------------------
#: Strength rules: name -> builder ``(mesh, case, spec, run) -> (n_cells,) strengths (Pa)``, where
#: ``spec`` is the run's :class:`~toughcal.growth.runner.StrengthSpec` (factor, field_path,
#: relation_path, convention) and ``run`` its run specification (injection_point,
#: ahead_pressure, model). ``--strength`` and the study's rules are read from here.
STRENGTH_RULES: dict[str, Callable[..., np.ndarray]] = {}


def register_strength_rule(name: str, builder: Callable[..., np.ndarray]) -> None:
    """Make ``builder`` the strength rule ``name`` (called where the rule is implemented)."""
    register(STRENGTH_RULES, name, builder, "builder(mesh, case, spec, run)")


def _field_strength(mesh, case, spec, run) -> np.ndarray:

    strength = read_strength_field(spec.field_path, mesh)
    if run.ahead_pressure == "fracture" and np.any(strength <= 0.0):
        bad = int(np.flatnonzero(strength <= 0.0)[0])
        raise InputError(
            "strength_field",
            f"{spec.field_path}: element {bad}",
            "tensile_strength must be > 0 Pa in the fracture convention (a strength <= 0 breaks "
            "at zero injected volume)",
            repr(float(strength[bad])),
        )
    return strength


def _uniform(mesh, case, spec, run) -> np.ndarray:

    return uniform_strength(mesh, case.rock.toughness, spec.factor)


def _calibrated(mesh, case, spec, run) -> np.ndarray:
    return _relation_strength(mesh, case, spec, run, corrected=False)


def _corrected(mesh, case, spec, run) -> np.ndarray:
    return _relation_strength(mesh, case, spec, run, corrected=True)


def _relation_strength(mesh, case, spec, run, corrected: bool) -> np.ndarray:

    relation = load_relation(spec.relation_path)
    return strength_field(
        mesh,
        case.rock,
        run.injection_point,
        spec.convention or run.ahead_pressure,
        corrected=corrected,
        relation=relation,
        family=relation_family(mesh, run.model),
    )


def _geometric(mesh, case, spec, run) -> np.ndarray:
    """factor x g_j x K_Ic/sqrt(d) without the centring term: what the calibration fits the
    corrected model's A(d/r) from (square grids, fracture convention)."""

    factor = geometric_factor(mesh, run.injection_point, centring=False)
    return spec.factor * factor * case.rock.toughness / math.sqrt(mesh.element_size)


register_strength_rule("uniform", _uniform)
register_strength_rule("geometric", _geometric)
register_strength_rule("calibrated", _calibrated)
register_strength_rule("corrected", _corrected)
register_strength_rule("field", _field_strength)
