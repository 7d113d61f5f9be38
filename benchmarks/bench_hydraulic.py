"""Benchmark of the fluid-driven growth model (issue 7 targets).

The paper's three cases (viscosity tau = 0.12, transition tau = 217, toughness tau = 1.8e6) on
square grids with 25 elements across the final Dontsov radius, a = 1 (``--calibrated`` adds the
calibrated and the corrected strengths): wall time (target < 2 minutes, aim 15 s; an open LEFM
simulator needs ~300 s for the viscosity case at 36 cells across here), CPU time, steps, Newton
and GMRES iterations, factorisations, and the errors against Dontsov (2016) at t = 1000 s.

Each run happens in a fresh subprocess (its own peak memory, one BLAS thread). Writes
benchmarks/results/hydraulic.md. Run: .venv/bin/python benchmarks/bench_hydraulic.py
[--cells N] [--calibrated]

``--triangles SEEDS [--user-mesh]`` (issue 19): instead, the toughness case on triangles with
the strengths exported by ``toughcal strength --mesh FILE``, as whole ``toughcal`` processes
(the triangles family at 25 elements across, or the issue's 8 192-triangle Delaunay mesh);
writes benchmarks/results/hydraulic_triangles_{family,user}.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RUN = r"""
import json, resource, sys, time
from toughcal.cases import build_case, builtin_case_parameters
from toughcal.growth.hydraulic_runner import HydraulicRunSpec, hydraulic_summary, run_hydraulic
from toughcal.growth.runner import StrengthSpec
from toughcal.mesh.factory import MeshSpec
from toughcal.reference.radial import DontsovSolution
name, cells, rule = sys.argv[1], float(sys.argv[2]), sys.argv[3]
case = build_case(builtin_case_parameters(name), name=name)
radius = float(DontsovSolution(case).radius(case.time))
spec = HydraulicRunSpec(mesh=MeshSpec(element_size=radius / cells),
                        strength=StrengthSpec(rule=rule))
wall, cpu = time.perf_counter(), time.process_time()
history = run_hydraulic(case, spec)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
summary = hydraulic_summary(history, case)
solver = history.metadata["solver"]
print(json.dumps({
    "case": name, "rule": rule, "tau": summary["tau"], "cells_across": cells,
    "element_size": summary["element_size"], "broken": summary["broken_elements"],
    "events": summary["events"], "steps": summary["steps"],
    "attempts": solver["attempts"], "newton": solver["newton_iterations"],
    "gmres": solver["gmres_iterations"], "factorisations": solver["factorisations"],
    "wall_s": wall, "cpu_s": cpu,
    "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    "radius_error": summary["radius_error"], "opening_error": summary["opening_error"],
    "net_pressure_error": summary["net_pressure_error"],
    "circularity": summary["circularity"],
    "mass": summary["max_mass_balance_error"], "status": summary["status"],
    "windows": {f"{row['window_low']:g}-{row['window_high']:g}": row.get("mean")
                for row in summary["radius_windows"]},
}))
"""

CASES = ("viscosity", "transition", "toughness")

# Exported strengths on triangles, whole `toughcal` processes (issue 19): a mesh file, its
# strengths from `toughcal strength --mesh FILE` (as a user gets them: no centring term), then
# `toughcal grow --fluid --mesh FILE --strength-field CSV --json`. ``family``: the triangles
# family at 25 elements across the Dontsov radius of the toughness case (domain 3 R); ``user``:
# the mesh, a Delaunay triangulation of a 160 m square lattice, h = 2.5 m, every inner
# vertex jittered uniformly by up to 0.35 h (8 192 triangles).
MESH = r"""
import sys, meshio, numpy as np
from scipy.spatial import Delaunay
from toughcal.cases import build_case, builtin_case_parameters
from toughcal.mesh.factory import MeshSpec, build_mesh
from toughcal.reference.radial import DontsovSolution
kind, seed, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
if kind == "family":
    case = build_case(builtin_case_parameters("toughness"), name="toughness")
    radius = float(DontsovSolution(case).radius(case.time))
    spec = MeshSpec(kind="triangles", element_size=radius / 25.0, domain_size=3 * radius, seed=seed)
    mesh = build_mesh(spec, (0.0, 0.0))
    points, triangles = np.asarray(mesh.vertices), np.asarray(mesh.cells)[:, :3]
else:
    h, side = 2.5, 160.0
    axis = np.linspace(-side / 2, side / 2, int(round(side / h)) + 1)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    points = np.column_stack((x.ravel(), y.ravel()))
    inner = np.all(np.abs(points) < side / 2 - 1e-9, axis=1)
    rng = np.random.default_rng(seed)
    points[inner] += rng.uniform(-0.35 * h, 0.35 * h, (int(inner.sum()), 2))
    triangles = Delaunay(points).simplices
meshio.write(path, meshio.Mesh(np.column_stack((points, np.zeros(len(points)))),
                               [("triangle", triangles)]))
print(len(triangles))
"""


def _percent(value) -> str:
    return "n/a" if value is None else f"{100 * value:+.2f} %"


def _load_average() -> str:
    try:
        return ", ".join(f"{value:.1f}" for value in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def _exported_triangles(kind: str, seed: int, folder: Path) -> dict:
    """One exported-strength fluid run on triangles (see MESH); CPU of the two processes."""
    import resource

    folder.mkdir(parents=True, exist_ok=True)
    mesh_path, strength_path = folder / f"{kind}{seed}.vtu", folder / f"{kind}{seed}.csv"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    cells = subprocess.run(
        [sys.executable, "-c", MESH, kind, str(seed), str(mesh_path)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    ).stdout.split()[-1]
    toughcal = [sys.executable, "-m", "toughcal"]
    subprocess.run(
        [*toughcal, "strength", "--case", "toughness", "--mesh", str(mesh_path)]
        + ["--output", str(strength_path), "--json"],
        capture_output=True,
        check=True,
        env=env,
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter()
    output = subprocess.run(
        [*toughcal, "grow", "--fluid", "--case", "toughness", "--mesh", str(mesh_path)]
        + ["--strength-field", str(strength_path), "--json", "--quiet"],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    ).stdout
    wall = time.perf_counter() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    summary = json.loads(output)
    return {
        "mesh": kind,
        "seed": seed,
        "cells": int(cells),
        "cells_across": summary["equivalent_radius"] / summary["element_size"],
        "broken": summary["broken_elements"],
        "events": summary["events"],
        "steps": summary["steps"],
        "newton": summary["newton_iterations"],
        "gmres": summary["linear_iterations"],
        "wall_s": wall,
        "cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "radius_error": summary["radius_error"],
        "circularity": summary["circularity"],
        "centroid_circularity": summary["centroid_circularity"],
        "drift": summary["drift"],
        "opening_error": summary["opening_error"],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=float, default=25.0, help="elements across R (25)")
    parser.add_argument(
        "--calibrated",
        action="store_true",
        help="also the calibrated and the corrected (calibrated + geometric correction) rules",
    )
    parser.add_argument(
        "--triangles",
        default=None,
        metavar="SEEDS",
        help="only the exported-strength triangle runs (comma-separated seeds) on the "
        "triangles family at 25 across, whole processes (writes results/hydraulic_triangles.md)",
    )
    parser.add_argument(
        "--user-mesh",
        action="store_true",
        help="with --triangles: the issue's 8 192-triangle Delaunay mesh instead of the family",
    )
    args = parser.parse_args(argv)
    if args.triangles is not None:
        return _triangles_main(args)
    rules = ("uniform", "calibrated", "corrected") if args.calibrated else ("uniform",)
    rows = []
    load_before = _load_average()
    for rule in rules:
        for name in CASES:
            output = (
                subprocess.run(
                    [sys.executable, "-c", RUN, name, str(args.cells), rule],
                    capture_output=True,
                    text=True,
                    check=True,
                    env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
                )
                .stdout.strip()
                .splitlines()[-1]
            )
            row = json.loads(output)
            rows.append(row)
            print(row, flush=True)
    import numpy

    command = (
        "`.venv/bin/python benchmarks/bench_hydraulic.py"
        + (f" --cells {args.cells:g}" if args.cells != 25.0 else "")
        + (" --calibrated" if args.calibrated else "")
        + "`"
    )
    lines = [
        "## Fluid-driven growth (lubrication + displacement discontinuities, tensile-strength "
        "rule)",
        "",
        f"Command: {command}",
        f"Machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, numpy {numpy.__version__}; one BLAS thread. "
        f"Load average before / after: {load_before} / {_load_average()} (other sessions share "
        "the cores: compare CPU times).",
        "",
        "Square grids, injection at a cell centre, d = Dontsov radius at 1000 s / "
        f"{args.cells:g}. Errors at t = 1000 s against Dontsov (2016): R_eq, the source "
        "element's opening (against w(0)) and net pressure (against p(rho = 0.1), the reference's "
        "pressure 'at the injection point'; the source element samples the log-singular "
        "centre closer in, so it reads higher). R error is the final R_eq, which sits on the "
        "staircase (+-1.5 % at this size depending on where t = 1000 s falls between breaks); "
        "'R/d 15-20' and '20-30' are the means of R_eq/R_ref - 1 over the break levels in those "
        "windows (docs/physics.md section 4), the smoother measure. Target: < 120 s per case, aim "
        "15 s.",
        "",
        "| case | tau | strength | broken | events | steps | attempts | Newton | GMRES | LU "
        "builds | wall (s) | CPU (s) | peak RSS (MiB) | R error | R/d 15-20 | R/d 20-30 | "
        "w(0) error | p error | circularity | mass balance |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['case']} | {row['tau']:.4g} | {row['rule']} | {row['broken']} | "
            f"{row['events']} | {row['steps']} | {row['attempts']} | {row['newton']} | "
            f"{row['gmres']} | {row['factorisations']} | {row['wall_s']:.1f} | "
            f"{row['cpu_s']:.1f} | {row['peak_rss_mib']:.0f} | {100 * row['radius_error']:+.2f} % "
            f"| {_percent(row['windows'].get('15-20'))} | {_percent(row['windows'].get('20-30'))} "
            f"| {100 * row['opening_error']:+.2f} % | {100 * row['net_pressure_error']:+.1f} % | "
            f"{row['circularity']:.3f} | {row['mass']:.0e} |"
        )
    lines.append("")
    path = HERE / "results" / "hydraulic.md"
    path.parent.mkdir(exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")
    return 0


def _triangles_main(args) -> int:
    kind = "user" if args.user_mesh else "family"
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for seed in (int(item) for item in args.triangles.split(",")):
            row = _exported_triangles(kind, seed, Path(folder))
            rows.append(row)
            print(row, flush=True)
    command = (
        f"`.venv/bin/python benchmarks/bench_hydraulic.py --triangles {args.triangles}"
        + (" --user-mesh" if args.user_mesh else "")
        + "`"
    )
    lines = [
        "## Fluid-driven growth on triangles with exported strengths",
        "",
        f"Command: {command}; load average after: {_load_average()}. Toughness case, strengths "
        "from `toughcal strength --mesh FILE` (no centring term), whole `toughcal grow --fluid` "
        "processes (CPU = user + sys of the process).",
        "",
        "| mesh | seed | cells | R/d | broken | events | steps | Newton | GMRES | wall (s) | "
        "CPU (s) | R error | circularity | about its centre | drift (d) | w(0) error |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['mesh']} | {row['seed']} | {row['cells']} | {row['cells_across']:.1f} | "
            f"{row['broken']} | {row['events']} | {row['steps']} | {row['newton']} | "
            f"{row['gmres']} | {row['wall_s']:.1f} | {row['cpu_s']:.1f} | "
            f"{100 * row['radius_error']:+.2f} % | {row['circularity']:.3f} | "
            f"{row['centroid_circularity']:.3f} | {row['drift']:.2f} | "
            f"{100 * row['opening_error']:+.2f} % |"
        )
    if len(rows) >= 3:  # an ensemble of seeds: the spread of the front measures
        lines.append("")
        for name, label in (
            ("circularity", "circularity"),
            ("centroid_circularity", "about its centre"),
            ("drift", "drift (d)"),
            ("radius_error", "R error (fraction)"),
        ):
            values = np.array([row[name] for row in rows])
            lines.append(
                f"- {label}: mean {values.mean():.4g}, standard deviation "
                f"{values.std(ddof=1):.2g}, range {values.min():.4g} to {values.max():.4g} "
                f"over {values.size} seeds"
            )
        passing = sum(row["circularity"] >= 0.95 for row in rows)
        lines.append(f"- circularity >= 0.95: {passing} of {len(rows)} seeds")
    path = HERE / "results" / f"hydraulic_triangles_{kind}.md"
    path.parent.mkdir(exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
