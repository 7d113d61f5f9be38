"""Scale benchmark (issue 9): time and peak memory against N for the operators and the growth
model (exact and batched), fitted exponents, the 10^6-cell run, 100 000 triangles, sweeps.

Run: .venv/bin/python benchmarks/bench_scale.py [--only SUBSTRING ...] [--reuse]
Writes benchmarks/results/scale.md (and scale.json, the raw measurements).

Every measurement runs in a fresh subprocess (this script with ``--task``), so that its peak
memory (``resource.getrusage(...).ru_maxrss``) is its own. ``--reuse`` keeps the measurements
already in scale.json and runs only the missing ones; ``--only`` reruns the tasks whose name
contains one of the given strings (e.g. ``--only million`` for the 1025 x 1025 run alone).
The whole set takes about two hours on the shared 2-core machine, most of it the 10^6-cell run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
MODULUS = 5e9  # the paper's toughness case: E' = 5 GPa, K' = 3 MPa m^1/2, Q0 = 0.01 m^3/s
TOUGHNESS = 3e6 / math.sqrt(32 / math.pi)
RATE = 0.01
BATCH = 1e-3
WINDOWS = ((10, 15), (15, 20), (20, 30), (30, 40), (40, 60), (60, 80), (80, 120), (120, 160))


# -- tasks (run in a subprocess) ------------------------------------------------------------------
def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _best(function, repeats=3) -> float:
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def task_fft(cells_per_side: int) -> dict:
    """Grid operator: set-up, matvec, and restricted solves (single layer vs Jacobi)."""
    from toughcal.elasticity import make_operator
    from toughcal.elasticity.calderon import CalderonGridSolver
    from toughcal.mesh import square_grid

    start = time.perf_counter()
    mesh = square_grid(1.0, float(cells_per_side))
    meshed = time.perf_counter()
    operator = make_operator(mesh, MODULUS)
    built = time.perf_counter()
    openings = np.random.default_rng(0).random(mesh.n_cells)
    matvec = _best(lambda: operator.matvec(openings))
    radius = 0.38 * cells_per_side
    centres = mesh.centroids
    disc = np.flatnonzero(np.hypot(centres[:, 0], centres[:, 1]) <= radius)
    row = {
        "cells": mesh.n_cells,
        "mesh_s": meshed - start,
        "setup_s": built - meshed,
        "matvec_s": matvec,
        "disc_cells": int(disc.size),
        "disc_radius": radius,
    }
    for name in ("calderon", "jacobi"):
        solver = CalderonGridSolver(operator, preconditioner=name)
        begin = time.perf_counter()
        solution = solver.solve(disc, np.ones(disc.size), tolerance=1e-8)
        row[f"{name}_s"] = time.perf_counter() - begin
        row[f"{name}_iterations"] = solution.iterations
    row["peak_mib"] = _peak_mib()
    return row


def task_pfft(cells: int) -> dict:
    """Precorrected-FFT operator on Delaunay triangles: build, matvec, GMRES solve, memory."""
    from toughcal.elasticity import make_operator
    from toughcal.mesh.factory import MeshSpec, build_mesh

    start = time.perf_counter()
    mesh = build_mesh(MeshSpec(kind="triangles", element_size=1.0, domain_size=math.sqrt(cells)))
    meshed = time.perf_counter()
    operator = make_operator(mesh, MODULUS, kind="pfft")
    built = time.perf_counter()
    openings = np.random.default_rng(0).random(mesh.n_cells)
    matvec = _best(lambda: operator.matvec(openings))
    return {
        "cells": mesh.n_cells,
        "mesh_s": meshed - start,
        "setup_s": built - meshed,
        "matvec_s": matvec,
        "operator_mib": operator.memory_bytes / 2**20,
        "peak_mib": _peak_mib(),
    }


def _growth(
    kind: str,
    radius: float,
    domain: float | None,
    mesh_kind: str = "square",
    save: str | None = None,
    compare: str | None = None,
) -> dict:
    from toughcal.elasticity import make_operator
    from toughcal.growth.grid_response import GridResponse
    from toughcal.growth.history import GrowthHistory
    from toughcal.growth.response import DirectResponse
    from toughcal.growth.runner import make_response
    from toughcal.growth.toughness import ToughnessGrowthSettings, grow_toughness_dominated
    from toughcal.mesh.factory import MeshSpec, build_mesh

    start = time.perf_counter()
    domain = 2.5 * radius if domain is None else domain
    mesh = build_mesh(MeshSpec(kind=mesh_kind, element_size=1.0, domain_size=domain))
    operator = make_operator(mesh, MODULUS)
    built = time.perf_counter()
    expected = int(1.3 * math.pi * radius**2) + 64
    batch = BATCH if kind.startswith("batched") else 0.0
    if kind == "exact_direct" or kind == "batched_direct":
        response = DirectResponse(operator, capacity=min(expected, mesh.n_cells))
    elif kind == "exact_iterative":
        response = GridResponse(operator)
    else:  # batched: as `toughcal grow --batch-tolerance 1e-3 --response iterative` builds it
        response = make_response(operator, "iterative", expected, batch)
    d = mesh.element_size
    strength = np.full(mesh.n_cells, TOUGHNESS / math.sqrt(d))
    history = grow_toughness_dominated(
        mesh,
        response,
        strength,
        ToughnessGrowthSettings(
            injection_rate=RATE, final_radius=radius * d, batch_tolerance=batch
        ),
    )
    done = time.perf_counter()
    row = {
        "kind": kind,
        "mesh": mesh_kind,
        "cells": mesh.n_cells,
        "radius_cells": radius,
        "broken": int(np.count_nonzero(history.break_event >= 0)),
        "events": history.n_events,
        "status": history.status,
        "setup_s": built - start,
        "growth_s": done - built,
        "final_radius": history.final_equivalent_radius / d,
        "peak_mib": _peak_mib(),
    }
    if isinstance(response, GridResponse):
        row.update(
            global_solves=len(response.iterations),
            mean_iterations=float(np.mean(response.iterations)),
            local_updates=response.local_update_count,
        )
    if save:
        history.save(save)
    if compare and Path(compare).exists():
        row["difference"] = radius_differences(history, GrowthHistory.load(compare))
    return row


def radius_differences(history, exact) -> list[dict]:
    """Per window of R/d: the time-averaged staircase R_eq(t)/R_eq,exact(t) - 1 (log-spaced
    times) and the difference of the calibration's window mean of R_eq/R_K - 1."""

    def k_vertex(time):  # K-vertex radius 0.8546 (E' Q0 t / K')^(2/5) of the case
        return 0.8546 * (MODULUS * RATE * np.asarray(time) / 3e6) ** 0.4

    radius = exact.event_equivalent_radius() / exact.element_size
    ours = {row["window_low"]: row for row in history.radius_errors(k_vertex, WINDOWS)}
    theirs = {row["window_low"]: row for row in exact.radius_errors(k_vertex, WINDOWS)}
    rows = []
    for low, high in WINDOWS:
        if radius[-1] < 0.98 * high:
            break
        begin = exact.event_time[np.searchsorted(radius, low)]
        end = exact.event_time[min(np.searchsorted(radius, high), exact.n_events)]
        times = np.geomspace(begin, min(end, history.final_time), 2000)
        staircase = float(np.mean(history.radius_at(times) / exact.radius_at(times) - 1.0))
        window = ours[low].get("mean", math.nan) - theirs[low].get("mean", math.nan)
        rows.append({"low": low, "high": high, "time_averaged": staircase, "window_mean": window})
    return rows


def task_warm_start(radius: float) -> dict:
    """Exact growth (GridResponse, every event solved) with different warm starts of the new
    cells: CG iterations per event at solve tolerances 1e-12 and 1e-6."""
    from toughcal.elasticity import make_operator
    from toughcal.growth.grid_response import GridResponse, GridResponseSettings
    from toughcal.growth.toughness import ToughnessGrowthSettings, grow_toughness_dominated
    from toughcal.mesh import square_grid

    class ColdResponse(GridResponse):
        def _global_solve(self):
            self._openings[: self._size] = 0.0
            super()._global_solve()

    mesh = square_grid(1.0, 2.5 * radius)
    operator = make_operator(mesh, MODULUS)
    strength = np.full(mesh.n_cells, TOUGHNESS)
    settings = ToughnessGrowthSettings(injection_rate=RATE, final_radius=radius)
    rows = []
    for tolerance in (1e-12, 1e-6):
        for label, build in (
            ("cold start (zero everywhere)", lambda t: ColdResponse(operator, t)),
            (
                "previous openings, zero on new cells",
                lambda t: GridResponse(
                    operator, t, settings=GridResponseSettings(tip_fraction=0.0)
                ),
            ),
            (
                "previous openings, 0.6 x neighbours on new cells",
                lambda t: GridResponse(operator, t),
            ),
            (
                "previous openings, 1.0 x neighbours on new cells",
                lambda t: GridResponse(
                    operator, t, settings=GridResponseSettings(tip_fraction=1.0)
                ),
            ),
        ):
            response = build(tolerance)
            start = time.perf_counter()
            history = grow_toughness_dominated(mesh, response, strength, settings)
            rows.append(
                {
                    "tolerance": tolerance,
                    "warm_start": label,
                    "events": history.n_events,
                    "mean_iterations": float(np.mean(response.iterations[1:])),
                    "growth_s": time.perf_counter() - start,
                }
            )
    return {"radius_cells": radius, "rows": rows, "peak_mib": _peak_mib()}


def task_tolerance(radius: float) -> dict:
    """Critical-pressure and volume errors of a warm-started solve against the solve tolerance
    (disc-like broken set of an exact run, 10 events after the warm start's)."""
    from toughcal.elasticity import make_operator
    from toughcal.elasticity.calderon import CalderonGridSolver
    from toughcal.growth.response import DirectResponse
    from toughcal.growth.toughness import (
        ToughnessGrowthSettings,
        _neighbours,
        grow_toughness_dominated,
    )
    from toughcal.mesh import square_grid

    mesh = square_grid(1.0, 2.5 * radius)
    operator = make_operator(mesh, MODULUS)
    history = grow_toughness_dominated(
        mesh,
        DirectResponse(operator),
        np.full(mesh.n_cells, TOUGHNESS),
        ToughnessGrowthSettings(injection_rate=RATE, final_radius=radius),
    )
    broken = np.flatnonzero(history.broken_mask(history.n_events - 10))
    earlier = np.flatnonzero(history.broken_mask(history.n_events - 20))
    front = np.setdiff1d(_neighbours(mesh, broken), broken)
    solver = CalderonGridSolver(operator)
    reference = solver.solve(broken, np.ones(broken.size), tolerance=1e-13)
    exact_pressure = 1.0 / (1.0 - reference.tractions_at(operator.grid, front))
    warm = np.zeros(broken.size)
    warm[np.searchsorted(broken, earlier)] = solver.solve(
        earlier, np.ones(earlier.size), tolerance=1e-13
    ).openings
    rows = []
    for tolerance in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10, 1e-12):
        solution = solver.solve(broken, np.ones(broken.size), tolerance=tolerance, initial=warm)
        pressure = 1.0 / (1.0 - solution.tractions_at(operator.grid, front))
        rows.append(
            {
                "tolerance": tolerance,
                "iterations": solution.iterations,
                "pressure_error": float(np.max(np.abs(pressure / exact_pressure - 1))),
                "volume_error": float(abs(solution.openings.sum() / reference.openings.sum() - 1)),
            }
        )
    return {"radius_cells": radius, "broken": int(broken.size), "rows": rows}


TASKS = {
    "fft": lambda argument: task_fft(int(argument)),
    "pfft": lambda argument: task_pfft(int(argument)),
    "warm_start": lambda argument: task_warm_start(float(argument)),
    "tolerance": lambda argument: task_tolerance(float(argument)),
}


def run_task(name: str, arguments: list[str]) -> dict:
    if name in TASKS:
        return TASKS[name](arguments[0])
    if name == "growth":
        kind, radius, domain, mesh_kind, save, compare = arguments
        return _growth(
            kind,
            float(radius),
            None if domain == "-" else float(domain),
            mesh_kind,
            None if save == "-" else save,
            None if compare == "-" else compare,
        )
    raise SystemExit(f"unknown task {name}")


# -- the plan -------------------------------------------------------------------------------------
def plan(workdir: Path) -> list[tuple[str, str, list[str]]]:
    """(key, task, arguments) in run order (exact runs first: batched runs compare with them)."""

    def exact_file(radius):
        return str(workdir / f"exact-{radius:g}.npz")

    steps = []
    for n in (129, 257, 513, 1025):
        steps.append((f"fft-{n}", "fft", [str(n)]))
    for cells in (12_500, 25_000, 50_000, 100_000):
        steps.append((f"pfft-{cells}", "pfft", [str(cells)]))
    for radius in (10, 20, 30, 40, 50):
        steps.append(
            (
                f"exact_direct-{radius}",
                "growth",
                ["exact_direct", str(radius), "-", "square", "-", "-"],
            )
        )
    for radius in (20, 40, 60, 80, 160):
        steps.append(
            (
                f"exact_iterative-{radius}",
                "growth",
                ["exact_iterative", str(radius), "-", "square", exact_file(radius), "-"],
            )
        )
    for radius in (20, 40, 80, 160):
        compare = exact_file(radius)
        steps.append(
            (f"batched-{radius}", "growth", ["batched", str(radius), "-", "square", "-", compare])
        )
    for radius in (20, 40, 80):
        steps.append(
            (
                f"batched_direct-{radius}",
                "growth",
                ["batched_direct", str(radius), "-", "square", "-", exact_file(radius)],
            )
        )
    steps.append(("warm_start-30", "warm_start", ["30"]))
    steps.append(("tolerance-60", "tolerance", ["60"]))
    steps.append(("million", "growth", ["batched", "300", "1025", "square", "-", "-"]))
    triangles = str(math.sqrt(100_000))
    steps.append(
        (
            "triangles-exact",
            "growth",
            ["exact_direct", "40", triangles, "triangles", str(workdir / "tri.npz"), "-"],
        )
    )
    steps.append(
        (
            "triangles-batched",
            "growth",
            ["batched_direct", "40", triangles, "triangles", "-", str(workdir / "tri.npz")],
        )
    )
    return steps


def fit_exponent(sizes, times) -> float:
    """Least-squares slope of log(time) against log(size)."""
    return float(
        np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(times, float)), 1)[0]
    )


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _sweep_rows() -> list[dict]:
    sys.path.insert(0, str(HERE))
    from bench_sweep import bench_throughput

    with tempfile.TemporaryDirectory() as directory:
        return bench_throughput(points=8, size=400, repeats=40, directory=Path(directory))


def report(results: dict, sweep: list[dict] | None, load: tuple[float, float]) -> str:
    import numpy

    lines = [
        "## Scale (issue 9)",
        "",
        "Command: `.venv/bin/python benchmarks/bench_scale.py` (every measurement in its own "
        "subprocess; peak memory is its `ru_maxrss`).",
        "",
        f"Machine: {platform.machine()}, {cpu_model()}, nproc {os.cpu_count()}, Python "
        f"{platform.python_version()}, numpy {numpy.__version__}; one BLAS thread, scipy.fft "
        f"on one worker. Shared with other jobs: load average {load[0]:.1f} before and "
        f"{load[1]:.1f} after, so times are upper bounds of a quiet machine's.",
        "",
        "Case: the paper's toughness case (E' = 5 GPa, K' = 3 MPa m^1/2, Q0 = 0.01 m^3/s), "
        "uniform strength K_Ic/sqrt(d), d = 1 m, fracture convention; domain 2.5 R unless "
        "stated. N = broken cells at the end of the run.",
        "",
    ]

    def get(key):
        return results.get(key)

    # Operators.
    rows = [get(f"fft-{n}") for n in (129, 257, 513, 1025)]
    rows = [row for row in rows if row]
    if rows:
        lines += [
            "### Grid operator (FFT) and restricted solves",
            "",
            "Solve: C[S, S] w = 1 on the disc of radius 0.38 n (cold start, relative residual "
            "1e-8), conjugate gradients preconditioned by the restricted single layer "
            "(`toughcal.elasticity.calderon`) or by the diagonal (Jacobi).",
            "",
            "| grid | cells | set-up (s) | matvec (s) | disc cells | single layer: iterations, "
            "s | Jacobi: iterations, s | peak RSS (MiB) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for row in rows:
            side = int(round(math.sqrt(row["cells"])))
            lines.append(
                f"| {side} x {side} | {row['cells']} | {row['setup_s']:.2f} | "
                f"{row['matvec_s']:.4f} | {row['disc_cells']} | {row['calderon_iterations']}, "
                f"{row['calderon_s']:.2f} | {row['jacobi_iterations']}, {row['jacobi_s']:.2f} | "
                f"{row['peak_mib']:.0f} |"
            )
        if len(rows) >= 4:
            cells = [row["cells"] for row in rows]
            lines += [
                "",
                f"Fitted exponents (time ~ N^p over {len(rows)} sizes): matvec "
                f"p = {fit_exponent(cells, [r['matvec_s'] for r in rows]):.2f}; "
                "single-layer solve "
                f"p = {fit_exponent(cells, [r['calderon_s'] for r in rows]):.2f}; "
                f"Jacobi solve p = {fit_exponent(cells, [r['jacobi_s'] for r in rows]):.2f}.",
            ]
        lines.append("")
    rows = [get(f"pfft-{n}") for n in (12_500, 25_000, 50_000, 100_000)]
    rows = [row for row in rows if row]
    if rows:
        lines += [
            "### Precorrected-FFT operator (Delaunay triangles, defaults)",
            "",
            "| cells | mesh (s) | build (s) | matvec (s) | operator (MiB) | peak RSS (MiB) |",
            "|---|---|---|---|---|---|",
        ]
        for row in rows:
            lines.append(
                f"| {row['cells']} | {row['mesh_s']:.1f} | {row['setup_s']:.1f} | "
                f"{row['matvec_s']:.3f} | {row['operator_mib']:.0f} | "
                f"{row['peak_mib']:.0f} |"
            )
        if len(rows) >= 4:
            cells = [row["cells"] for row in rows]
            lines += [
                "",
                f"Fitted exponents: build p = "
                f"{fit_exponent(cells, [r['setup_s'] for r in rows]):.2f}, matvec p = "
                f"{fit_exponent(cells, [r['matvec_s'] for r in rows]):.2f}, memory p = "
                f"{fit_exponent(cells, [r['operator_mib'] for r in rows]):.2f}.",
            ]
        lines.append("")

    # Growth.
    series = {
        ("exact, direct", "exact, incremental direct factor (`--response direct`)"): [
            get(f"exact_direct-{r}") for r in (10, 20, 30, 40, 50)
        ],
        ("exact, iterative", "exact, single-layer CG every event (`--response iterative`)"): [
            get(f"exact_iterative-{r}") for r in (20, 40, 60, 80, 160)
        ],
        (
            "batched, iterative",
            "batched, eps = 1e-3, local updates (`--response iterative --batch-tolerance 1e-3`)",
        ): [get(f"batched-{r}") for r in (20, 40, 80, 160)] + [get("million")],
        (
            "batched, direct",
            "batched, eps = 1e-3, direct factor (`--response direct --batch-tolerance 1e-3`)",
        ): [get(f"batched_direct-{r}") for r in (20, 40, 80)],
    }
    lines += [
        "### Growth time and memory against N (square grid, to R = 10 ... 300 d)",
        "",
        "| mode | R/d | grid | N broken | events | global solves (mean CG iterations) | "
        "growth (s) | set-up (s) | peak RSS (MiB) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    fits = []
    for (short, label), rows in series.items():
        rows = [row for row in rows if row]
        for row in rows:
            side = int(round(math.sqrt(row["cells"])))
            solves = (
                f"{row['global_solves']} ({row['mean_iterations']:.1f})"
                if "global_solves" in row
                else "-"
            )
            lines.append(
                f"| {short} | {row['radius_cells']:g} | {side}^2 | "
                f"{row['broken']} | {row['events']} | {solves} | "
                f"{row['growth_s']:.1f} | {row['setup_s']:.1f} | "
                f"{row['peak_mib']:.0f} |"
            )
        if len(rows) >= 4:
            exponent = fit_exponent([r["broken"] for r in rows], [r["growth_s"] for r in rows])
            fits.append(
                f"- {label}: growth time ~ N^{exponent:.2f} ({len(rows)} sizes, "
                f"N = {rows[0]['broken']} ... {rows[-1]['broken']})"
            )
    lines += ["", "Fitted exponents (least squares of log time against log N):", "", *fits, ""]
    exact, batched = get("exact_iterative-160"), get("batched-160")
    if exact and batched:
        lines += [
            f"At R = 160 d ({batched['broken']} broken cells) batched growth takes "
            f"{batched['growth_s']:.0f} s against {exact['growth_s']:.0f} s for exact "
            f"growth ({exact['growth_s'] / batched['growth_s']:.0f} times faster): "
            f"{batched['global_solves']} global solves instead of {exact['events']}, "
            "the cascades decided on local patch updates. The direct factor's memory "
            "grows as N^2 (the batched direct run at R = 80 d peaks at "
            f"{(get('batched_direct-80') or {}).get('peak_mib', float('nan')) / 1024:.1f} "
            "GiB).",
            "",
        ]

    lines += [
        "### Batched against exact growth",
        "",
        "Per window of R/d: the time-averaged ratio R_eq(t)/R_eq,exact(t) - 1 over 2 000 "
        "log-spaced times (the staircases compared at equal injected volume), and the change of "
        "the calibration's window mean of R_eq/R_K - 1 (docs/physics.md section 4), in %.",
        "",
        "| mode | R/d | " + " | ".join(f"{lo}-{hi}" for lo, hi in WINDOWS) + " | max |",
        "|---|---|" + "---|" * (len(WINDOWS) + 1),
    ]
    for key in (
        "batched-20",
        "batched-40",
        "batched-80",
        "batched-160",
        "batched_direct-20",
        "batched_direct-40",
        "batched_direct-80",
        "triangles-batched",
    ):
        row = get(key)
        if not row or "difference" not in row:
            continue
        cells = {d["low"]: d for d in row["difference"]}
        values = []
        for low, _high in WINDOWS:
            entry = cells.get(low)
            values.append(
                ""
                if entry is None
                else f"{100 * entry['time_averaged']:+.3f} / {100 * entry['window_mean']:+.3f}"
            )
        largest = max(
            max(abs(d["time_averaged"]), abs(d["window_mean"])) for d in row["difference"]
        )
        lines.append(
            f"| {row['kind'].replace('_', ', ')} ({row['mesh']}) | "
            f"{row['radius_cells']:g} | " + " | ".join(values) + f" | {100 * largest:.3f} |"
        )
    lines.append("")

    warm = get("warm_start-30")
    if warm:
        lines += [
            "### Warm starts (exact growth to R = 30 d, every event solved)",
            "",
            "| solve tolerance | warm start | events | mean CG iterations per event | growth (s) |",
            "|---|---|---|---|---|",
        ]
        for row in warm["rows"]:
            lines.append(
                f"| {row['tolerance']:g} | {row['warm_start']} | {row['events']} | "
                f"{row['mean_iterations']:.2f} | {row['growth_s']:.1f} |"
            )
        lines += [
            "",
            "Warm starts save little at 1e-12: the count is set by the ~0.25 "
            "convergence factor per iteration of the preconditioned system. At 1e-6 "
            "without a batch window the solve error (~2e-7 in critical pressures) exceeds "
            "the tie tolerance 1e-9, and the square's symmetric ties can split into "
            "separate events (more events than 320); batched growth's window (1e-3) "
            "absorbs that.",
            "",
        ]
    accuracy = get("tolerance-60")
    if accuracy:
        lines += [
            f"### Solve tolerance against accuracy (broken set of {accuracy['broken']} cells, "
            f"R = {accuracy['radius_cells']:g} d, warm start from 10 events earlier)",
            "",
            "| relative residual | CG iterations | max error of the front's critical pressures "
            "| volume error |",
            "|---|---|---|---|",
        ]
        for row in accuracy["rows"]:
            lines.append(
                f"| {row['tolerance']:g} | {row['iterations']} | "
                f"{row['pressure_error']:.1e} | {row['volume_error']:.1e} |"
            )
        lines.append("")
    million = get("million")
    if million:
        lines += [
            "### The 10^6-cell run",
            "",
            f"1025 x 1025 grid ({million['cells']} cells), batched growth to R = 300 d: "
            f"{million['broken']} broken cells, {million['events']} events, "
            f"{million.get('global_solves', 0)} global solves (mean "
            f"{million.get('mean_iterations', 0):.1f} CG iterations), "
            f"{million.get('local_updates', 0)} local updates; growth "
            f"{million['growth_s']:.0f} s ({million['growth_s'] / 60:.1f} min), set-up "
            f"{million['setup_s']:.1f} s, peak memory {million['peak_mib']:.0f} MiB "
            f"({million['peak_mib'] / 1024:.2f} GiB; limit 8 GiB). Final R_eq = "
            f"{million['final_radius']:.1f} d, status {million['status']}.",
            "",
            "Command (run once, in the background): `nohup .venv/bin/python "
            "benchmarks/bench_scale.py --reuse --only million > scale-million.log 2>&1 &`; "
            "the same run from the CLI: `toughcal grow --case toughness --element-size 1 "
            "--domain-size 1025 --final-radius 300 --time 1e9 --response iterative "
            "--batch-tolerance 1e-3`.",
            "",
        ]
    rows = [get("triangles-exact"), get("triangles-batched")]
    if any(rows):
        lines += [
            "### 100 000 triangles to R = 40 d",
            "",
            "Delaunay triangles of a jittered lattice, domain sqrt(1e5) d wide, "
            "precorrected-FFT operator (exact near field) for `block`, incremental direct "
            "factor of the broken set.",
            "",
            "| mode | cells | N broken | events | set-up (s) | growth (s) | peak RSS (MiB) |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in rows:
            if row:
                lines.append(
                    f"| {row['kind']} | {row['cells']} | {row['broken']} | "
                    f"{row['events']} | {row['setup_s']:.1f} | {row['growth_s']:.1f} | "
                    f"{row['peak_mib']:.0f} |"
                )
        lines.append("")
    if sweep:
        lines += [
            "### Sweep throughput (`bench_sweep.bench_throughput`, 8 demo points)",
            "",
            "| workers | points | wall (s) | points/s | mean point (s) | same results |",
            "|---|---|---|---|---|---|",
        ]
        for row in sweep:
            lines.append(
                f"| {row['workers']} | {row['points']} | {row['wall']:.2f} | "
                f"{row['rate']:.3f} | {row['mean_point']:.3f} | "
                f"{'yes' if row['identical'] else 'NO'} |"
            )
        lines.append("")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", nargs="+", help=argparse.SUPPRESS)
    parser.add_argument("--only", nargs="+", default=None, metavar="SUBSTRING")
    parser.add_argument("--reuse", action="store_true", help="keep measurements in scale.json")
    parser.add_argument("--workdir", default=None, help="where exact histories are kept")
    parser.add_argument("--no-sweep", action="store_true", help="skip the sweep throughput")
    args = parser.parse_args()
    if args.task:
        print(json.dumps(run_task(args.task[0], args.task[1:])), flush=True)
        return 0
    RESULTS.mkdir(exist_ok=True)
    store = RESULTS / "scale.json"
    results = json.loads(store.read_text()) if (args.reuse and store.exists()) else {}
    workdir = Path(args.workdir or RESULTS / ".scale-work")
    workdir.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()[0]
    environment = {
        **os.environ,
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    }
    for key, task, arguments in plan(workdir):
        selected = args.only is None or any(part in key for part in args.only)
        if not selected or (args.reuse and key in results and args.only is None):
            continue
        print(f"[bench_scale] {key} ...", flush=True)
        output = subprocess.run(
            [sys.executable, __file__, "--task", task, *arguments],
            capture_output=True,
            text=True,
            env=environment,
        )
        if output.returncode != 0:
            print(output.stderr, file=sys.stderr)
            raise SystemExit(f"task {key} failed")
        results[key] = json.loads(output.stdout.strip().splitlines()[-1])
        print(f"[bench_scale] {key}: {results[key]}", flush=True)
        store.write_text(json.dumps(results, indent=1))
    sweep = None if args.no_sweep else _sweep_rows()
    (RESULTS / "scale.md").write_text(report(results, sweep, (load_before, os.getloadavg()[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
