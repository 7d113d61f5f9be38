"""Run every benchmark and assemble BENCHMARKS.md from benchmarks/results/*.md.

Run: .venv/bin/python benchmarks/run_all.py [--only TOPIC ...] [--skip TOPIC ...] [--assemble-only]
(``make bench`` runs it without options). Each ``benchmarks/bench_<topic>.py`` runs in its own
process with one BLAS thread and writes ``benchmarks/results/<topic>.md``; BENCHMARKS.md at the
repository root is then the machine description followed by every results file, in the order
of the scripts. A benchmark that fails is reported in BENCHMARKS.md (its previous results file,
if any, is still included, marked as such). The full set takes a few hours on the shared 2-core
machine, most of it ``bench_scale.py`` (the 10^6-cell run).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"


def topics() -> list[str]:
    return sorted(path.stem.removeprefix("bench_") for path in HERE.glob("bench_*.py"))


def machine() -> list[str]:
    import numpy
    import scipy

    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = ""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                memory = f", {int(line.split()[1]) / 2**20:.0f} GiB memory"
    except OSError:
        pass
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return [
        f"- Machine: {platform.machine()}, {model}, nproc {os.cpu_count()}{memory}; "
        f"{platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numpy {numpy.__version__}, scipy "
        f"{scipy.__version__}",
        f"- Assembled {datetime.datetime.now().isoformat(timespec='minutes')} at commit "
        f"{commit or 'unknown'}; load average now {os.getloadavg()[0]:.1f} (the machine may be "
        "shared: see each section)",
    ]


def assemble(outcomes: dict[str, str]) -> Path:
    lines = [
        "# Benchmarks",
        "",
        "Produced by `.venv/bin/python benchmarks/run_all.py` (each section names the command "
        "that produced it).",
        "",
        *machine(),
        "",
    ]
    seen = set()
    for topic in topics():
        path = RESULTS / f"{topic}.md"
        outcome = outcomes.get(topic)
        if outcome and outcome != "ok":
            lines += [
                f"> `bench_{topic}.py` {outcome} in this run"
                + ("; the section below is from an earlier run." if path.exists() else "."),
                "",
            ]
        if path.exists():
            lines += [path.read_text().rstrip(), ""]
            seen.add(path.name)
    for path in sorted(RESULTS.glob("*.md")):
        if path.name not in seen:
            lines += [path.read_text().rstrip(), ""]
    target = ROOT / "BENCHMARKS.md"
    target.write_text("\n".join(lines))
    return target


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", default=None, metavar="TOPIC")
    parser.add_argument("--skip", nargs="+", default=(), metavar="TOPIC")
    parser.add_argument(
        "--assemble-only",
        action="store_true",
        help="only assemble BENCHMARKS.md from the existing results",
    )
    args = parser.parse_args()
    outcomes: dict[str, str] = {}
    if not args.assemble_only:
        environment = {
            **os.environ,
            "OPENBLAS_NUM_THREADS": "1",
            "OMP_NUM_THREADS": "1",
            "MKL_NUM_THREADS": "1",
        }
        for topic in topics():
            if (args.only and topic not in args.only) or topic in args.skip:
                continue
            print(f"[run_all] bench_{topic}.py ...", flush=True)
            started = time.perf_counter()
            process = subprocess.run(
                [sys.executable, str(HERE / f"bench_{topic}.py")], cwd=ROOT, env=environment
            )
            elapsed = time.perf_counter() - started
            outcomes[topic] = (
                "ok" if process.returncode == 0 else (f"failed (exit {process.returncode})")
            )
            print(f"[run_all] bench_{topic}.py {outcomes[topic]} in {elapsed:.0f} s", flush=True)
    print(f"[run_all] wrote {assemble(outcomes)}")
    return 0 if all(value == "ok" for value in outcomes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
