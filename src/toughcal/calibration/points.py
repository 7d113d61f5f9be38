"""The unit of work of calibration sweeps: one toughness-dominated growth run, as plain data.

:func:`growth_point` takes a flat parameter dictionary (JSON-compatible, so sweeps can hash and
store it) and returns the run's numbers: the per-level staircase (for fits), the window errors
against the K vertex, circularity and apparent-toughness spread.

``strength`` is a rule of ``toughcal grow`` (``uniform``, ``calibrated``, ``corrected``) or
``geometric``, the pure geometric factor times ``strength_factor`` (no centring term), whose
levels calibrate the corrected model's A(d/r); ``factor_used`` in the results is then that
uniform level. ``model`` selects the elasticity back end: ``ddm`` (displacement
discontinuities, default) or ``blocks`` (the block-and-joint model, square grids only:
:mod:`toughcal.elasticity.blocks`), whose block is ``block_size_radii`` final radii wide
(default 16: far faces 8 radii from the fracture centre) with contacts of normal stiffness
``joint_stiffness_ratio`` E'/d (default 100).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from toughcal.calibration.fit import level_ratios
from toughcal.growth.runner import StrengthSpec, ToughnessRunSpec, run_toughness
from toughcal.materials import Case, Fluid, Injection, Rock, scaled_toughness
from toughcal.mesh.factory import MeshSpec
from toughcal.reference.radial import KVertex
from toughcal.validation import InputError, check_positive

__all__ = ["BLOCK_PARAMETERS", "POINT_DEFAULTS", "growth_point", "point_case"]

#: Defaults of a calibration point (the paper's toughness case, square grid, R = 40 d).
POINT_DEFAULTS: dict[str, Any] = {
    "mesh": "square",
    "element_size": 1.0,
    "rotation": 0.0,
    "seed": 0,
    "plane_strain_modulus": 5e9,
    "toughness": 3e6 / math.sqrt(32 / math.pi),
    "injection_rate": 0.01,
    "final_radius_cells": 40.0,
    "domain_cells": 2.3,
    "strength": "uniform",
    "strength_factor": 1.0,
    "ahead_pressure": "fracture",
    "confining_stress": 0.0,
    "pore_pressure": 0.0,
    "relation": "",
    "strength_convention": "",
    "model": "ddm",
    "block_size_radii": 16.0,
    "joint_stiffness_ratio": 100.0,
}
#: Parameters that only the block-and-joint model reads.
BLOCK_PARAMETERS = ("block_size_radii", "joint_stiffness_ratio")


def point_case(parameters: dict[str, Any]) -> Case:
    """The case of a point: its material and injection, with a final time late enough that the
    final radius stops the run (the K-vertex time of twice that radius)."""
    rock = Rock.from_plane_strain_modulus(
        parameters["plane_strain_modulus"],
        parameters["toughness"],
        0.3,
        confining_stress=parameters["confining_stress"],
        pore_pressure=parameters["pore_pressure"],
    )
    injection = Injection(parameters["injection_rate"])
    # Viscosity does not enter the uniform-pressure model; any positive value will do.
    draft = Case(rock, Fluid(1e-3), injection, time=1.0)
    final_radius = parameters["final_radius_cells"] * parameters["element_size"]
    modulus = parameters["plane_strain_modulus"]
    time = (
        (2.0 * final_radius / 0.8546) ** 2.5
        * scaled_toughness(rock)
        / (modulus * injection.injection_rate)
    )
    return Case(draft.rock, draft.fluid, injection, time=time, name="calibration")


def growth_point(parameters: dict[str, Any], progress=None) -> dict[str, Any]:
    """Run one calibration point; return JSON-compatible numbers (see module docstring).

    ``progress(fraction, info)`` is passed to the growth run (sweeps call without it)."""

    unknown = sorted(set(parameters) - set(POINT_DEFAULTS))
    if unknown:
        raise InputError(unknown[0], parameters[unknown[0]], "is not a calibration-point parameter")
    values = {**POINT_DEFAULTS, **parameters}
    model = values["model"]
    if model == "ddm":
        given = [name for name in BLOCK_PARAMETERS if name in parameters]
        if given:
            raise InputError(given[0], parameters[given[0]], "applies to model 'blocks' only")
    case = point_case(values)
    d = float(values["element_size"])
    final_radius = values["final_radius_cells"] * d
    block_options = {}
    if model == "blocks":
        block_options = {
            "block_size": check_positive("block_size_radii", values["block_size_radii"])
            * final_radius,
            "joint_stiffness": check_positive(
                "joint_stiffness_ratio", values["joint_stiffness_ratio"]
            )
            * values["plane_strain_modulus"]
            / d,
        }
    spec = ToughnessRunSpec(
        mesh=MeshSpec(
            kind=values["mesh"],
            element_size=d,
            domain_size=values["domain_cells"] * final_radius,
            rotation=values["rotation"],
            seed=int(values["seed"]),
        ),
        strength=StrengthSpec(
            rule=values["strength"],
            factor=values["strength_factor"],
            relation_path=values["relation"] or None,
            convention=values["strength_convention"] or None,
        ),
        ahead_pressure=values["ahead_pressure"],
        final_radius=final_radius,
        model=model,
        **block_options,
    )
    history = run_toughness(case, spec, progress=progress)
    vertex = KVertex(case)
    levels = level_ratios(history, vertex.radius)
    raw = history.volume_levels()
    # The strength factor a = sigma_t sqrt(d)/K_Ic of the cells that decide each level, for the
    # pore convention measured on its fracture-convention equivalent (sigma_t + sigma0 - p_pore +
    # p_net at break).
    first_cells = _first_cells_of_levels(history, raw)
    strength = history.tensile_strength[first_cells]
    if values["ahead_pressure"] == "pore":
        strength = (
            strength + (values["confining_stress"] - values["pore_pressure"]) + raw["net_pressure"]
        )
    factor_used = strength * math.sqrt(history.element_size) / case.rock.toughness
    if values["strength"] == "geometric":
        # sigma_t = factor g_j K_Ic/sqrt(d): the uniform level multiplying the geometric factor
        # is what the scaling law rescales (and what the corrected model's A(d/r) replaces).
        factor_used = np.full(first_cells.size, float(values["strength_factor"]))
    toughness_by_sector = history.apparent_toughness_by_sector(20.0 * history.element_size)
    filled = toughness_by_sector[toughness_by_sector > 0]
    spread = float(filled.max() / filled.min() - 1.0) if filled.size > 1 else None
    return {
        "model": model,
        "status": history.status,
        "events": history.n_events,
        "element_size": history.element_size,
        "n_cells": history.n_cells,
        "final_radius": history.final_equivalent_radius,
        "final_time": history.final_time,
        "circularity": history.circularity(),
        "centroid_circularity": history.centroid_circularity(),
        "drift": history.drift(),
        "toughness_spread": spread,
        "windows": history.radius_errors(vertex.radius),
        "levels": {
            "scaled_radius": levels["scaled_radius"].tolist(),
            "scaled_distance": levels["scaled_distance"].tolist(),
            "ratio": levels["ratio"].tolist(),
            "ratio_before": levels["ratio_before"].tolist(),
            "ratio_after": levels["ratio_after"].tolist(),
            # p sqrt(d)/K_Ic: dimensionless.
            "net_pressure": (raw["net_pressure"] * math.sqrt(d) / case.rock.toughness).tolist(),
            "factor_used": factor_used.tolist(),
        },
    }


def _first_cells_of_levels(history, levels) -> np.ndarray:
    """One cell that broke first at each level (the lowest index among that event's cells)."""
    last = levels["last_event"]
    first_events = np.concatenate(([1], last[:-1] + 1)) if last.size else last
    cells = np.full(first_events.size, -1, dtype=np.int64)
    order = np.argsort(history.break_event, kind="stable")
    events_sorted = history.break_event[order]
    position = np.searchsorted(events_sorted, first_events)
    cells[:] = order[position]
    return cells
