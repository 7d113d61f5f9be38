"""The calibration study behind ``toughcal calibrate``: sweeps -> fitted relation -> verification.

1. **Fit sweep**: uniform strength (a = 1), fracture convention, on each mesh family (several
   seeds for the random ones) to R = 40 d. By the strength scaling law (``fit``), each break
   level gives the factor that would centre it on the K vertex; a(d/r) = a_inf (1 + b d/r) is
   fitted per family over the levels with R >= 8 d, and the net pressure at break of the
   calibrated fracture, c(d/r) = p_c (4 r/pi)^(1/2)/K_Ic, likewise (the pore convention needs it).
2. **Verification sweep**: the fitted relation, on square grids for several (E', K_Ic, Q0, d)
   combinations and both pressure conventions (the pore one over a range of the group
   G = (sigma0 - p_pore) d^(1/2)/K_Ic), and on the other families; each window of R/d reports the
   radius error against the K vertex with its staircase band, beside a = 1 and the best constant
   a (both from the fit runs through the scaling law, which is exact for uniform strengths).
"""

from __future__ import annotations

import datetime
import math
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..geometric_correction import CORRECTED_FAMILY
from ..results import RADIUS_WINDOWS
from .fit import K_VERTEX_EXPONENT, fit_relation
from .relation import FamilyRelation, LinearFactor, StrengthRelation

__all__ = [
    "CalibrationPlan",
    "fit_points",
    "verification_points",
    "fit_from_rows",
    "verification_table",
    "constant_factor_errors",
]

#: Parameter combinations for the universality check (two decades of E', K_Ic and Q0, d 0.5-4 m).
COMBINATIONS: tuple[dict[str, float], ...] = (
    {"plane_strain_modulus": 5e9, "toughness": 0.94e6, "injection_rate": 0.01, "element_size": 1.0},
    {
        "plane_strain_modulus": 50e9,
        "toughness": 0.94e6,
        "injection_rate": 0.001,
        "element_size": 2.0,
    },
    {"plane_strain_modulus": 0.5e9, "toughness": 0.3e6, "injection_rate": 0.1, "element_size": 0.5},
    {"plane_strain_modulus": 20e9, "toughness": 3.0e6, "injection_rate": 0.01, "element_size": 4.0},
    {"plane_strain_modulus": 5e9, "toughness": 9.4e6, "injection_rate": 0.05, "element_size": 1.5},
)
#: Values of G = (sigma0 - p_pore) sqrt(d)/K_Ic for the pore convention (with p_pore = 0).
PORE_GROUPS = (0.0, 1.0, 10.0)


@dataclass(frozen=True)
class CalibrationPlan:
    """Sizes of the calibration sweeps (``quick`` for tests: smaller fractures, fewer points)."""

    final_radius_cells: float = 40.0
    families: tuple[str, ...] = ("square", "perturbed", "triangles", "polygons")
    seeds: tuple[int, ...] = (0, 1)
    combinations: tuple[dict[str, float], ...] = COMBINATIONS
    pore_groups: tuple[float, ...] = PORE_GROUPS
    minimum_scaled_radius: float = 8.0
    windows: tuple[tuple[float, float], ...] = RADIUS_WINDOWS
    relation_path: str = ""
    corrected: bool = True

    @classmethod
    def quick(cls) -> CalibrationPlan:
        return cls(
            final_radius_cells=20.0,
            families=("square", "triangles"),
            seeds=(0,),
            combinations=COMBINATIONS[:2],
            pore_groups=(1.0,),
        )


def _family_seeds(plan: CalibrationPlan, family: str) -> Sequence[int]:
    return (0,) if family == "square" else plan.seeds


def fit_points(plan: CalibrationPlan) -> list[dict[str, Any]]:
    """Runs for the fit (fracture convention, factor 1): the uniform strength on every family and
    seed, and the geometric factor without centring on the square grid (the corrected model's
    A(d/r), used on every family: the geometric factor carries what differs between them)."""
    points = [
        {"mesh": family, "seed": seed, "final_radius_cells": plan.final_radius_cells}
        for family in plan.families
        for seed in _family_seeds(plan, family)
    ]
    if plan.corrected:
        points.append(
            {
                "mesh": "square",
                "strength": "geometric",
                "final_radius_cells": plan.final_radius_cells,
            }
        )
    return points


def fit_family(parameters: dict[str, Any]) -> str:
    """The relation family a fit run belongs to."""
    return CORRECTED_FAMILY if parameters.get("strength") == "geometric" else parameters["mesh"]


def verification_points(plan: CalibrationPlan, relation_path: str) -> list[dict[str, Any]]:
    """Runs with the calibrated relation (see the module docstring)."""
    points: list[dict[str, Any]] = []
    common = {
        "strength": "calibrated",
        "final_radius_cells": plan.final_radius_cells,
        "relation": relation_path,
    }
    for combination in plan.combinations:
        points.append({**common, **combination, "mesh": "square"})
        for group in plan.pore_groups:
            stress = group * combination["toughness"] / math.sqrt(combination["element_size"])
            points.append(
                {
                    **common,
                    **combination,
                    "mesh": "square",
                    "ahead_pressure": "pore",
                    "confining_stress": stress,
                }
            )
    # The naive use of the fracture relation in a pore-convention code, for contrast.
    combination = plan.combinations[0]
    for group in plan.pore_groups:
        stress = group * combination["toughness"] / math.sqrt(combination["element_size"])
        points.append(
            {
                **common,
                **combination,
                "mesh": "square",
                "ahead_pressure": "pore",
                "confining_stress": stress,
                "strength_convention": "fracture",
            }
        )
    for family in plan.families:
        if family == "square":
            continue
        for seed in _family_seeds(plan, family):
            points.append({**common, "mesh": family, "seed": seed})
    if plan.corrected:
        corrected = {**common, "strength": "corrected"}
        for family in plan.families:
            for seed in _family_seeds(plan, family):
                points.append({**corrected, "mesh": family, "seed": seed})
    return points


def _levels(row_results: dict[str, Any]) -> dict[str, np.ndarray]:
    return {key: np.asarray(value, dtype=float) for key, value in row_results["levels"].items()}


def fit_from_rows(
    records: Sequence[dict[str, Any]], plan: CalibrationPlan, provenance: dict[str, Any]
) -> tuple[StrengthRelation, dict[str, dict[str, np.ndarray]]]:
    """Fit every family's strength and pressure factors from the fit sweep's records.

    Returns the relation and, per family, the pooled level data (for figures and residuals).
    """
    families: dict[str, FamilyRelation] = {}
    pooled: dict[str, dict[str, np.ndarray]] = {}
    by_family: dict[str, list[dict[str, np.ndarray]]] = {}
    for record in records:
        if record["status"] != "finished":
            continue
        by_family.setdefault(fit_family(record["parameters"]), []).append(
            _levels(record["results"])
        )
    for family, runs in sorted(by_family.items()):
        distance = np.concatenate([run["scaled_distance"] for run in runs])
        ratio = np.concatenate([run["ratio"] for run in runs])
        used = np.concatenate([run["factor_used"] for run in runs])
        pressure = np.concatenate([run["net_pressure"] for run in runs])
        centring = used * ratio ** (1.0 / K_VERTEX_EXPONENT)
        strength_fit = fit_relation(distance, centring, plan.minimum_scaled_radius)
        # The calibrated fracture breaks the level at the pressure the a = 1 run had, scaled by
        # the fitted factor over the factor used (scaling law).
        scaled_pressure = pressure * strength_fit(1.0 / distance) / used
        pressure_factor = scaled_pressure * np.sqrt(4.0 * distance / math.pi)
        pressure_fit = fit_relation(distance, pressure_factor, plan.minimum_scaled_radius)
        families[family] = FamilyRelation(
            family=family,
            strength=LinearFactor(strength_fit.limit, strength_fit.slope),
            pressure=LinearFactor(pressure_fit.limit, pressure_fit.slope),
            fit={
                "levels": strength_fit.count,
                "runs": len(runs),
                "rms_relative_residual": strength_fit.rms,
                "pressure_rms_relative_residual": pressure_fit.rms,
                "scaled_distance_range": [
                    1.0 / strength_fit.x_range[1],
                    1.0 / strength_fit.x_range[0],
                ],
            },
        )
        pooled[family] = {
            "scaled_distance": distance,
            "centring": centring,
            "pressure_factor": pressure_factor,
        }
    relation = StrengthRelation(families=families, provenance=provenance)
    return relation, pooled


def constant_factor_errors(
    levels: dict[str, np.ndarray], factor: float, windows: Sequence[tuple[float, float]]
) -> list[float | None]:
    """Window-mean radius errors of a uniform-strength run rescaled to another uniform factor
    (exact by the scaling law: each ratio scales by (factor/used)^(-2/5))."""
    ratio = levels["ratio"] * (factor / levels["factor_used"]) ** (-K_VERTEX_EXPONENT)
    errors: list[float | None] = []
    for low, high in windows:
        inside = (levels["scaled_radius"] >= low) & (levels["scaled_radius"] < high)
        errors.append(float(np.mean(ratio[inside]) - 1.0) if np.any(inside) else None)
    return errors


def best_constant_factor(levels: dict[str, np.ndarray], windows) -> float | None:
    """The uniform factor that centres the mean over all the windows together (None: no level
    in the windows)."""
    low, high = windows[0][0], windows[-1][1]
    inside = (levels["scaled_radius"] >= low) & (levels["scaled_radius"] < high)
    if not np.any(inside):
        return None
    centring = levels["factor_used"][inside] * levels["ratio"][inside] ** (1 / K_VERTEX_EXPONENT)
    weights = (centring / levels["factor_used"][inside]) ** K_VERTEX_EXPONENT
    return float(
        np.mean(levels["factor_used"][inside]) * np.mean(weights) ** (1 / K_VERTEX_EXPONENT)
    )


def verification_table(
    fit_records: Sequence[dict[str, Any]],
    verification_records: Sequence[dict[str, Any]],
    windows: Sequence[tuple[float, float]],
) -> list[dict[str, Any]]:
    """One row per verification run: its window errors with the relation, beside a = 1 and the
    best constant a of the same mesh family (from the fit runs)."""
    baseline: dict[str, dict[str, np.ndarray]] = {}
    for record in fit_records:
        parameters = record["parameters"]
        if (
            record["status"] == "finished"
            and parameters.get("seed", 0) == 0
            and parameters.get("strength", "uniform") == "uniform"
        ):
            baseline[parameters["mesh"]] = _levels(record["results"])
    rows = []
    for record in verification_records:
        parameters = record["parameters"]
        if record["status"] != "finished":
            rows.append({"parameters": parameters, "status": record["status"]})
            continue
        family = parameters["mesh"]
        results = record["results"]
        group = (parameters.get("confining_stress", 0.0) - parameters.get("pore_pressure", 0.0)) * (
            math.sqrt(parameters.get("element_size", 1.0)) / parameters.get("toughness", 0.94e6)
        )
        row = {
            "mesh": family,
            "seed": parameters.get("seed", 0),
            "ahead_pressure": parameters.get("ahead_pressure", "fracture"),
            "rule": _rule_label(parameters),
            "pore_group": group,
            "plane_strain_modulus": parameters.get("plane_strain_modulus"),
            "toughness": parameters.get("toughness"),
            "injection_rate": parameters.get("injection_rate"),
            "element_size": parameters.get("element_size"),
            "status": results["status"],
            "circularity": results["circularity"],
            "relation": [window.get("mean") for window in results["windows"]],
            "relation_band": [
                [window.get("band_low"), window.get("band_high")] for window in results["windows"]
            ],
        }
        if row["rule"] == "corrected":
            row["centroid_circularity"] = results.get("centroid_circularity")
            row["drift"] = results.get("drift")
        best = best_constant_factor(baseline[family], windows) if family in baseline else None
        if best is not None:
            levels = baseline[family]
            row["uniform_a1"] = constant_factor_errors(levels, 1.0, windows)
            row["best_constant_factor"] = best
            row["best_constant"] = constant_factor_errors(levels, best, windows)
        rows.append(row)
    return rows


def _rule_label(parameters: dict[str, Any]) -> str:
    if parameters.get("strength") == "corrected":
        return "corrected"
    naive = (
        parameters.get("strength_convention", "") == "fracture"
        and parameters.get("ahead_pressure", "fracture") == "pore"
    )
    return "fracture relation in a pore code (naive)" if naive else "relation"


def verification_bands(
    table: Sequence[dict[str, Any]], windows: Sequence[tuple[float, float]]
) -> dict[str, list[dict[str, float]]]:
    """Per mesh family and window: the range of the relation's mean errors over the verification
    runs and the widest staircase band (what ``toughcal strength`` reports as the error band)."""
    bands: dict[str, list[dict[str, float]]] = {}
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in table:
        if "relation" not in row:
            continue
        if row.get("rule") == "relation":
            groups.setdefault(row["mesh"], []).append(row)
        elif row.get("rule") == "corrected":
            groups.setdefault(CORRECTED_FAMILY, []).append(row)
    for family, rows in sorted(groups.items()):
        entries = []
        for index, (low, high) in enumerate(windows):
            means = [row["relation"][index] for row in rows if row["relation"][index] is not None]
            if not means:
                continue
            lows = [
                row["relation_band"][index][0] for row in rows if row["relation"][index] is not None
            ]
            highs = [
                row["relation_band"][index][1] for row in rows if row["relation"][index] is not None
            ]
            entries.append(
                {
                    "window_low": low,
                    "window_high": high,
                    "runs": len(means),
                    "mean_low": min(means),
                    "mean_high": max(means),
                    "band_low": min(lows),
                    "band_high": max(highs),
                }
            )
        bands[family] = entries
    return bands


def provenance(command: str) -> dict[str, Any]:
    """Where a fitted relation came from: the command, the date and the code version."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    from .. import __version__

    return {
        "command": command,
        "date": datetime.date.today().isoformat(),
        "toughcal_version": __version__,
        "git_commit": commit or "unknown",
    }


@dataclass
class CalibrationResult:
    relation: StrengthRelation
    pooled: dict[str, dict[str, np.ndarray]]
    table: list[dict[str, Any]] = field(default_factory=list)


def run_calibration(
    plan: CalibrationPlan,
    store_path: str | Path,
    output: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    command: str = "toughcal calibrate",
) -> CalibrationResult:
    """Run both sweeps (resumable in ``store_path``), fit, verify, and write the outputs:
    ``relation.json``, ``verification.json``, ``verification.md`` and the figures."""
    import json

    from ..cli.common import to_jsonable
    from ..results import atomic_write_bytes
    from .store import SweepStore
    from .sweep import ParameterGrid, run_sweep

    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    function = "toughcal.calibration.points:growth_point"
    fit_grid = ParameterGrid(_as_grid(fit_points(plan)))
    with SweepStore(store_path) as store:
        run_sweep(
            fit_grid, function, store, workers=workers, scheduler=scheduler, progress=progress
        )
        fit_records = store.records(fit_grid)
        relation, pooled = fit_from_rows(fit_records, plan, provenance(command))
        relation_path = output / "relation.json"
        atomic_write_bytes(
            relation_path, json.dumps(to_jsonable(relation.as_dict()), indent=2).encode()
        )
        verify_grid = ParameterGrid(
            _as_grid(verification_points(plan, str(relation_path.resolve())))
        )
        run_sweep(
            verify_grid, function, store, workers=workers, scheduler=scheduler, progress=progress
        )
        verification_records = store.records(verify_grid)
    table = verification_table(fit_records, verification_records, plan.windows)
    relation = StrengthRelation(
        families=relation.families,
        provenance={**relation.provenance, "verification": verification_bands(table, plan.windows)},
    )
    atomic_write_bytes(
        relation_path, json.dumps(to_jsonable(relation.as_dict()), indent=2).encode()
    )
    atomic_write_bytes(
        output / "verification.json",
        json.dumps(to_jsonable(table), indent=2, allow_nan=False).encode(),
    )
    atomic_write_bytes(output / "verification.md", verification_markdown(table, plan).encode())
    from ..report.calibration import plot_calibration

    plot_calibration(relation, pooled, fit_records, table, plan, output)
    return CalibrationResult(relation=relation, pooled=pooled, table=table)


def _as_grid(points: Sequence[dict[str, Any]]) -> list[dict[str, list]]:
    """Explicit points as a list of one-point grids (the sweep's grid form)."""
    return [{name: [value] for name, value in point.items()} for point in points]


def _circularity_text(row: dict[str, Any]) -> str:
    text = f"{row['circularity']:.3f}"
    if row.get("centroid_circularity") is not None:
        text += f" (about its centre {row['centroid_circularity']:.3f}, drift {row['drift']:.1f} d)"
    return text


def _percent(value) -> str:
    return "" if value is None else f"{100 * value:+.2f}"


def verification_markdown(table: Sequence[dict[str, Any]], plan: CalibrationPlan) -> str:
    """The verification table as markdown (radius error against the K vertex, % per window)."""
    names = [f"{low:g}-{high:g}" for low, high in plan.windows]
    lines = [
        "Radius error against the K vertex (%), mean over the break levels of each window of R/d;",
        "relation band = [lowest before-break, highest after-break] ratio in the window.",
        "",
        "| mesh | seed | ahead | G | E' (Pa) | K_Ic | Q0 | d (m) | rule | "
        + " | ".join(names)
        + " | circularity |",
        "|" + "---|" * (10 + len(names)),
    ]
    for row in table:
        if "relation" not in row:
            continue
        common = (
            f"| {row['mesh']} | {row['seed']} | {row['ahead_pressure']} "
            f"| {row['pore_group']:.3g} | "
            f"{row['plane_strain_modulus'] or 5e9:.3g} | {row['toughness'] or 0.94e6:.3g} | "
            f"{row['injection_rate'] or 0.01:.3g} | {row['element_size'] or 1.0:g} | "
        )
        cells = []
        for mean, band in zip(row["relation"], row["relation_band"], strict=True):
            if mean is None:
                cells.append("")
            else:
                cells.append(f"{_percent(mean)} [{_percent(band[0])}, {_percent(band[1])}]")
        lines.append(
            common + f"{row['rule']} | " + " | ".join(cells) + f" | {_circularity_text(row)} |"
        )
        if (
            "uniform_a1" in row
            and row["ahead_pressure"] == "fracture"
            and row["rule"] == "relation"
        ):
            lines.append(
                common + "a = 1 | " + " | ".join(_percent(v) for v in row["uniform_a1"]) + " | |"
            )
            lines.append(
                common
                + f"best constant a = {row['best_constant_factor']:.4f} | "
                + " | ".join(_percent(v) for v in row["best_constant"])
                + " | |"
            )
    return "\n".join(lines) + "\n"
