"""Sweep throughput: points per second on 0 (in-process), 1 and 2 local worker processes.

Run: .venv/bin/python benchmarks/bench_sweep.py [--points N] [--repeats R]
Writes benchmarks/results/sweep.md.

The point function is toughcal.calibration.demo:demo_point with fixed parameters (size 400,
40 fresh draws: ~0.5 s of single-threaded LAPACK on this machine), so the workload is the same
on every run and every machine. Each configuration writes a fresh store; the wall time includes
starting the worker processes and committing every result (synchronous=FULL), i.e. what a user
waits for. A second table measures the coordinator's own cost per point: registering the points
and committing one outcome per transaction.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from toughcal.calibration.store import PointOutcome, SweepStore, results_json
from toughcal.calibration.sweep import ParameterGrid, run_sweep

RESULTS = Path(__file__).resolve().parent / "results" / "sweep.md"
FUNCTION = "toughcal.calibration.demo:demo_point"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def bench_throughput(points: int, size: int, repeats: int, directory: Path) -> list[dict]:
    grid = ParameterGrid({"seed": list(range(points))}, fixed={"size": size, "repeats": repeats})
    rows, reference = [], None
    for workers in (0, 1, 2):
        store = directory / f"throughput-{workers}.sqlite"
        start = time.perf_counter()
        table = run_sweep(grid, FUNCTION, store, workers=workers, progress=False)
        wall = time.perf_counter() - start
        durations = [row["duration"] for row in table]
        results = [{k: v for k, v in row.items() if k.startswith("result_")} for row in table]
        reference = reference or results
        rows.append(
            {
                "workers": workers,
                "points": points,
                "wall": wall,
                "rate": points / wall,
                "mean_point": statistics.fmean(durations),
                # Busy fraction of the worker slots: compute time over (wall time x slots).
                "efficiency": sum(durations) / (wall * max(workers, 1)),
                "identical": results == reference,
            }
        )
        print(f"workers={workers}: {points / wall:.3f} points/s", file=sys.stderr)
    return rows


def bench_store(points: int, directory: Path) -> dict:
    grid = ParameterGrid({"seed": list(range(points))})
    results = results_json({"value": 1.0, "profile": list(np.linspace(0.0, 1.0, 50))})
    with SweepStore(directory / "store.sqlite") as store:
        start = time.perf_counter()
        store.register(grid)
        register = time.perf_counter() - start
        start = time.perf_counter()
        for key in grid.point_keys:
            now = time.time()
            store.record(PointOutcome(key, "finished", results, None, now, now, 0.0, "bench"))
        record = time.perf_counter() - start
        start = time.perf_counter()
        table = store.table(grid)
        read = time.perf_counter() - start
    assert len(table) == points
    return {"points": points, "register": register, "record": record, "table": read}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--size", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--store-points", type=int, default=2000)
    parser.add_argument("--output", type=Path, default=RESULTS)
    arguments = parser.parse_args(argv)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as directory:
        throughput = bench_throughput(
            arguments.points, arguments.size, arguments.repeats, Path(directory)
        )
        store = bench_store(arguments.store_points, Path(directory))
    load_after = os.getloadavg()
    command = " ".join([".venv/bin/python", "benchmarks/bench_sweep.py", *(argv or sys.argv[1:])])
    lines = [
        "## Sweep throughput (issue 9, item 4)",
        "",
        f"Command: `{command}`",
        "",
        f"Machine: {platform.machine()}, {cpu_model()}, nproc {os.cpu_count()}, Python "
        f"{platform.python_version()}, numpy {np.__version__}. The machine is shared with other "
        f"jobs: load average {load_before[0]:.2f} before and {load_after[0]:.2f} after the "
        "runs, so the two-worker speed-up is a lower bound.",
        "",
        f"Point function: `{FUNCTION}` with size {arguments.size}, repeats {arguments.repeats} "
        f"(one BLAS thread), {arguments.points} points; wall time includes starting the worker "
        "processes and committing each result.",
        "",
        "| workers | points | wall (s) | points/s | mean point (s) | slot efficiency | same "
        "results as in-process |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in throughput:
        label = "0 (in-process)" if row["workers"] == 0 else str(row["workers"])
        lines.append(
            f"| {label} | {row['points']} | {row['wall']:.2f} | {row['rate']:.3f} | "
            f"{row['mean_point']:.3f} | {row['efficiency']:.2f} | "
            f"{'yes' if row['identical'] else 'NO'} |"
        )
    speedup = throughput[2]["rate"] / throughput[1]["rate"]
    stretch = throughput[2]["mean_point"] / throughput[1]["mean_point"]
    lines += [
        "",
        f"Speed-up of 2 workers over 1: {speedup:.2f} (ideal 2 on an idle 2-core machine). The "
        f"mean point time measured on the workers is {stretch:.2f} times longer with 2 workers "
        "than with 1; a ratio above 1 means the two workers did not each have a core to "
        "themselves (other jobs, or the coordinator), which lowers the speed-up by that factor.",
        "",
        "Coordinator cost (SQLite WAL, synchronous=FULL, one transaction per point):",
        "",
        "| points | register all (s) | record one (ms) | table of all (s) |",
        "|---|---|---|---|",
        f"| {store['points']} | {store['register']:.3f} | "
        f"{1e3 * store['record'] / store['points']:.3f} | {store['table']:.3f} |",
        "",
    ]
    arguments.output.parent.mkdir(parents=True, exist_ok=True)
    arguments.output.write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
