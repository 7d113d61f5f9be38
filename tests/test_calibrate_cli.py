"""``toughcal calibrate`` end to end: outputs, interruption by SIGKILL, resumption."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from toughcal.calibration.store import SweepStore
from toughcal.cli import main
from toughcal.validation import InputError

TINY = ["--quick", "--final-radius-cells", "12", "--quiet"]


def _calibrate(tmp: Path, *extra: str) -> list[str]:
    return ["calibrate", *TINY, "--store", str(tmp / "store.sqlite"), "--output", str(tmp), *extra]


def test_calibrate_writes_relation_tables_and_figures(tmp_path, capsys):
    assert main(_calibrate(tmp_path, "--workers", "0")) == 0
    relation = json.loads((tmp_path / "relation.json").read_text())
    assert set(relation["families"]) == {"square", "triangles", "corrected"}
    assert relation["provenance"]["verification"]["square"]
    for name in ("verification.md", "verification.json", "strength_factor.png", "radius_error.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert "square" in capsys.readouterr().out


def _wait_for_group_exit(group: int, timeout: float = 30.0) -> None:
    """The runner's worker may outlive it by a moment while the kernel tears it down; it holds
    the store's lock until then, so wait for the whole process group to be gone."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"process group {group} still alive {timeout} s after SIGKILL")


def test_killed_calibration_resumes_without_losing_or_recomputing(tmp_path):
    """SIGKILL the runner (and its workers) once the store holds finished points; the re-run
    recomputes none of them (one attempt each) and ends with the same relation and table as an
    uninterrupted run (bit-identical: BLAS pinned to one thread, deterministic grids)."""
    killed = tmp_path / "killed"
    killed.mkdir()
    command = [sys.executable, "-m", "toughcal", *_calibrate(killed, "--workers", "1")]
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    store_path = killed / "store.sqlite"
    deadline = time.monotonic() + 240
    finished_before: dict[str, str] = {}
    try:
        while time.monotonic() < deadline and process.poll() is None:
            if store_path.exists():
                try:
                    with SweepStore(store_path, readonly=True) as store:
                        records = store.records()
                except InputError:  # the file exists but its tables are not created yet
                    records = []
                finished_before = {
                    r["key"]: r["finished"] for r in records if r["status"] == "finished"
                }
                if len(finished_before) >= 2:
                    break
            time.sleep(0.2)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
        _wait_for_group_exit(process.pid)
    if len(finished_before) < 2:
        pytest.fail("the sweep finished or stalled before two points were in the store")
    assert main(_calibrate(killed, "--workers", "1")) == 0
    with SweepStore(store_path, readonly=True) as store:
        after = {r["key"]: r for r in store.records()}
    for key, finished in finished_before.items():
        assert after[key]["finished"] == finished  # not recomputed
        assert after[key]["attempts"] == 1
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    assert main(_calibrate(fresh, "--workers", "1")) == 0
    for name in ("verification.json",):
        assert (killed / name).read_text() == (fresh / name).read_text()
    first = json.loads((killed / "relation.json").read_text())
    second = json.loads((fresh / "relation.json").read_text())
    assert first["families"] == second["families"]


def test_failed_points_give_no_relation_until_retried(tmp_path, monkeypatch, capsys):
    """Issue 18 item 1: points that fail (here every triangles run raises, as a dead worker's
    points are marked failed) must not leave a relation fitted from the other families. The
    run exits 1 naming the points and writes nothing; the same command again still refuses
    (failed points are not silently skipped); --retry-failed runs them and completes."""
    from toughcal.calibration import points

    real = points.growth_point
    planted = {"active": True}

    def failing(parameters):
        if planted["active"] and parameters.get("mesh") == "triangles":
            raise MemoryError("worker ran out of memory (planted)")
        return real(parameters)

    monkeypatch.setattr(points, "growth_point", failing)
    output = tmp_path / "out"
    store = str(tmp_path / "store.sqlite")
    arguments = ["calibrate", *TINY, "--store", store, "--output", str(output), "--workers", "0"]
    assert main(arguments) == 1
    error = capsys.readouterr().err
    assert "did not finish" in error and "mesh=triangles" in error and "--retry-failed" in error
    assert not output.exists()  # nothing written, not even the folder
    assert main(arguments) == 1  # the failed points are not skipped into a partial relation
    assert not (output / "relation.json").exists()
    planted["active"] = False  # the machine has memory again
    assert main([*arguments, "--retry-failed"]) == 0
    relation = json.loads((output / "relation.json").read_text())
    assert set(relation["families"]) == {"square", "triangles", "corrected"}
