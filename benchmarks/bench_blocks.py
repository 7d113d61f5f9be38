"""Block-and-joint model (issue 11): static penny check, joint stiffness, toughness-case growth.

    .venv/bin/python benchmarks/bench_blocks.py                      # all parts, defaults
    .venv/bin/python benchmarks/bench_blocks.py --parts growth --element-sizes 4 2
    .venv/bin/python benchmarks/bench_blocks.py --parts growth --strength calibrated
    .venv/bin/python benchmarks/bench_blocks.py --strength-rule toughcal.strength.rules:some_rule

Writes ``benchmarks/results/blocks.md``. Each configuration runs in a fresh subprocess so that
its peak resident memory is its own. The strength rule is a parameter: ``--strength-factor A``
(uniform sigma_t = A K_Ic/sqrt(d), default A = 1), ``--strength calibrated|corrected`` (the
calibrated relation of each model's own family: ``square`` for the DDM, ``blocks`` for the block
model; ``corrected`` adds the geometric correction, as ``toughcal grow --strength``) or
``--strength-rule MODULE:FUNCTION``, a callable ``(mesh, case) -> per-cell tensile strength
(Pa)``; ``ddm-corrected`` is the displacement-discontinuity model's corrected rule as it is
(the relation's ``corrected`` family) on any model; ``own-digital`` (block model only) is the
investigation of docs/blocks.md: the correction's rule with the block model's own digital-disc
factor instead of the DDM patch.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "blocks.md"


def _peak_megabytes() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _case():
    from toughcal.cases import BUILTIN_CASES, build_case

    return build_case(dict(BUILTIN_CASES["toughness"]), name="toughness")


def _strength(rule: str | None, factor: float, mesh, case, model: str = "ddm") -> np.ndarray:
    if rule in ("calibrated", "corrected", "ddm-corrected"):
        from toughcal.strength.relation import relation_family
        from toughcal.strength.rules import strength_field

        # "ddm-corrected": the displacement-discontinuity model's corrected rule as it is (the
        # relation's "corrected" family), whatever the model: what a user who ignores it gets.
        own_model = "blocks" if model.startswith("blocks") and rule != "ddm-corrected" else "ddm"
        family = relation_family(mesh, own_model)
        rule = "corrected" if rule == "ddm-corrected" else rule
        return strength_field(
            mesh, case.rock, (0.0, 0.0), "fracture", corrected=rule == "corrected", family=family
        )
    if rule:
        module, _, name = rule.partition(":")
        return np.asarray(getattr(importlib.import_module(module), name)(mesh, case), dtype=float)
    return np.full(mesh.n_cells, factor * case.rock.toughness / math.sqrt(mesh.element_size))


def run_penny(radius_steps: int, stiffness_ratio: float) -> dict:
    from toughcal.elasticity.blocks import (
        BlockSettings,
        build_block_joint,
        pressurised_penny_openings,
    )

    youngs, poisson = 1.0, 0.3
    modulus = youngs / (1 - poisson**2)
    fine = math.ceil(1.25 * radius_steps) + 2
    settings = BlockSettings(
        element_size=1.0,
        fine_steps=(fine, fine),
        block_size=17.0 * (radius_steps + 0.5),
        youngs_modulus=youngs,
        poisson_ratio=poisson,
        joint_stiffness=stiffness_ratio * modulus,
    )
    started = time.perf_counter()
    joint = build_block_joint(settings)
    result = pressurised_penny_openings(joint, radius_steps + 0.5)
    elapsed = time.perf_counter() - started
    radius = result.equivalent_radius
    statistics = joint.statistics
    return {
        "radius_steps": radius_steps,
        "stiffness_ratio": stiffness_ratio,
        "equivalent_radius": radius,
        "block_half_width_over_radius": statistics["block_half_width"] / radius,
        "lattice": statistics["lattice"],
        "free_dofs": statistics["free_dofs"],
        "factor_nonzeros": statistics["factor_nonzeros"],
        "factor_seconds": statistics["factor_seconds"],
        "seconds": elapsed,
        "peak_megabytes": _peak_megabytes(),
        "center_error": result.center_opening / (8 * radius / (math.pi * modulus)) - 1.0,
        "volume_error": result.volume / (16 * radius**3 / (3 * modulus)) - 1.0,
    }


def _k_vertex_function(case):
    from toughcal.reference.radial import KVertex

    return lambda time: np.asarray(KVertex(case).radius(np.asarray(time, dtype=float)))


def _calibrate_factor(model, mesh, case, response, settings, k_vertex) -> dict:
    """Bisection on a uniform A for a zero mean radius error over break levels with R/d >= 5.

    The same condensed block (or DDM operator) serves every trial: only the response's growing
    factor is rebuilt.
    """
    from toughcal.growth.block_response import BlockResponse
    from toughcal.growth.response import DirectResponse
    from toughcal.growth.toughness import grow_toughness_dominated

    def error(factor: float) -> float:
        fresh = (
            BlockResponse(mesh, response.joint)
            if model.startswith("blocks")
            else DirectResponse(response.operator)
        )
        strength = np.full(
            mesh.n_cells, factor * case.rock.toughness / math.sqrt(mesh.element_size)
        )
        history = grow_toughness_dominated(mesh, fresh, strength, settings)
        (row,) = history.radius_errors(k_vertex, ((5.0, 1e9),))
        return row["mean"]

    low, high = 0.3, 1.5
    error_low, error_high = error(low), error(high)
    if not error_low > 0.0 > error_high:
        return {"factor": None, "bracket": (error_low, error_high)}
    for _ in range(14):
        middle = 0.5 * (low + high)
        value = error(middle)
        if value > 0.0:
            low = middle
        else:
            high = middle
    return {"factor": 0.5 * (low + high), "interval": (low, high)}


def block_digital_factor(mesh, joint) -> np.ndarray:
    """F_j of the block model itself: (sigma_j + p) d^(1/2)/K_I at cell j when the digital disc
    D_j = {k: r_k < r_j} carries a unit net pressure (the geometric correction's configuration,
    docs/correction.md section 1, solved exactly with the block's own response instead of the
    DDM patch), with K_I = 2 p (R_eq(D_j)/pi)^(1/2). The discs are nested: breaking the cells in
    order of r, one radius at a time, gives every F_j in one pass. NaN at the injection cell."""
    from toughcal.growth.block_response import BlockResponse

    d = mesh.element_size
    distance = np.hypot(*mesh.centroids.T)
    order = np.argsort(distance, kind="stable")
    ordered = distance[order]
    starts = np.flatnonzero(np.diff(ordered) > 1e-9 * np.maximum(ordered[1:], d)) + 1
    response = BlockResponse(mesh, joint)
    factor = np.full(mesh.n_cells, np.nan)
    area = 0.0
    for index, cells in enumerate(np.split(order, starts)):
        if index:
            toughness = 2.0 * math.sqrt(math.sqrt(area / math.pi) / math.pi)
            factor[cells] = (response.unit_stress(cells) + 1.0) * math.sqrt(d) / toughness
        response.add_broken(cells)
        area += float(mesh.areas[cells].sum())
    return factor


def _own_digital_strength(mesh, case, response, settings, k_vertex) -> tuple[np.ndarray, dict]:
    """The geometric correction's rule with the block model's own digital-disc factor g_b (ring
    mean 1 by a quadratic fit in d/r over r >= 4 d) and an A(d/r) fitted, by the strength
    scaling law, on a first run of g_b alone on the same block (in-sample: an optimistic
    reading), times the correction's centring term."""
    from toughcal.calibration.fit import fit_relation, level_ratios
    from toughcal.growth.block_response import BlockResponse
    from toughcal.growth.toughness import grow_toughness_dominated
    from toughcal.strength.correction import centring_factor, geometric_factor

    d = mesh.element_size
    toughness = case.rock.toughness
    distance = np.hypot(*mesh.centroids.T)
    own = block_digital_factor(mesh, response.joint)
    ring = np.isfinite(own) & (distance >= 4.0 * d)
    trend = np.polyfit(d / distance[ring], own[ring], 2)
    g_own = np.where(np.isfinite(own), own / np.polyval(trend, d / np.maximum(distance, d)), 1.0)
    first = grow_toughness_dominated(
        mesh, BlockResponse(mesh, response.joint), g_own * toughness / math.sqrt(d), settings
    )
    levels = level_ratios(first, k_vertex)
    fit = fit_relation(levels["scaled_distance"], levels["ratio"] ** 2.5, 8.0)
    x = d / np.maximum(distance, d)
    strength = fit(x) * g_own * centring_factor(mesh) * toughness / math.sqrt(d)
    g_ddm = geometric_factor(mesh, centring=False)
    inside = ring & (distance >= 4.0 * d)
    details = {
        "own_factor_scatter": float(np.std(g_own[inside])),
        "ddm_factor_scatter": float(np.std(g_ddm[inside])),
        "correlation_with_ddm": float(np.corrcoef(g_own[inside], g_ddm[inside])[0, 1]),
        "log_slope_on_ddm": float(np.polyfit(np.log(g_ddm[inside]), np.log(g_own[inside]), 1)[0]),
        "fitted_A": [fit.limit, fit.slope],
        "first_pass_circularity": first.circularity(),
    }
    # Mirror-exact, for the quarter model.
    from toughcal.growth.runner import mirror_symmetric_strength

    return mirror_symmetric_strength(mesh, strength, (0.0, 0.0)), details


def run_growth(
    model: str, element_size: float, rule: str | None, factor: float, calibrate: bool = False
) -> dict:
    from toughcal.elasticity import make_operator
    from toughcal.growth.block_response import build_block_response
    from toughcal.growth.response import DirectResponse
    from toughcal.growth.runner import mirror_symmetric_strength
    from toughcal.growth.toughness import ToughnessGrowthSettings, grow_toughness_dominated
    from toughcal.materials import plane_strain_modulus
    from toughcal.mesh import square_grid
    from toughcal.reference.radial import KVertex

    case = _case()
    reference = float(KVertex(case).radius(case.time))
    mesh = square_grid(element_size, 2.5 * reference)
    own_digital = rule == "own-digital"
    if own_digital and model != "blocks":
        raise SystemExit("--strength-rule own-digital needs --models blocks")
    strength = np.ones(mesh.n_cells) if own_digital else _strength(rule, factor, mesh, case, model)
    started = time.perf_counter()
    if model.startswith("blocks"):
        tetrahedra = "overlaid" if model == "blocks-overlaid" else "mirrored"
        # The quarter model needs a mirror-symmetric field (made exact; round-off otherwise).
        symmetric = mirror_symmetric_strength(mesh, strength, (0.0, 0.0))
        if symmetric is not None:
            strength = symmetric
        response = build_block_response(
            mesh,
            case,
            tetrahedra=tetrahedra,
            symmetry="quarter" if symmetric is not None else "none",
        )
        details = response.joint.statistics
    else:
        response = DirectResponse(make_operator(mesh, plane_strain_modulus(case.rock)))
        details = {}
    built = time.perf_counter()
    settings = ToughnessGrowthSettings(
        injection_rate=case.injection.injection_rate,
        final_time=case.time,
        confining_stress=case.rock.confining_stress,
        pore_pressure=case.rock.pore_pressure,
    )
    extra = {}
    if own_digital:
        k_vertex = _k_vertex_function(case)
        strength, extra = _own_digital_strength(mesh, case, response, settings, k_vertex)
        from toughcal.growth.block_response import BlockResponse

        response = BlockResponse(mesh, response.joint)
        built = time.perf_counter()
    history = grow_toughness_dominated(mesh, response, strength, settings)
    grown = time.perf_counter()
    radius = history.final_equivalent_radius
    events = history.n_events
    k_vertex = _k_vertex_function(case)
    windows = [
        row
        for row in history.radius_errors(
            k_vertex, ((5.0, 10.0), (10.0, 15.0), (15.0, 20.0), (20.0, 30.0))
        )
        if row["count"]
    ]
    calibrated = None
    if calibrate and rule is None:
        calibrated = _calibrate_factor(model, mesh, case, response, settings, k_vertex)
    return {
        "windows": windows,
        "calibrated_factor": calibrated,
        "model": model,
        "element_size": element_size,
        "cells": mesh.n_cells,
        "reference_radius": reference,
        "equivalent_radius": radius,
        "radius_error": radius / reference - 1.0,
        "circularity": history.circularity(),
        "status": history.status,
        "broken": int(np.count_nonzero(history.break_event >= 0)),
        "events": events,
        "build_seconds": built - started,
        "grow_seconds": grown - built,
        "seconds_per_event": (grown - built) / max(events, 1),
        "response_megabytes": getattr(response, "nbytes", 0) / 2**20,
        "peak_megabytes": _peak_megabytes(),
        "free_dofs": details.get("free_dofs"),
        "factor_nonzeros": details.get("factor_nonzeros"),
        "factor_seconds": details.get("factor_seconds"),
        "block_half_width": details.get("block_half_width"),
        "net_pressure": history.final_net_pressure,
        **extra,
    }


def _subprocess(arguments: list[str]) -> dict:
    command = [sys.executable, str(Path(__file__).resolve()), "--single", *arguments]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def _markdown(penny, stiffness, growth, command) -> str:
    import numpy

    lines = [
        "## Block-and-joint model (issue 11)",
        "",
        f"Commands: `{command}`",
        "",
        f"Machine: {os.cpu_count()} cores ({platform.processor() or platform.machine()}), "
        f"Python {platform.python_version()}, numpy {numpy.__version__}. Timings are wall "
        "clock on a shared machine; memory is the peak resident set of the subprocess.",
        "",
        "Model: quarter block (x, y >= 0; exact mirror symmetry of the mesh), P1 tetrahedra "
        "(scikit-fem), far faces fixed, growth ratio 1.3 in the plane, 1.05 in depth up to the "
        "fracture region's half-width then 1.3; contacts at joint nodes, k_n d/E' = 100 unless "
        "stated. `blocks-overlaid`: the stiffness averaged over the four body-diagonal splits "
        "of each hexahedron (mixed discretisation) instead of one split.",
        "",
    ]
    if penny:
        lines += [
            "### Static check: uniformly pressurised penny (Sneddon, docs/physics.md section 3)",
            "",
            "Disc of joint nodes within (N + 1/2) d; fracture region 1.25 N + 2 nodes; block "
            "17 R_eq wide (far faces about 8.5 R_eq away). Errors of the centre opening and the "
            "volume against Sneddon at R_eq.",
            "",
            "| N | R_eq/d | L/R_eq | lattice | free dofs | factor nnz | factor (s) | total (s) "
            "| peak (MB) | centre-opening error | volume error |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in penny:
            lines.append(
                f"| {row['radius_steps']} | {row['equivalent_radius']:.3f} "
                f"| {row['block_half_width_over_radius']:.2f} | {tuple(row['lattice'])} "
                f"| {row['free_dofs']} | {row['factor_nonzeros']:.3g} "
                f"| {row['factor_seconds']:.1f} | {row['seconds']:.1f} "
                f"| {row['peak_megabytes']:.0f} | {100 * row['center_error']:+.2f} % "
                f"| {100 * row['volume_error']:+.2f} % |"
            )
        if len(penny) >= 3:
            steps = np.array([row["radius_steps"] for row in penny], dtype=float)
            errors = np.abs([row["center_error"] for row in penny])
            slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
            lines += ["", f"Fitted rate of the centre-opening error: |error| ~ N^{slope:.2f}."]
        lines.append("")
    if stiffness:
        lines += [
            "### Joint stiffness",
            "",
            "Same static check at N = 8, varying k_n d/E'.",
            "",
            "| k_n d/E' | centre-opening error | volume error |",
            "|---|---|---|",
        ]
        for row in stiffness:
            lines.append(
                f"| {row['stiffness_ratio']:g} | {100 * row['center_error']:+.2f} % "
                f"| {100 * row['volume_error']:+.2f} % |"
            )
        lines.append("")
    if growth:
        lines += [
            "### Toughness case, event-driven growth to t = 1000 s",
            "",
            "E' = 5e9 Pa, K' = 3e6 Pa m^1/2, Q0 = 0.01 m^3/s; strength A=a: uniform "
            "sigma_t = a K_Ic/sqrt(d); calibrated: the packaged relation of the model's own "
            "family (DDM: square, block model: blocks); corrected: that calibration with the "
            "geometric correction (toughcal grow --strength corrected; block model: the "
            "blocks-corrected A(d/r)); ddm-corrected: the DDM's corrected rule as it is (the "
            "relation's corrected family, fitted on the DDM) on the block model; own-digital: "
            "the correction's rule with the block model's own digital-disc factor and an "
            "in-sample A (docs/blocks.md); "
            "fracture-pressure convention ahead of the front; square grid 2.5 R_K wide; block "
            "16 R_K wide (far faces 8 R_K away). Radius error of R_eq against the K vertex "
            "R_K = 0.8546 (E' Q0 t/K')^(2/5); circularity = min/max of 16 sector radii.",
            "",
            "| model | strength | d (m) | cells | R_eq (m) | R_K (m) | radius error | circularity "
            "| broken | events | build (s) | growth (s) | per event (ms) | response (MB) "
            "| peak (MB) | free dofs |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        growth = sorted(growth, key=lambda row: (-row["element_size"], row["model"]))
        for row in growth:
            lines.append(
                f"| {row['model']} | {row.get('strength', '-')} | {row['element_size']:g} "
                f"| {row['cells']} "
                f"| {row['equivalent_radius']:.2f} | {row['reference_radius']:.2f} "
                f"| {100 * row['radius_error']:+.2f} % | {row['circularity']:.3f} "
                f"| {row['broken']} | {row['events']} | {row['build_seconds']:.1f} "
                f"| {row['grow_seconds']:.2f} | {1e3 * row['seconds_per_event']:.2f} "
                f"| {row['response_megabytes']:.1f} | {row['peak_megabytes']:.0f} "
                f"| {row['free_dofs'] or '-'} |"
            )
        lines += [
            "",
            "Radius error by window of R_eq/d: mean of R_eq/R_K - 1 over the break levels in "
            "the window (staircase midpoints), with the band (min before, max after a break).",
            "",
            "| model | strength | d (m) | window R/d | levels | mean | band |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in growth:
            for window in row.get("windows", []):
                lines.append(
                    f"| {row['model']} | {row.get('strength', '-')} | {row['element_size']:g} "
                    f"| {window['window_low']:g}-{window['window_high']:g} | {window['count']} "
                    f"| {100 * window['mean']:+.2f} % | {100 * window['band_low']:+.2f} % to "
                    f"{100 * window['band_high']:+.2f} % |"
                )
        calibrated = [row for row in growth if row.get("calibrated_factor")]
        if calibrated:
            lines += [
                "",
                "Uniform A that centres the mean radius error over all break levels with "
                "R_eq/d >= 5 on the K vertex (bisection, 14 halvings from [0.3, 1.5]):",
                "",
                "| model | d (m) | A |",
                "|---|---|---|",
            ]
            for row in calibrated:
                value = row["calibrated_factor"].get("factor")
                text = f"{value:.4f}" if value else "not bracketed"
                lines.append(f"| {row['model']} | {row['element_size']:g} | {text} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--parts",
        nargs="+",
        default=["penny", "stiffness", "growth"],
        help="parts to run (penny, stiffness, growth); 'none' only re-renders the record",
    )
    parser.add_argument("--penny-steps", nargs="+", type=int, default=[4, 6, 8, 12, 16])
    parser.add_argument("--stiffness-ratios", nargs="+", type=float, default=[10, 30, 100, 1000])
    parser.add_argument("--element-sizes", nargs="+", type=float, default=[4.0, 2.0])
    parser.add_argument("--models", nargs="+", default=["blocks", "ddm"])
    parser.add_argument("--strength-factor", type=float, default=1.0)
    parser.add_argument(
        "--strength",
        choices=("uniform", "calibrated", "corrected"),
        default="uniform",
        help="uniform (--strength-factor), or the model's calibrated/corrected relation",
    )
    parser.add_argument("--strength-rule", default=None, help="MODULE:FUNCTION (mesh, case)")
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument(
        "--calibrate", action="store_true", help="also bisect a uniform A onto the K vertex"
    )
    parser.add_argument("--single", nargs="+", help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.strength != "uniform":
        if arguments.strength_rule:
            parser.error("--strength calibrated/corrected and --strength-rule exclude each other")
        arguments.strength_rule = arguments.strength
    if arguments.single:
        kind, *rest = arguments.single
        if kind == "penny":
            result = run_penny(int(rest[0]), float(rest[1]))
        else:
            rule = rest[2] if rest[2] != "-" else None
            result = run_growth(rest[0], float(rest[1]), rule, float(rest[3]), rest[4] == "1")
        print(json.dumps(result))
        return 0
    penny, stiffness, growth = [], [], []
    if "penny" in arguments.parts:
        for steps in arguments.penny_steps:
            penny.append(_subprocess(["penny", str(steps), "100"]))
            print(penny[-1], flush=True)
    if "stiffness" in arguments.parts:
        for ratio in arguments.stiffness_ratios:
            stiffness.append(_subprocess(["penny", "8", repr(ratio)]))
            print(stiffness[-1], flush=True)
    if "growth" in arguments.parts:
        for size in arguments.element_sizes:
            for model in arguments.models:
                growth.append(
                    _subprocess(
                        [
                            "growth",
                            model,
                            repr(size),
                            arguments.strength_rule or "-",
                            repr(arguments.strength_factor),
                            "1" if arguments.calibrate else "0",
                        ]
                    )
                )
                print(growth[-1], flush=True)
    # Parts not run this time are taken from the previous run's record (same directory), so
    # that one results file holds every part; the record says which command produced each.
    record_path = arguments.output.with_suffix(".json")
    record = json.loads(record_path.read_text()) if record_path.exists() else {}
    command = "python benchmarks/bench_blocks.py " + " ".join(argv or sys.argv[1:])
    for name, rows in (("penny", penny), ("stiffness", stiffness)):
        if name in arguments.parts:
            record[name] = {"command": command.strip(), "rows": rows}
    if "growth" in arguments.parts:
        # Growth rows accumulate over runs: a new row replaces the one of the same model, size
        # and strength rule.
        def key(row):
            return (row["model"], row["element_size"], row.get("strength"))

        for row in growth:
            row["strength"] = arguments.strength_rule or f"A={arguments.strength_factor:g}"
            row["command"] = command.strip()
        fresh = {key(row) for row in growth}
        kept = [row for row in record.get("growth", {}).get("rows", []) if key(row) not in fresh]
        record["growth"] = {"command": command.strip(), "rows": kept + growth}
    record_path.parent.mkdir(parents=True, exist_ok=True)
    record_path.write_text(json.dumps(record, indent=1) + "\n")
    penny = record.get("penny", {}).get("rows", [])
    stiffness = record.get("stiffness", {}).get("rows", [])
    growth = record.get("growth", {}).get("rows", [])
    commands = sorted(
        {part["command"] for part in record.values()}
        | {row["command"] for row in record.get("growth", {}).get("rows", [])}
    )
    text = _markdown(penny, stiffness, growth, "`, `".join(commands))
    arguments.output.parent.mkdir(parents=True, exist_ok=True)
    arguments.output.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
