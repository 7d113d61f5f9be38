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

import numpy as np

from toughcal.strength.correction import corrected_strength, geometric_factor
from toughcal.strength.relation import load_relation, mesh_family
from toughcal.validation import check_positive

__all__ = [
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
