"""Benchmark of the toughness-dominated growth model (issue 4 targets).

- square grid, d = 1 m, to R = 40 d (about 5 000 broken cells): target < 20 s, aim 4 s;
- 20 000 triangles, to R = 30 d: target < 2 minutes.

Each run happens in a fresh subprocess so that its peak memory (ru_maxrss) is its own.
Writes benchmarks/results/growth.md. Run: .venv/bin/python benchmarks/bench_growth.py
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUN = r"""
import json, math, resource, sys, time
import numpy as np
from toughcal.mesh.factory import MeshSpec, build_mesh
from toughcal.elasticity import make_operator
from toughcal.growth.response import DirectResponse
from toughcal.growth.toughness import ToughnessGrowthSettings, grow_toughness_dominated
kind, domain, radius = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
started = time.perf_counter()
mesh = build_mesh(MeshSpec(kind=kind, element_size=1.0, domain_size=domain))
operator = make_operator(mesh, 5e9)
built = time.perf_counter()
d = mesh.element_size
strength = np.full(mesh.n_cells, 0.94e6 / math.sqrt(d))
response = DirectResponse(operator, capacity=int(1.2 * math.pi * radius**2))
history = grow_toughness_dominated(mesh, response, strength,
    ToughnessGrowthSettings(injection_rate=0.01, final_radius=radius * d))
done = time.perf_counter()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
broken = int((history.break_event >= 0).sum())
print(json.dumps({"kind": kind, "cells": mesh.n_cells, "broken": broken,
    "events": history.n_events, "setup_s": built - started, "growth_s": done - built,
    "total_s": done - started, "peak_rss_mib": peak, "status": history.status}))
"""

CASES = (
    ("square", 2.3 * 40, 40.0, "square grid to R = 40 d", 20.0),
    ("triangles", math.sqrt(20_000), 30.0, "20 000 triangles to R = 30 d", 120.0),
)


def main() -> int:
    rows = []
    for kind, domain, radius, label, target in CASES:
        output = (
            subprocess.run(
                [sys.executable, "-c", RUN, kind, str(domain), str(radius)],
                capture_output=True,
                text=True,
                check=True,
                env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
            )
            .stdout.strip()
            .splitlines()[-1]
        )
        row = json.loads(output)
        row.update(label=label, target=target)
        rows.append(row)
        print(row, flush=True)
    import numpy

    lines = [
        "## Growth model (toughness-dominated, exact event-driven, incremental direct factor)",
        "",
        "Command: `.venv/bin/python benchmarks/bench_growth.py`",
        f"Machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, numpy {numpy.__version__}; one BLAS thread.",
        "",
        "| run | cells | broken | events | set-up (s) | growth (s) | total (s) | target (s) "
        "| peak RSS (MiB) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['label']} | {row['cells']} | {row['broken']} | {row['events']} | "
            f"{row['setup_s']:.2f} | {row['growth_s']:.2f} | {row['total_s']:.2f} | "
            f"< {row['target']:g} | {row['peak_rss_mib']:.0f} |"
        )
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "growth.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
