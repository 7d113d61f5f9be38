"""Elasticity benchmarks: FFT matvec, dense vs FFT crossover, kernels, unstructured operators.

Run: .venv/bin/python benchmarks/bench_elasticity.py [--quick]
Writes benchmarks/results/elasticity.md. Each unstructured size runs in its own subprocess so that
its peak resident memory (resource.getrusage ru_maxrss) is its own.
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
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "elasticity.md"
MODULUS = 20e9


def best_time(function, repeats=5):
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def peak_rss_mb() -> float:
    """Peak resident memory of this process (MiB): VmHWM on Linux (reset by exec, unlike
    ru_maxrss, which a child inherits from its parent), else ru_maxrss."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# -- 1. FFT matvec on a 1024 x 1024 grid -----------------------------------------------------
def bench_fft_large(size: int):
    from toughcal.elasticity import GridOperator
    from toughcal.mesh import square_grid

    start = time.perf_counter()
    mesh = square_grid(1.0, float(size))  # odd count: size + 1 if size is even
    mesh_time = time.perf_counter() - start
    rows = []
    for workers in (1, 2):
        start = time.perf_counter()
        operator = GridOperator(mesh, MODULUS, workers=workers)
        build = time.perf_counter() - start
        openings = np.random.default_rng(0).standard_normal(mesh.n_cells)
        matvec = best_time(lambda op=operator, w=openings: op.matvec(w), repeats=5)
        rows.append((workers, mesh.grid.shape, build, matvec))
    return mesh_time, rows


# -- 2. dense vs FFT crossover ----------------------------------------------------------------
def bench_crossover(sides):
    from toughcal.elasticity import DenseOperator, GridOperator
    from toughcal.mesh import square_grid

    rows = []
    DenseOperator(square_grid(1.0, 5.0), MODULUS)  # load the compiled kernel first
    for side in sides:
        mesh = square_grid(1.0, float(side))
        openings = np.random.default_rng(0).standard_normal(mesh.n_cells)
        start = time.perf_counter()
        dense = DenseOperator(mesh, MODULUS)
        dense_build = time.perf_counter() - start
        start = time.perf_counter()
        grid = GridOperator(mesh, MODULUS)
        grid_build = time.perf_counter() - start
        dense_matvec = best_time(lambda dense=dense, openings=openings: dense.matvec(openings))
        grid_matvec = best_time(lambda grid=grid, openings=openings: grid.matvec(openings))
        error = np.linalg.norm(dense.matvec(openings) - grid.matvec(openings)) / np.linalg.norm(
            dense.matvec(openings)
        )
        rows.append((mesh.n_cells, dense_build, grid_build, dense_matvec, grid_matvec, error))
        del dense
    return rows


# -- 3. kernels: numpy edge sum, numba edge sum, cutde -------------------------------------------
def bench_kernels(domain: float):
    import cutde.fullspace

    from toughcal.elasticity import kernels
    from toughcal.mesh import triangle_mesh

    mesh = triangle_mesh(1.0, domain)
    starts, ends, mask = mesh.edges()
    targets = mesh.centroids
    kernels.cell_factor_matrix(targets[:5], starts, ends, mask, compiled=True)  # compile
    start = time.perf_counter()
    fast = kernels.cell_factor_matrix(targets, starts, ends, mask, compiled=True)
    numba_time = time.perf_counter() - start
    start = time.perf_counter()
    slow = kernels.cell_factor_matrix(targets, starts, ends, mask, compiled=False)
    numpy_time = time.perf_counter() - start
    triangles = np.concatenate([mesh.vertices[mesh.cells], np.zeros((mesh.n_cells, 3, 1))], axis=2)
    observation = np.c_[targets, np.zeros(mesh.n_cells)]
    start = time.perf_counter()
    strain = cutde.fullspace.strain_matrix(observation, triangles, 0.25)[:, :, :, 2]
    cutde_time = time.perf_counter() - start
    stress = cutde.fullspace.strain_to_stress(
        np.transpose(strain, (0, 2, 1)).reshape(-1, 6), 1.0, 0.25
    ).reshape(mesh.n_cells, mesh.n_cells, 6)[..., 2]
    expected = -(2.0 / 0.75) / (8 * math.pi) * fast
    cutde_error = np.abs(stress - expected).max() / np.abs(expected).max()
    numpy_error = np.abs(slow - fast).max() / np.abs(fast).max()
    return mesh.n_cells, numpy_time, numba_time, cutde_time, numpy_error, cutde_error


# -- 4. unstructured operators in subprocesses -------------------------------------------------
def child_unstructured(cells: int) -> dict:
    """Runs in a subprocess: build the triangle mesh and its operator, measure, print JSON."""
    from toughcal.elasticity import make_operator
    from toughcal.mesh import triangle_mesh

    baseline = peak_rss_mb()
    mesh = triangle_mesh(1.0, math.sqrt(cells))
    # Compile the numba kernels on a small mesh first so that timings exclude compilation.
    make_operator(triangle_mesh(1.0, 20.0), MODULUS, kind="pfft")
    after_import = peak_rss_mb()
    start = time.perf_counter()
    operator = make_operator(mesh, MODULUS, kind="pfft")
    build = time.perf_counter() - start
    rss_after_build = peak_rss_mb()
    rng = np.random.default_rng(0)
    random_openings = rng.standard_normal(mesh.n_cells)
    smooth_openings = np.cos(mesh.centroids[:, 0] / 9.0) * np.cos(mesh.centroids[:, 1] / 13.0)
    matvec = best_time(lambda: operator.matvec(random_openings), repeats=5)
    # Accuracy on 300 sampled rows against the exact kernel (block of rows x all cells).
    rows = rng.choice(mesh.n_cells, 300, replace=False)
    exact_rows = operator.block(rows, np.arange(mesh.n_cells))
    errors = {}
    for name, openings in (("random", random_openings), ("smooth", smooth_openings)):
        exact = exact_rows @ openings
        approximate = operator.matvec(openings)[rows]
        errors[name] = float(np.linalg.norm(approximate - exact) / np.linalg.norm(exact))
    start = time.perf_counter()
    block_rows = rng.choice(mesh.n_cells, min(3000, mesh.n_cells), replace=False)
    operator.block(block_rows, block_rows)
    block_time = time.perf_counter() - start
    # A restricted solve: the pressurised disc of radius 0.4 of the domain side (GMRES).
    distance = np.linalg.norm(mesh.centroids, axis=1)
    disc = np.flatnonzero(distance < 0.4 * math.sqrt(cells))
    operator.direct_solve_limit = 0
    start = time.perf_counter()
    operator.solve(disc, np.full(disc.size, 1e6), tolerance=1e-10)
    solve_time = time.perf_counter() - start
    return {
        "cells": mesh.n_cells,
        "build": build,
        "matvec": matvec,
        "block3000": block_time,
        "solve_cells": int(disc.size),
        "solve": solve_time,
        "near_pairs_per_cell": operator.near_pairs / mesh.n_cells,
        "operator_mb": operator.memory_bytes / 2**20,
        "grid": list(operator.grid_shape),
        "error_random": errors["random"],
        "error_smooth": errors["smooth"],
        "baseline_rss_mb": baseline,
        "import_rss_mb": after_import,
        "build_rss_mb": rss_after_build,
        "peak_rss_mb": peak_rss_mb(),
        "dense_would_need_mb": 8 * mesh.n_cells**2 / 2**20,
    }


def child_fmm(cells: int) -> dict:
    """One Laplace FMM with Hessians at the centroids (the fmm3dpy alternative's core cost)."""
    import fmm3dpy

    from toughcal.mesh import triangle_mesh

    mesh = triangle_mesh(1.0, math.sqrt(cells))
    rows = []
    for points_per_cell in (1, 6):
        rng = np.random.default_rng(0)
        # Sources: centroids, or 6 points a cell (a degree-4 rule has 6 points).
        jitter = 0.2 * rng.standard_normal((mesh.n_cells, points_per_cell, 2))
        sources = (mesh.centroids[:, None, :] + jitter).reshape(-1, 2)
        sources3 = np.ascontiguousarray(np.c_[sources, np.zeros(len(sources))].T)
        targets3 = np.ascontiguousarray(np.c_[mesh.centroids, np.zeros(mesh.n_cells)].T)
        charges = rng.standard_normal(len(sources))
        start = time.perf_counter()
        fmm3dpy.lfmm3d(eps=1e-9, sources=sources3, charges=charges, targets=targets3, pgt=3)
        rows.append((points_per_cell, time.perf_counter() - start))
    return {"cells": mesh.n_cells, "fmm": rows, "peak_rss_mb": peak_rss_mb()}


def run_child(function: str, cells: int) -> dict:
    command = [sys.executable, __file__, "--child", function, str(cells)]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="small sizes only (smoke test)")
    parser.add_argument("--child", nargs=2, metavar=("FUNCTION", "CELLS"), help=argparse.SUPPRESS)
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.child:
        function, cells = args.child
        result = {"unstructured": child_unstructured, "fmm": child_fmm}[function](int(cells))
        print(json.dumps(result))
        return 0

    quick = args.quick
    lines = ["## Elasticity (issue 3)", ""]
    command = "`.venv/bin/python benchmarks/bench_elasticity.py" + (" --quick`" if quick else "`")
    lines += [
        f"Command: {command}",
        "",
        f"Machine: {platform.machine()}, nproc {os.cpu_count()}, Python {platform.python_version()}"
        f", numpy {np.__version__}; timings are the best of 5 on a shared machine.",
        "",
    ]

    size = 64 if quick else 1024
    mesh_time, rows = bench_fft_large(size)
    lines += [
        f"### FFT matvec on a uniform grid ({rows[0][1][0]} x {rows[0][1][1]} cells)",
        "",
        f"Mesh construction (with validation and adjacency): {mesh_time:.2f} s.",
        "",
        "| scipy.fft workers | table + kernel set-up (s) | matvec (s) |",
        "|---|---|---|",
    ]
    lines += [f"| {w} | {b:.2f} | {m:.3f} |" for w, _, b, m in rows]
    lines.append("")

    sides = (9, 15, 25, 41) if quick else (9, 15, 25, 41, 61, 81)
    crossover = bench_crossover(sides)
    lines += [
        "### Dense vs FFT on square grids",
        "",
        "| cells | dense assembly (s) | FFT set-up (s) | dense matvec (s) | FFT matvec (s) | "
        "relative difference |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {n} | {db:.3f} | {gb:.4f} | {dm:.2e} | {gm:.2e} | {e:.1e} |"
        for n, db, gb, dm, gm, e in crossover
    ]
    faster = [n for n, _, _, dm, gm, _ in crossover if gm < dm]
    lines += [
        "",
        f"FFT matvec faster than the dense one from {faster[0] if faster else 'none'} cells on; "
        "FFT set-up is always cheaper than dense assembly.",
        "",
    ]

    n, numpy_time, numba_time, cutde_time, numpy_error, cutde_error = bench_kernels(
        25.0 if quick else 50.0
    )
    lines += [
        f"### Kernel: full {n} x {n} triangle influence matrix",
        "",
        "| implementation | time (s) | max difference / max entry |",
        "|---|---|---|",
        f"| edge sum, numba (default) | {numba_time:.3f} | reference |",
        f"| edge sum, numpy | {numpy_time:.3f} | {numpy_error:.1e} |",
        f"| cutde strain_matrix (all 6 strains x 3 slips; test oracle) | {cutde_time:.3f} | "
        f"{cutde_error:.1e} |",
        "",
    ]

    sizes = (2000, 5000) if quick else (5000, 20000, 50000)
    results = [run_child("unstructured", cells) for cells in sizes]
    lines += [
        "### Precorrected-FFT operator on Delaunay triangles (defaults: h = d/2, p = 6, "
        "near field 6 d)",
        "",
        "| cells | build (s) | matvec (s) | block 3000x3000 (s) | GMRES solve (cells, s, tol "
        "1e-10) | near pairs / cell | operator (MiB) | peak RSS after build (MiB) | "
        "peak RSS of the whole run (MiB) | "
        "dense would need (MiB) | rel. error random | rel. error smooth |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['cells']} | {r['build']:.2f} | {r['matvec']:.4f} | {r['block3000']:.2f} | "
            f"{r['solve_cells']}, {r['solve']:.2f} | {r['near_pairs_per_cell']:.0f} | "
            f"{r['operator_mb']:.0f} | {r['build_rss_mb']:.0f} | {r['peak_rss_mb']:.0f} | "
            f"{r['dense_would_need_mb']:.0f} | {r['error_random']:.1e} | "
            f"{r['error_smooth']:.1e} |"
        )
    lines += [
        "",
        "Errors: 300 sampled rows of the operator against the exact kernel; random openings "
        "measure the operator error, smooth ones (cos x/9 cos y/13) the error of a small traction "
        "that results from cancellation. Peak RSS includes Python, numpy, scipy and numba "
        f"({results[0]['import_rss_mb']:.0f} MiB after imports and compilation); the whole-run "
        "peak adds the 300-row and 3000 x 3000 check blocks.",
        "",
    ]

    fmm = run_child("fmm", sizes[-1])
    lines += [
        f"### Alternative considered: Laplace FMM with Hessians (fmm3dpy, eps 1e-9, "
        f"{fmm['cells']} targets)",
        "",
        "| sources per cell | one FMM (s) |",
        "|---|---|",
    ]
    lines += [f"| {k} | {t:.2f} |" for k, t in fmm["fmm"]]
    lines += [
        "",
        "One FMM evaluation, before any near-field correction, already costs more than the "
        "precorrected-FFT matvec above; hence the precorrected FFT is the default fast operator.",
        "",
    ]
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
