"""Benchmark of the fluid-driven growth model (issue 7 targets).

The paper's three cases (viscosity tau = 0.12, transition tau = 217, toughness tau = 1.8e6) on
square grids with 25 elements across the final Dontsov radius, a = 1 (``--calibrated`` adds the
calibrated and the corrected strengths): wall time (target < 2 minutes, aim 15 s; an open LEFM
simulator needs ~300 s for the viscosity case at 36 cells across here), CPU time, steps, Newton
and GMRES iterations, factorisations, and the errors against Dontsov (2016) at t = 1000 s.

Each run happens in a fresh subprocess (its own peak memory, one BLAS thread). Writes
benchmarks/results/hydraulic.md. Run: .venv/bin/python benchmarks/bench_hydraulic.py
[--cells N] [--calibrated]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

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


def _percent(value) -> str:
    return "n/a" if value is None else f"{100 * value:+.2f} %"


def _load_average() -> str:
    try:
        return ", ".join(f"{value:.1f}" for value in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=float, default=25.0, help="elements across R (25)")
    parser.add_argument(
        "--calibrated",
        action="store_true",
        help="also the calibrated and the corrected (calibrated + geometric correction) rules",
    )
    args = parser.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
