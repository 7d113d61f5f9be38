"""The numbers behind the report's figures, computed from growth histories (plain data).

:func:`growth_digest` turns one history (toughness-dominated or fluid-driven) into the arrays its
figures plot and the summary numbers its tables show, against its reference solution (the K
vertex for the uniform-pressure model, Dontsov 2016 for the fluid-driven one). Figures are drawn
from digests only (plus the history's mesh for the front), so that ``summary.json`` holds exactly
the numbers that are plotted.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

from toughcal.cases import build_case
from toughcal.growth.runner import toughness_summary
from toughcal.reference.radial import DontsovSolution, KVertex
from toughcal.validation import InputError

__all__ = [
    "APPARENT_TOUGHNESS_MINIMUM_CELLS",
    "growth_digest",
    "history_case",
    "net_pressure_sawtooth",
    "binned_profile",
    "fluid_model",
]

#: Apparent toughness by sector is averaged over the breaks at R_eq >= this many element sizes
#: (the initial disc and the first rings are dominated by the staircase).
APPARENT_TOUGHNESS_MINIMUM_CELLS = 10.0


#: Where the fluid-driven model's run assembly may live, and the names the study needs from it.
_FLUID_MODULES = ("toughcal.growth.hydraulic_runner", "toughcal.growth.hydraulic")
_FLUID_NAMES = ("HydraulicRunSpec", "run_hydraulic", "hydraulic_summary")


def fluid_model() -> dict[str, Any] | None:
    """The fluid-driven model's entry points (``HydraulicRunSpec``, ``run_hydraulic``,
    ``hydraulic_summary``), or None when this version of toughcal does not have them."""
    for module_name in _FLUID_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name is not None and module_name.startswith(error.name):
                continue
            raise
        if all(hasattr(module, name) for name in _FLUID_NAMES):
            return {name: getattr(module, name) for name in _FLUID_NAMES}
    return None


def history_case(history):
    """The case a history was run on (from its metadata)."""

    parameters = history.metadata.get("case_parameters")
    if not parameters:
        raise InputError("history", "metadata", "must carry the case parameters of the run")
    return build_case(dict(parameters), str(history.metadata.get("case", "custom")))


def net_pressure_sawtooth(history) -> dict[str, np.ndarray]:
    """Net pressure against time of a uniform-pressure run, at the events.

    Between events the configuration is fixed and the injection rate constant, so the net pressure
    grows as t (p proportional to the volume): from ``p_after[k]`` at t_k to ``p_after[k] t/t_k``
    just before the next event, where it breaks at ``p_before[k+1]``. Returned as the points
    (t_k, p_after_k) and (t_k+1, p_before_k+1) in time order (``time``, ``net_pressure``).
    """
    time = history.event_time
    before = history.event_net_pressure
    after = history.event_net_pressure_after
    points_t, points_p = [], []
    for k in range(1, time.size):
        if k > 1:
            points_t.append(time[k - 1])
            points_p.append(after[k - 1])
        points_t.append(time[k])
        points_p.append(before[k])
    if time.size > 1 and history.final_time > time[-1]:
        points_t += [time[-1], history.final_time]
        points_p += [after[-1], history.final_net_pressure]
    return {"time": np.asarray(points_t), "net_pressure": np.asarray(points_p)}


def _uniform_net_pressure_at(history, time: float) -> float:
    """Net pressure of a uniform-pressure run at a time (see :func:`net_pressure_sawtooth`)."""
    times = history.event_time
    index = int(np.searchsorted(times, time, side="right") - 1)
    if index <= 0:
        return float(history.event_net_pressure[1] * time / times[1]) if times.size > 1 else 0.0
    return float(history.event_net_pressure_after[index] * time / times[index])


def binned_profile(distance: np.ndarray, values: np.ndarray, width: float) -> dict[str, list]:
    """Mean, min and max of ``values`` in bins of ``distance`` of the given width (empty bins
    are left out): what the profile figures draw for the model's cells."""
    index = np.floor(np.asarray(distance) / width).astype(np.int64)
    rows = {"r": [], "mean": [], "min": [], "max": [], "count": []}
    for bin_index in np.unique(index):
        inside = index == bin_index
        chosen = np.asarray(values)[inside]
        rows["r"].append(float(np.mean(np.asarray(distance)[inside])))
        rows["mean"].append(float(np.mean(chosen)))
        rows["min"].append(float(np.min(chosen)))
        rows["max"].append(float(np.max(chosen)))
        rows["count"].append(int(inside.sum()))
    return rows


def _reference_of(history, case):

    if history.metadata.get("model") == "hydraulic":
        return "dontsov", DontsovSolution(case)
    return "k_vertex", KVertex(case)


def _summary_of(history, case, kind: str) -> dict[str, Any]:
    if kind == "k_vertex":
        return toughness_summary(history, case)
    model = fluid_model()
    if model is not None and hasattr(history, "step_time"):
        return model["hydraulic_summary"](history, case)
    raise InputError("history", "fluid-driven", "needs toughcal.growth.hydraulic to be summarised")


def growth_digest(history, case=None, *, label: str = "") -> dict[str, Any]:
    """Every number the report shows for one history (see the module docstring)."""
    case = case or history_case(history)
    kind, reference = _reference_of(history, case)
    summary = _summary_of(history, case, kind)
    d = history.element_size
    toughness = case.rock.toughness
    levels = history.volume_levels()
    level_reference = np.asarray(reference.radius(levels["time"]), dtype=float)
    sectors = history.apparent_toughness_by_sector(APPARENT_TOUGHNESS_MINIMUM_CELLS * d)
    filled = sectors > 0
    apparent = np.where(filled, sectors / toughness, np.nan)
    spread = float(np.nanmax(apparent) / np.nanmin(apparent) - 1.0) if filled.sum() > 1 else None
    metadata = history.metadata
    strength = metadata.get("strength", {})
    digest: dict[str, Any] = {
        "label": label,
        "model": metadata.get("model", "toughness"),
        "case": case.name,
        "mesh": metadata.get("mesh_kind", ""),
        "strength_rule": strength.get("rule", ""),
        "strength_factor": strength.get("factor"),
        "reference": kind,
        "element_size": d,
        "n_cells": history.n_cells,
        "summary": summary,
        "windows": summary.get("radius_windows") or history.radius_errors(reference.radius),
        "levels": {
            "time": levels["time"],
            "radius": levels["radius"],
            "radius_before": levels["radius_before"],
            "radius_after": levels["radius_after"],
            "reference_radius": level_reference,
            "scaled_radius": levels["radius"] / d,
            "radius_ratio": levels["radius"] / level_reference,
        },
        "front": {
            "equivalent_radius": history.final_equivalent_radius,
            "reference_radius": float(reference.radius(history.final_time)),
            "sector_radii": history.sector_radii(),
            "circularity": history.circularity(),
            "broken_elements": int(np.count_nonzero(history.break_event >= 0)),
            "events": history.n_events,
        },
        "apparent_toughness": {
            "minimum_radius": APPARENT_TOUGHNESS_MINIMUM_CELLS * d,
            "sector_angle_degrees": (np.arange(sectors.size) + 0.5) * 360.0 / sectors.size,
            "ratio": [None if not math.isfinite(v) else float(v) for v in apparent],
            "spread": spread,
        },
        "snapshots": _snapshots(history, reference, kind),
    }
    if kind == "k_vertex":
        sawtooth = net_pressure_sawtooth(history)
        digest["net_pressure_series"] = {
            "time": sawtooth["time"],
            "net_pressure": sawtooth["net_pressure"],
            "reference_time": np.geomspace(
                max(history.event_time[1] if history.n_events else 1e-3, 1e-12),
                history.final_time,
                120,
            ),
        }
        digest["net_pressure_series"]["reference_net_pressure"] = np.asarray(
            reference.net_pressure_at_injection(digest["net_pressure_series"]["reference_time"]),
            dtype=float,
        )
    else:
        digest["injection_series"] = _injection_series(history, reference)
    return digest


def _snapshots(history, reference, kind: str) -> list[dict[str, Any]]:
    """Openings (and net pressures) of the broken cells at the snapshot times, binned by distance
    from the injection point (bins of one element size), beside the reference profiles."""
    rows = []
    offsets = history.centroids - history.injection_point
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    pressures = getattr(history, "snapshot_net_pressures", None)
    for index, time in enumerate(history.snapshot_times):
        time = float(time)
        openings = history.snapshot_openings[index]
        broken = openings > 0
        if not np.any(broken):
            continue
        radius = float(reference.radius(time))
        rho = np.linspace(0.0, 0.995, 80)
        row = {
            "time": time,
            "model_radius": float(history.radius_at(np.array([time]))[0]),
            "reference_radius": radius,
            "opening": binned_profile(distance[broken], openings[broken], history.element_size),
            "reference_r": rho * radius,
            "reference_opening": np.asarray(reference.opening(time, rho), dtype=float),
        }
        rho_p = np.linspace(0.02, 0.98, 60)
        row["reference_pressure_r"] = rho_p * radius
        row["reference_net_pressure"] = np.asarray(reference.net_pressure(time, rho_p), float)
        if kind == "k_vertex":
            row["net_pressure"] = _uniform_net_pressure_at(history, time)
        elif pressures is not None and np.asarray(pressures).shape[0] > index:
            values = np.asarray(pressures[index])
            row["net_pressure_profile"] = binned_profile(
                distance[broken], values[broken], history.element_size
            )
        rows.append(row)
    return rows


def _injection_series(history, reference) -> dict[str, Any]:
    """Opening and net pressure of the source cell over time (fluid-driven runs)."""
    time = np.asarray(getattr(history, "step_time", np.zeros(0)), dtype=float)
    series: dict[str, Any] = {
        "time": time,
        "opening": np.asarray(getattr(history, "step_source_opening", np.zeros(0)), float),
        "net_pressure": np.asarray(
            getattr(history, "step_source_net_pressure", np.zeros(0)), float
        ),
        "radius": np.asarray(getattr(history, "step_equivalent_radius", np.zeros(0)), float),
    }
    if time.size:
        grid = np.geomspace(max(time[0], history.final_time * 1e-4), history.final_time, 120)
        series["reference_time"] = grid
        series["reference_radius"] = np.asarray(reference.radius(grid), float)
        series["reference_opening"] = np.asarray(reference.opening_at_injection(grid), float)
        series["reference_net_pressure"] = np.asarray(
            reference.net_pressure_at_injection(grid), float
        )
    return series
