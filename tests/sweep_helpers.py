"""Point functions and a runner script for tests/test_sweep.py (not collected by pytest).

Importable as ``sweep_helpers`` in the test process, in the spawned worker processes it starts
(they inherit its ``sys.path``) and in the runner subprocesses (``PYTHONPATH`` set by the test).

Run as a script, it is the sweep runner the kill and interrupt tests signal::

    python tests/sweep_helpers.py STORE [--workers N]

exit 0 when the sweep completed, 128 + signal number when a signal interrupted it.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from toughcal.calibration.demo import demo_point
from toughcal.calibration.sweep import ParameterGrid, SweepInterrupted, point_key, run_sweep

#: The sweep of the process tests: 12 points of ~0.1-0.3 s each (size 300, 6 draws).
SWEEP_GRID = ParameterGrid(
    {"seed": list(range(6)), "shift": [0.5, 2.0]},
    fixed={"size": 300, "repeats": 6, "label": "sweep test"},
)
#: Environment variable naming a file to which counted_point appends one line per call.
CALL_LOG_VARIABLE = "TOUGHCAL_TEST_CALL_LOG"


def counted_point(parameters: dict) -> dict:
    """demo_point, after appending ``{"key", "pid"}`` to the call log (one atomic write)."""
    log = os.environ.get(CALL_LOG_VARIABLE)
    if log:
        line = json.dumps({"key": point_key(parameters), "pid": os.getpid()}) + "\n"
        descriptor = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(descriptor, line.encode())
        finally:
            os.close(descriptor)
    return demo_point(parameters)


def call_counts(log_path) -> dict[str, int]:
    """``{key: number of calls}`` from a call log."""
    counts: dict[str, int] = {}
    if os.path.exists(log_path):
        with open(log_path) as stream:
            for line in stream:
                key = json.loads(line)["key"]
                counts[key] = counts.get(key, 0) + 1
    return counts


def picky_point(parameters: dict) -> dict:
    """Misbehaves on request: ``mode`` is ok, raise, nan, infinite, object or crash."""
    mode = parameters["mode"]
    if mode == "raise":
        raise ValueError(f"picky_point refuses seed {parameters['seed']}")
    if mode == "nan":
        return {"value": float("nan")}
    if mode == "infinite":
        return {"nested": {"values": [1.0, float("inf")]}}
    if mode == "object":
        return {"value": object()}
    if mode == "crash":
        os._exit(3)  # a segfault or an out-of-memory kill, as the pool sees it
    return {"value": 0.5 * parameters["seed"]}


#: With this set to "DIRECTORY:COUNT", thread_point waits (up to a minute) until COUNT distinct
#: processes have each started a point: a worker that starts first cannot run every point
#: while the other is still importing.
RENDEZVOUS_VARIABLE = "TOUGHCAL_TEST_RENDEZVOUS"


def _rendezvous() -> None:
    setting = os.environ.get(RENDEZVOUS_VARIABLE)
    if not setting:
        return
    directory, count = setting.rsplit(":", 1)
    Path(directory, str(os.getpid())).touch()
    deadline = time.monotonic() + 60.0
    while len(os.listdir(directory)) < int(count) and time.monotonic() < deadline:
        time.sleep(0.01)


def thread_point(parameters: dict) -> dict:
    """How many threads the BLAS libraries loaded here would use, and the pinning variables."""
    import numpy  # noqa: F401 - load BLAS if the worker has not yet
    from threadpoolctl import threadpool_info

    from toughcal.calibration.sweep import THREAD_LIMIT_VARIABLES

    _rendezvous()
    return {
        "blas_threads": [pool["num_threads"] for pool in threadpool_info()],
        "environment": {name: os.environ.get(name) for name in THREAD_LIMIT_VARIABLES},
        "pid": os.getpid(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("store")
    parser.add_argument("--workers", type=int, default=2)
    arguments = parser.parse_args(argv)
    try:
        run_sweep(
            SWEEP_GRID,
            "sweep_helpers:counted_point",
            arguments.store,
            workers=arguments.workers,
            progress=False,
        )
    except SweepInterrupted as interruption:
        print(f"runner: {interruption}", file=sys.stderr)
        return 128 + getattr(signal, interruption.signal_name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
