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

The elasticity models to calibrate are ``plan.models``: ``ddm`` (the displacement-discontinuity
model, one family per mesh family; the default) and ``blocks`` (the block-and-joint model, family
``blocks``: square grids, a = 1 runs to ``plan.block_radius_cells`` final radii, the block 16
radii wide; verified by one calibrated run in each convention; and the corrected block model's
family ``blocks-corrected``, A(d/r) of sigma_t = A g K_Ic/sqrt(d) with the geometric factor g,
from one run of the pure factor, verified with the corrected strength). Block runs take minutes
and up to about 6 GB each (R = 22 d), so they run ``plan.block_workers`` at a time (default
one); runs on the same block in one worker share its factorisation (``cached_block_joint``).
"""

from __future__ import annotations

import datetime
import json
import math
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from toughcal._io import atomic_write_bytes, to_jsonable
from toughcal._version import __version__
from toughcal.calibration.fit import K_VERTEX_EXPONENT, fit_relation
from toughcal.calibration.points import POINT_DEFAULTS
from toughcal.calibration.store import SweepStore
from toughcal.calibration.sweep import ParameterGrid, run_sweep
from toughcal.growth.history import RADIUS_WINDOWS
from toughcal.strength.correction import corrected_family
from toughcal.strength.relation import (
    FamilyRelation,
    LinearFactor,
    StrengthRelation,
    inline_relation,
)
from toughcal.validation import InputError

__all__ = [
    "CalibrationIncomplete",
    "CALIBRATION_MODELS",
    "CalibrationPlan",
    "model_family",
    "point_family",
    "fit_family",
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
    #: Elasticity models to calibrate (see :data:`CALIBRATION_MODELS`).
    models: tuple[str, ...] = ("ddm",)
    #: Final radii (in element sizes) of the block model's a = 1 fit runs; the largest one is
    #: also that of its verification runs.
    block_radius_cells: tuple[float, ...] = (12.0, 22.0)
    #: Block runs at a time (each needs up to ~6 GB at R = 22 d).
    block_workers: int = 1
    #: Also calibrate the corrected model (a geometric-factor run per model, verified with
    #: the corrected strength).
    corrected: bool = True

    def __post_init__(self) -> None:
        models = tuple(self.models)
        if not models or any(model not in CALIBRATION_MODELS for model in models):
            raise InputError(
                "models", ",".join(models), f"must be a list of {', '.join(CALIBRATION_MODELS)}"
            )
        object.__setattr__(self, "models", tuple(dict.fromkeys(models)))
        radii = tuple(float(value) for value in self.block_radius_cells)
        if "blocks" in models and (not radii or min(radii) < 10.0 or max(radii) > 30.0):
            raise InputError(
                "block_radius_cells",
                radii,
                "must be one or more final radii in [10, 30] element sizes (a block run at "
                "R = 30 d needs about 12 GB)",
            )
        object.__setattr__(self, "block_radius_cells", tuple(sorted(set(radii))))
        if self.block_workers < 0:
            raise InputError("block_workers", self.block_workers, "must be >= 0")

    @classmethod
    def quick(cls, models: tuple[str, ...] = ("ddm",)) -> CalibrationPlan:
        return cls(
            final_radius_cells=20.0,
            families=("square", "triangles"),
            seeds=(0,),
            combinations=COMBINATIONS[:2],
            pore_groups=(1.0,),
            models=models,
            block_radius_cells=(12.0,),
        )


#: ``ddm``: the displacement-discontinuity model (families ``plan.families``); ``blocks``: the
#: block-and-joint model (family ``blocks``).
CALIBRATION_MODELS = ("ddm", "blocks")


def model_family(parameters: dict[str, Any]) -> str:
    """The mesh family of a sweep point, or ``blocks`` for the block model (its only family)."""
    return "blocks" if parameters.get("model", "ddm") == "blocks" else parameters["mesh"]


def point_family(parameters: dict[str, Any]) -> str:
    """The relation family a sweep point calibrates: :func:`model_family` for the uniform and
    calibrated rules; with the geometric factor in the strength (rules ``geometric`` and
    ``corrected``) the corrected model's family (``corrected`` for the DDM, whose A serves every
    mesh family; ``blocks-corrected`` for the block model: ``corrected_family``)."""
    family = model_family(parameters)
    if parameters.get("strength", "uniform") in ("geometric", "corrected"):
        return corrected_family(family)
    return family


def _family_seeds(plan: CalibrationPlan, family: str) -> Sequence[int]:
    return (0,) if family == "square" else plan.seeds


def fit_points(plan: CalibrationPlan) -> list[dict[str, Any]]:
    """Runs for the fit (fracture convention, factor 1): per DDM family and seed the uniform
    strength, and the geometric factor without centring on the square grid (the corrected
    model's A(d/r), used on every DDM family: the geometric factor carries what differs between
    them); for the block model the uniform strength per final radius and the geometric factor
    at the largest (square grids)."""
    points: list[dict[str, Any]] = []
    if "ddm" in plan.models:
        points += [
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
    if "blocks" in plan.models:
        points += [
            {"mesh": "square", "model": "blocks", "final_radius_cells": radius}
            for radius in plan.block_radius_cells
        ]
        if plan.corrected:
            points.append(
                {
                    "mesh": "square",
                    "model": "blocks",
                    "strength": "geometric",
                    "final_radius_cells": max(plan.block_radius_cells),
                }
            )
    return points


def _block_verification_points(plan: CalibrationPlan, relation_path: str) -> list[dict[str, Any]]:
    """The block model with its calibrated relation (fracture convention; pore convention at
    the first non-zero pore group G) and with the corrected strength (fracture convention), at
    the largest fit radius (the point defaults, d = 1 m: the fracture-convention model depends
    on them only through R/d)."""
    common = {
        "mesh": "square",
        "model": "blocks",
        "strength": "calibrated",
        "relation": relation_path,
        "final_radius_cells": max(plan.block_radius_cells),
    }
    points = [dict(common)]
    if plan.corrected:
        points.append({**common, "strength": "corrected"})
    if plan.pore_groups:
        group = next((value for value in plan.pore_groups if value > 0), plan.pore_groups[0])
        toughness = POINT_DEFAULTS["toughness"]
        stress = group * toughness / math.sqrt(POINT_DEFAULTS["element_size"])
        points.append({**common, "ahead_pressure": "pore", "confining_stress": stress})
    return points


def fit_family(parameters: dict[str, Any]) -> str:
    """The relation family a fit run belongs to (:func:`point_family`)."""
    return point_family(parameters)


def verification_points(plan: CalibrationPlan, relation_path: str) -> list[dict[str, Any]]:
    """Runs with the calibrated relation (see the module docstring); ``relation_path`` is a path or
    the relation as JSON text (:func:`~toughcal.strength.relation.inline_relation`)."""
    points: list[dict[str, Any]] = []
    if "ddm" in plan.models:
        points += _ddm_verification_points(plan, relation_path)
    if "blocks" in plan.models:
        points += _block_verification_points(plan, relation_path)
    return points


def _ddm_verification_points(plan: CalibrationPlan, relation_path: str) -> list[dict[str, Any]]:
    points: list[dict[str, Any]] = []
    common = {
        "strength": "calibrated",
        "final_radius_cells": plan.final_radius_cells,
        "relation": relation_path,
    }

    def pore_point(combination, group, **extra):
        """A pore-convention point whose effective confinement is ``group`` K_Ic/sqrt(d)."""
        stress = group * combination["toughness"] / math.sqrt(combination["element_size"])
        return {
            **common,
            **combination,
            "mesh": "square",
            "ahead_pressure": "pore",
            "confining_stress": stress,
            **extra,
        }

    for combination in plan.combinations:
        points.append({**common, **combination, "mesh": "square"})
        points += [pore_point(combination, group) for group in plan.pore_groups]
    # The naive use of the fracture relation in a pore-convention code, for contrast.
    points += [
        pore_point(plan.combinations[0], group, strength_convention="fracture")
        for group in plan.pore_groups
    ]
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

    Per family and seed the largest run (final radius) enters the fit; a smaller run of the same
    family and seed repeats the larger run's first levels (the problem is self-similar in R/d;
    only the block's far faces, at a fixed number of final radii, differ), so it is not pooled
    (that would count those levels twice) but compared: ``fit["self_similarity"]`` records the
    largest relative difference of the level ratios R/R_K over the common levels (each run's
    last, truncated level excluded).

    Returns the relation and, per family, the pooled level data (for figures and residuals).
    """
    families: dict[str, FamilyRelation] = {}
    pooled: dict[str, dict[str, np.ndarray]] = {}
    by_key: dict[tuple[str, int], list[tuple[float, dict[str, np.ndarray]]]] = {}
    for record in records:
        if record["status"] != "finished":
            continue
        parameters = record["parameters"]
        key = (point_family(parameters), int(parameters.get("seed", 0)))
        size = float(parameters.get("final_radius_cells", 0.0))
        levels = _levels(record["results"])
        if parameters.get("strength") == "geometric":
            # sigma_t = factor g_j K_Ic/sqrt(d): the scaling law rescales the uniform level, so
            # the level that centres break level k is factor (R_k/R_K)^(5/2), not g_j of its
            # first cell times that (records written before growth_point said so store g_j).
            levels["factor_used"] = np.full(
                levels["ratio"].shape, float(parameters.get("strength_factor", 1.0))
            )
        by_key.setdefault(key, []).append((size, levels))
    by_family: dict[str, list[dict[str, np.ndarray]]] = {}
    checks: dict[str, list[tuple[float, float, dict, dict]]] = {}
    for (family, _seed), runs in sorted(by_key.items()):
        runs = sorted(runs, key=lambda run: run[0])
        size, levels = runs[-1]
        by_family.setdefault(family, []).append(levels)
        for small_size, small in runs[:-1]:
            checks.setdefault(family, []).append((small_size, size, small, levels))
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
                **_self_similarity(checks.get(family, [])),
            },
        )
        pooled[family] = {
            "scaled_distance": distance,
            "centring": centring,
            "pressure_factor": pressure_factor,
        }
    relation = StrengthRelation(families=families, provenance=provenance)
    return relation, pooled


def _self_similarity(checks) -> dict[str, Any]:
    """Level-by-level comparison of smaller runs with the largest one (see fit_from_rows)."""
    if not checks:
        return {}
    compared = 0
    difference = 0.0
    sizes: set[float] = set()
    for small_size, large_size, small, large in checks:
        sizes.update((small_size, large_size))
        count = min(small["ratio"].size, large["ratio"].size) - 1  # the last level is truncated
        if count <= 0:
            continue
        same = np.abs(small["scaled_radius"][:count] - large["scaled_radius"][:count]) < 1e-9
        if not np.all(same):
            count = int(np.argmin(same))  # the histories part: compare what they share
        if count:
            ratio = small["ratio"][:count] / large["ratio"][:count] - 1.0
            difference = max(difference, float(np.max(np.abs(ratio))))
            compared += count
    return {
        "self_similarity": {
            "final_radius_cells": sorted(sizes),
            "levels_compared": compared,
            "max_relative_difference": difference,
        }
    }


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
    baseline_size: dict[str, float] = {}
    for record in fit_records:
        parameters = record["parameters"]
        if (
            record["status"] == "finished"
            and parameters.get("seed", 0) == 0
            and parameters.get("strength", "uniform") == "uniform"
        ):
            # One baseline per family: the seed-0 run, the largest one if there are several.
            family = point_family(parameters)
            size = float(parameters.get("final_radius_cells", 0.0))
            if size >= baseline_size.get(family, -1.0):
                baseline[family] = _levels(record["results"])
                baseline_size[family] = size
    rows = []
    for record in verification_records:
        parameters = record["parameters"]
        if record["status"] != "finished":
            rows.append({"parameters": parameters, "status": record["status"]})
            continue
        family = model_family(parameters)
        results = record["results"]
        group = (parameters.get("confining_stress", 0.0) - parameters.get("pore_pressure", 0.0)) * (
            math.sqrt(parameters.get("element_size", POINT_DEFAULTS["element_size"]))
            / parameters.get("toughness", POINT_DEFAULTS["toughness"])
        )
        row = {
            "mesh": family,
            "model": parameters.get("model", "ddm"),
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
            groups.setdefault(corrected_family(row["mesh"]), []).append(row)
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
    fit_records: list[dict[str, Any]] = field(default_factory=list)


class CalibrationIncomplete(RuntimeError):
    """Some points of a calibration sweep failed (a worker died, a run raised): no relation is
    written from the rest. ``points`` lists the failed points' parameters and errors."""

    def __init__(self, points: list[dict[str, Any]], store_path: Path):
        self.points = points
        first = points[0]
        described = ", ".join(
            f"{name}={first['parameters'][name]}"
            for name in ("mesh", "element_size", "toughness", "seed", "strength", "model")
            if name in first["parameters"]
        )
        super().__init__(
            f"{len(points)} calibration point(s) did not finish (first: {described}: "
            f"{(first['error'] or 'no result').strip().splitlines()[-1]}); nothing was fitted "
            f"from the rest. They are kept as failed in {store_path}: run the same command "
            "with --retry-failed to run them again"
        )


def _require_finished(records: list[dict[str, Any]], store_path: Path) -> None:
    failed = [record for record in records if record["status"] != "finished"]
    if failed:
        raise CalibrationIncomplete(failed, store_path)


def run_calibration(
    plan: CalibrationPlan,
    store_path: str | Path,
    output: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    command: str = "toughcal calibrate",
    retry_failed: bool = False,
) -> CalibrationResult:
    """Run both sweeps (resumable in ``store_path``), fit, verify, and write the outputs:
    ``relation.json``, ``verification.json`` and ``verification.md`` (the figures are drawn by
    :func:`toughcal.report.calibration.plot_calibration` from the result). A sweep with failed
    points raises :class:`CalibrationIncomplete` before anything is fitted or written
    (``retry_failed`` runs them again); the output folder is made only when something is
    written into it."""

    output = Path(output)
    function = "toughcal.calibration.points:growth_point"

    def sweep(points: list[dict[str, Any]], store) -> list[dict[str, Any]]:
        """Run the DDM points with ``workers``, the block points ``plan.block_workers`` at a time
        (memory); one store, records in point order."""
        block = [point for point in points if point.get("model") == "blocks"]
        other = [point for point in points if point.get("model") != "blocks"]
        records: list[dict[str, Any]] = []
        for group, count in ((other, workers), (block, min(workers, plan.block_workers))):
            if not group:
                continue
            grid = ParameterGrid(_as_grid(group))
            run_sweep(
                grid,
                function,
                store,
                workers=count,
                scheduler=scheduler,
                progress=progress,
                retry_failed=retry_failed,
            )
            records += store.records(grid)
        _require_finished(records, store.path)
        return records

    with SweepStore(store_path) as store:
        fit_records = sweep(fit_points(plan), store)
        relation, pooled = fit_from_rows(fit_records, plan, provenance(command))
        relation_path = output / "relation.json"
        atomic_write_bytes(
            relation_path, json.dumps(to_jsonable(relation.as_dict()), indent=2).encode()
        )
        # The points carry the relation itself, not the path of relation.json: workers on a
        # cluster need no shared file system, and the keys do not depend on --output (and change
        # when the relation does, so a refit re-runs its verification).
        verification_records = sweep(verification_points(plan, inline_relation(relation)), store)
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
    return CalibrationResult(relation=relation, pooled=pooled, table=table, fit_records=fit_records)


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
