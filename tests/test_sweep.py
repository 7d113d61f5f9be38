"""The sweep engine: deterministic grids and keys, the resumable store, one executor code path.

Equality here is exact (``==`` on floats): a point's results travel as JSON written by ``repr``,
which round-trips every double, and the workers pin BLAS to one thread, so any difference at
all between two runs of the same point is a bug, not round-off.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from threadpoolctl import threadpool_limits

import sweep_helpers
from process_helpers import default_sigint
from sweep_helpers import SWEEP_GRID, call_counts
from toughcal.calibration.demo import demo_point
from toughcal.calibration.store import BOOKKEEPING_COLUMNS, canonical_json, results_json
from toughcal.calibration.sweep import (
    ParameterGrid,
    SweepError,
    SweepProgress,
    SweepStore,
    point_key,
    run_sweep,
)
from toughcal.validation import InputError

TESTS = Path(__file__).resolve().parent
DEMO = "toughcal.calibration.demo:demo_point"
#: Bound on how long the runner subprocesses may take for anything (a loaded 2-core machine
#: runs the whole 12-point sweep in ~3 s); hitting it means a hang, not slowness.
PROCESS_TIMEOUT = 60.0


def _without_bookkeeping(table: list[dict]) -> list[dict]:
    return [
        {name: value for name, value in row.items() if name not in BOOKKEEPING_COLUMNS}
        for row in table
    ]


# --------------------------------------------------------------------------------------------
# Grids and keys


def test_grid_order_is_sorted_names_then_values_as_given():
    grid = ParameterGrid({"zeta": [3, 1], "alpha": ["b", "a"], "mid": [True]})
    # scikit-learn's order: names sorted, Cartesian product with the last name fastest, each
    # value list in the order given (not sorted).
    assert list(grid) == [
        {"alpha": "b", "mid": True, "zeta": 3},
        {"alpha": "b", "mid": True, "zeta": 1},
        {"alpha": "a", "mid": True, "zeta": 3},
        {"alpha": "a", "mid": True, "zeta": 1},
    ]
    assert len(grid) == 4 and grid[-1] == {"alpha": "a", "mid": True, "zeta": 1}
    assert grid.names == ("alpha", "mid", "zeta")
    assert list(ParameterGrid({})) == [{}]  # an empty mapping is one empty point


def test_grids_concatenate_take_fixed_parameters_and_drop_duplicates():
    first = {"size": [1.0, 2.0]}
    second = {"size": [2.0, 4.0], "mesh": ["triangles"]}
    grid = ParameterGrid([first, second])
    assert list(grid) == [
        {"size": 1.0},
        {"size": 2.0},
        {"mesh": "triangles", "size": 2.0},
        {"mesh": "triangles", "size": 4.0},
    ]
    with_fixed = ParameterGrid(
        [{"size": [1.0, 2.0]}, {"size": [2.0, 3.0]}], fixed={"toughness": 1e6}
    )
    # The repeated point (size 2.0) is kept once, at its first position.
    assert list(with_fixed) == [{"size": s, "toughness": 1e6} for s in (1.0, 2.0, 3.0)]
    added = ParameterGrid({"size": [1.0, 2.0]}) + ParameterGrid({"size": [2.0, 3.0]})
    assert list(added) == [{"size": 1.0}, {"size": 2.0}, {"size": 3.0}]
    assert added.point_keys == tuple(point_key(point) for point in added)
    assert ParameterGrid(added) == added


def test_equal_values_give_equal_keys_and_distinct_types_do_not():
    key = point_key({"a": 0.30000000000000004, "b": "x"})
    assert point_key({"b": "x", "a": 0.1 + 0.2}) == key  # same double, other name order
    assert point_key({"a": np.float64(0.1 + 0.2), "b": np.str_("x")}) == key
    assert point_key({"z": -0.0}) == point_key({"z": 0.0})
    assert point_key({"n": np.int64(3)}) == point_key({"n": 3})
    assert len({point_key({"v": 1}), point_key({"v": 1.0}), point_key({"v": True})}) == 3
    assert point_key({"a": 0.1}) != point_key({"a": 0.1 + 1e-17 * 2})  # next double differs
    # The key is the documented function of the canonical JSON (sorted, compact, repr floats).
    assert canonical_json({"b": "x", "a": 0.1 + 0.2}) == '{"a":0.30000000000000004,"b":"x"}'
    expected = hashlib.sha256(b'{"a":0.30000000000000004,"b":"x"}').hexdigest()[:16]
    assert key == expected


def test_grid_order_and_keys_are_the_same_in_another_process():
    spec = {"b": [0.1 + 0.2, 1e-300, 2.5], "a": ["x", "y"], "c": [7]}
    here = [
        [point, key]
        for point, key in zip(ParameterGrid(spec), ParameterGrid(spec).point_keys, strict=True)
    ]
    code = (
        "import json, sys; from toughcal.calibration.sweep import ParameterGrid as G; "
        f"g = G({spec!r}); json.dump([[p, k] for p, k in zip(g, g.point_keys)], sys.stdout)"
    )
    keys = set()
    for hash_seed in ("1", "2"):  # str hashing differs between these processes
        environment = dict(os.environ, PYTHONHASHSEED=hash_seed)
        output = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env=environment,
            timeout=PROCESS_TIMEOUT,
        ).stdout
        there = json.loads(output)
        assert there == here
        keys.update(key for _, key in there)
    assert len(keys) == len(here) == 6


@pytest.mark.parametrize(
    ("spec", "fixed", "parameter"),
    [
        ({"a": [1.0, float("nan")]}, None, "a"),
        ({"a": [float("inf")]}, None, "a"),
        ({"a": [None]}, None, "a"),
        ({"a": [[1, 2]]}, None, "a"),
        ({"a": []}, None, "a"),
        ({"a": 3.0}, None, "a"),
        ({"a": "abc"}, None, "a"),
        ({"a": {1, 2}}, None, "a"),
        ({"a": np.zeros((2, 2))}, None, "a"),
        ({3: [1]}, None, "parameter name"),
        ({"": [1]}, None, "parameter name"),
        ({"a": [1]}, {"a": 2}, "fixed"),
        (ParameterGrid({"a": [1]}), {"a": 2}, "fixed"),
        ({"a": [1]}, {"b": float("nan")}, "b"),
        ("a=1", None, "grid"),
        ([{"a": [1]}, 5], None, "grid"),
    ],
)
def test_bad_grids_raise_input_error_naming_the_parameter(spec, fixed, parameter):
    with pytest.raises(InputError) as raised:
        ParameterGrid(spec, fixed=fixed)
    assert raised.value.parameter == parameter


def test_results_must_be_json_compatible_and_finite():
    converted = json.loads(
        results_json(
            {
                "x": np.float64(0.25),
                "n": np.int32(4),
                "profile": np.array([1.5, 2.5]),
                "flag": np.bool_(1),
                "note": None,
                "nested": {"k": [1, "a"]},
            }
        )
    )
    assert converted == {
        "x": 0.25,
        "n": 4,
        "profile": [1.5, 2.5],
        "flag": True,
        "note": None,
        "nested": {"k": [1, "a"]},
    }
    for bad, parameter in [
        ({"x": math.nan}, "results['x']"),
        ({"x": [1.0, -math.inf]}, "results['x'][1]"),
        ({"x": {"y": np.array([np.nan])}}, "results['x']['y'][0]"),
        ({"x": object()}, "results['x']"),
        ({1: 2.0}, "results name"),
        ([1.0], "results"),
    ]:
        with pytest.raises(InputError) as raised:
            results_json(bad)
        assert raised.value.parameter == parameter


# --------------------------------------------------------------------------------------------
# Local runs: 0 (in-process), 1 and 2 worker processes


@pytest.fixture(scope="module")
def local_tables(tmp_path_factory):
    """The test sweep run in-process, on 1 and on 2 worker processes: ``{workers: table}``."""
    directory = tmp_path_factory.mktemp("local")
    tables = {}
    for workers in (0, 1, 2):
        started = time.perf_counter()
        tables[workers] = run_sweep(
            SWEEP_GRID, DEMO, directory / f"w{workers}.sqlite", workers=workers, progress=False
        )
        tables[f"seconds {workers}"] = time.perf_counter() - started
    return tables


def test_one_and_two_workers_give_identical_tables(local_tables):
    one, two, inline = (_without_bookkeeping(local_tables[n]) for n in (1, 2, 0))
    assert one == two == inline  # exact: see the module docstring
    assert [row["key"] for row in one] == list(SWEEP_GRID.point_keys)
    with threadpool_limits(limits=1):
        direct = [demo_point(point) for point in SWEEP_GRID]
    for row, point, results in zip(one, SWEEP_GRID, direct, strict=True):
        assert row["status"] == "finished" and row["error"] is None
        assert {
            name[6:]: value for name, value in row.items() if name.startswith("param_")
        } == point
        assert {
            name[7:]: value for name, value in row.items() if name.startswith("result_")
        } == results
    # The two-worker run really used two processes, the one-worker run one (not this one).
    workers = {n: {row["worker"] for row in local_tables[n]} for n in (0, 1, 2)}
    assert len(workers[1]) == 1 and len(workers[2]) == 2
    assert workers[0] == {f"{os.uname().nodename}:{os.getpid()}"} != workers[1]


def _assert_points_ran_pinned(table: list[dict], processes: int) -> None:
    assert {row["status"] for row in table} == {"finished"}, table[0]["error"]
    for row in table:
        assert row["result_blas_threads"] and set(row["result_blas_threads"]) == {1}
        assert set(row["result_environment"].values()) == {"1"}
    assert len({row["result_pid"] for row in table}) == processes


def test_local_worker_processes_run_with_one_blas_thread(tmp_path, monkeypatch):
    # Without the pinning, OpenBLAS on this machine uses one thread per core, and demo_point's
    # results then differ in the last bits (checked by hand: 0.5000004623478183 against
    # ...184 for one point): the pinning is what the identical-tables test relies on.
    # The points wait until both workers have started one (a loaded machine can otherwise let
    # the first worker run all four while the second is still importing).
    (tmp_path / "rendezvous").mkdir()
    monkeypatch.setenv(sweep_helpers.RENDEZVOUS_VARIABLE, f"{tmp_path / 'rendezvous'}:2")
    grid = ParameterGrid({"seed": [0, 1, 2, 3]})
    table = run_sweep(
        grid, "sweep_helpers:thread_point", tmp_path / "threads.sqlite", workers=2, progress=False
    )
    _assert_points_ran_pinned(table, processes=2)


def test_resume_skips_finished_points(tmp_path):
    path = tmp_path / "resume.sqlite"
    half = ParameterGrid({"seed": [0, 1, 2]}, fixed={"size": 50})
    full = ParameterGrid({"seed": [0, 1, 2, 3, 4, 5]}, fixed={"size": 50})
    events: list[SweepProgress] = []
    run_sweep(half, DEMO, path, workers=0, progress=False)
    with SweepStore(path) as store:
        first = {record["key"]: record for record in store.records()}
        table = run_sweep(full, DEMO, store, workers=0, progress=False, callback=events.append)
        again = {record["key"]: record for record in store.records()}
    assert [row["status"] for row in table] == ["finished"] * 6
    for key, record in first.items():  # the first half was not recomputed: same attempt
        assert again[key] == record and record["attempts"] == 1
    # Start event with the 3 done points, then one event per newly computed point.
    assert [(event.done, event.key) for event in events] == [(3, None)] + [
        (4 + index, key) for index, key in enumerate(full.point_keys[3:])
    ]
    assert events[-1] == SweepProgress(
        6, 6, 0, full.point_keys[-1], "finished", events[-1].duration
    )


def test_failures_are_recorded_the_sweep_goes_on_and_retries_only_when_asked(tmp_path):
    path = tmp_path / "failures.sqlite"
    grid = ParameterGrid({"mode": ["ok", "raise", "nan", "infinite", "object"], "seed": [4]})
    function = "sweep_helpers:picky_point"
    table = {
        row["param_mode"]: row for row in run_sweep(grid, function, path, workers=0, progress=False)
    }
    assert table["ok"]["status"] == "finished" and table["ok"]["result_value"] == 2.0
    expected_errors = {
        "raise": "ValueError: picky_point refuses seed 4",
        "nan": "results['value'] = nan: must be JSON-compatible and finite",
        "infinite": "results['nested']['values'][1] = inf",
        "object": "results['value'] = <object object",
    }
    for mode, text in expected_errors.items():
        assert table[mode]["status"] == "failed" and table[mode]["result_value"] is None
        assert text in table[mode]["error"] and "Traceback" in table[mode]["error"]
    run_sweep(grid, function, path, workers=0, progress=False)  # failed points are skipped
    with SweepStore(path, readonly=True) as reader:
        attempts = {row["param_mode"]: row["attempts"] for row in reader.table()}
    assert attempts == dict.fromkeys(table, 1)
    retried = run_sweep(grid, function, path, workers=0, progress=False, retry_failed=True)
    assert {row["param_mode"]: row["attempts"] for row in retried} == {
        "ok": 1,
        "raise": 2,
        "nan": 2,
        "infinite": 2,
        "object": 2,
    }


def test_a_crashed_worker_fails_its_points_and_stops_the_sweep(tmp_path):
    path = tmp_path / "crash.sqlite"
    grid = ParameterGrid({"mode": ["ok", "crash", "ok2"], "seed": [1]})
    with pytest.raises(SweepError, match="worker process died"):
        run_sweep(grid, "sweep_helpers:picky_point", path, workers=1, progress=False)
    with SweepStore(path, readonly=True) as store:
        records = {record["parameters"]["mode"]: record for record in store.records(grid)}
    assert records["crash"]["status"] == "failed"
    assert "the worker process died" in records["crash"]["error"]
    assert records["ok"]["status"] == "finished"  # finished before the crash: kept


def test_bad_functions_stores_and_arguments_raise_input_error(tmp_path):
    grid = ParameterGrid({"seed": [0]})
    path = tmp_path / "store.sqlite"

    def local_function(parameters):
        return {}

    for function in (
        local_function,
        lambda parameters: {},
        "toughcal.nothing:here",
        "toughcal.calibration.demo",
        "toughcal.calibration.demo:missing",
        42,
    ):
        with pytest.raises(InputError) as raised:
            run_sweep(grid, function, path, workers=0, progress=False)
        assert raised.value.parameter == "function"
    for keyword in (
        {"workers": -1},
        {"workers": 1.5},
        {"workers": True},
        {"scheduler": "127.0.0.1:8786"},
    ):
        with pytest.raises(InputError):
            run_sweep(grid, DEMO, path, progress=False, **keyword)
    run_sweep(grid, DEMO, path, workers=0, progress=False)
    with pytest.raises(InputError, match="the function this store's points"):
        run_sweep(grid, "sweep_helpers:counted_point", path, workers=0, progress=False)
    foreign = tmp_path / "notes.txt"
    foreign.write_text("not a database, just text that is long enough to have a header" * 4)
    with pytest.raises(InputError, match="must be a toughcal sweep store"):
        SweepStore(foreign)
    with pytest.raises(InputError, match="must be an existing sweep store"):
        SweepStore(tmp_path / "missing.sqlite", readonly=True)
    with SweepStore(path, readonly=True) as reader, pytest.raises(InputError, match="read-only"):
        reader.register(grid)


def test_a_second_coordinator_on_the_same_store_is_refused(tmp_path):
    path = tmp_path / "busy.sqlite"
    with SweepStore(path) as holder, holder.coordinator():
        with pytest.raises(InputError, match="another running sweep") as raised:
            run_sweep({"seed": [0]}, DEMO, path, workers=0, progress=False)
        assert f"pid {os.getpid()}" in str(raised.value)
    assert (
        run_sweep({"seed": [0]}, DEMO, path, workers=0, progress=False)[0]["status"] == "finished"
    )  # the lock is released with its holder


def test_exports_round_trip_and_are_atomic(tmp_path, monkeypatch):
    path = tmp_path / "export.sqlite"
    grid = ParameterGrid({"mode": ["ok", "raise"], "seed": [3]})
    run_sweep(grid, "sweep_helpers:picky_point", path, workers=0, progress=False)
    store = SweepStore(path)
    table = store.table(grid)
    parquet = store.to_parquet(tmp_path / "out" / "table.parquet", grid)
    assert pq.read_table(parquet).to_pylist() == table
    assert (
        json.loads(pq.read_schema(parquet).metadata[b"toughcal"])["function"]
        == "sweep_helpers:picky_point"
    )
    csv_path = store.to_csv(tmp_path / "table.csv", grid, bookkeeping=False)
    with open(csv_path, newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert [row["key"] for row in rows] == list(grid.point_keys)
    assert rows[0]["result_value"] == repr(1.5) and rows[1]["result_value"] == ""
    assert list(rows[0]) == list(_without_bookkeeping(table)[0])
    # A failing write leaves the previous file intact and no temporary file behind.
    before = parquet.read_bytes()

    def broken_write(table, where, **options):
        Path(where).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(pq, "write_table", broken_write)
    with pytest.raises(OSError, match="disk full"):
        store.to_parquet(parquet, grid)
    assert parquet.read_bytes() == before
    assert sorted(p.name for p in parquet.parent.iterdir()) == ["table.parquet"]
    store.close()


# --------------------------------------------------------------------------------------------
# Real processes: SIGKILL, SIGINT, SIGTERM


def _start_runner(store: Path, call_log: Path) -> subprocess.Popen:
    environment = dict(os.environ, **{sweep_helpers.CALL_LOG_VARIABLE: str(call_log)})
    environment["PYTHONPATH"] = os.pathsep.join(
        filter(None, [str(TESTS), os.environ.get("PYTHONPATH")])
    )
    return subprocess.Popen(
        [sys.executable, str(TESTS / "sweep_helpers.py"), str(store), "--workers", "2"],
        env=environment,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )


def _wait_for_finished(store: Path, runner: subprocess.Popen, count: int) -> None:
    deadline = time.monotonic() + PROCESS_TIMEOUT
    while time.monotonic() < deadline:
        assert runner.poll() is None, f"runner ended early: {runner.communicate()}"
        try:
            with SweepStore(store, readonly=True) as reader:
                if reader.counts()["finished"] >= count:
                    return
        except InputError:  # not created yet
            pass
        time.sleep(0.02)
    pytest.fail(f"fewer than {count} finished points after {PROCESS_TIMEOUT:g} s")


def _live_processes_in_group(group: int) -> list[int]:
    """Pids of the processes of a process group that are not dead (zombies count as dead)."""
    alive = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        state, _parent, process_group = stat[stat.rindex(")") + 2 :].split()[:3]
        if int(process_group) == group and state not in "ZX":
            alive.append(int(entry))
    return alive


def _command_line(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return "?"


def _wait_until_group_gone(group: int) -> None:
    deadline = time.monotonic() + 10.0  # the orphan watchdog acts within 0.5 s
    while live := _live_processes_in_group(group):
        assert time.monotonic() < deadline, f"left running: {[_command_line(p) for p in live]}"
        time.sleep(0.05)


def _finished_records(store: Path) -> dict[str, dict]:
    with SweepStore(store, readonly=True) as reader:
        return {
            record["key"]: record for record in reader.records() if record["status"] == "finished"
        }


def _resume_and_check(store: Path, call_log: Path, before: dict[str, dict], reference):
    """Re-run to completion; nothing finished before is lost or recomputed; same table."""
    assert 2 <= len(before) < len(SWEEP_GRID), "the signal must land in the middle of the sweep"
    table = run_sweep(SWEEP_GRID, "sweep_helpers:counted_point", store, workers=2, progress=False)
    after = _finished_records(store)
    for key, record in before.items():
        assert after[key] == record  # same attempt: same started/finished stamps, worker, bits
    calls = call_counts(call_log)
    assert {key: calls[key] for key in before} == dict.fromkeys(before, 1)
    assert all(record["attempts"] == 1 for record in after.values())
    assert _without_bookkeeping(table) == _without_bookkeeping(reference)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc to watch processes")
def test_sigkill_of_the_runner_loses_and_recomputes_no_finished_point(
    tmp_path, local_tables, monkeypatch
):
    store, call_log = tmp_path / "killed.sqlite", tmp_path / "calls.log"
    monkeypatch.setenv(sweep_helpers.CALL_LOG_VARIABLE, str(call_log))
    runner = _start_runner(store, call_log)
    try:
        _wait_for_finished(store, runner, 2)
        os.killpg(runner.pid, signal.SIGKILL)  # the runner and its workers
        runner.wait(timeout=PROCESS_TIMEOUT)
        _wait_until_group_gone(runner.pid)
    finally:
        if runner.poll() is None:
            os.killpg(runner.pid, signal.SIGKILL)
        runner.communicate()
    assert runner.returncode == -signal.SIGKILL
    _resume_and_check(store, call_log, _finished_records(store), local_tables[1])


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc to watch processes")
def test_sigkill_of_the_runner_alone_leaves_no_orphan_workers(tmp_path):
    store, call_log = tmp_path / "orphans.sqlite", tmp_path / "calls.log"
    runner = _start_runner(store, call_log)
    try:
        _wait_for_finished(store, runner, 1)
        os.kill(runner.pid, signal.SIGKILL)  # only the coordinator, as an OOM killer would
        runner.wait(timeout=PROCESS_TIMEOUT)
        _wait_until_group_gone(runner.pid)  # the workers notice and exit
    finally:
        if _live_processes_in_group(runner.pid):
            os.killpg(runner.pid, signal.SIGKILL)
        runner.communicate()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc to watch processes")
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_stop_cleanly_and_keep_finished_points(
    tmp_path, local_tables, monkeypatch, signal_name
):
    store, call_log = tmp_path / "interrupted.sqlite", tmp_path / "calls.log"
    monkeypatch.setenv(sweep_helpers.CALL_LOG_VARIABLE, str(call_log))
    runner = _start_runner(store, call_log)
    number = getattr(signal, signal_name)
    try:
        _wait_for_finished(store, runner, 2)
        os.killpg(runner.pid, number)  # to the whole group, as a terminal or a batch system
        _, stderr = runner.communicate(timeout=PROCESS_TIMEOUT)
        _wait_until_group_gone(runner.pid)  # the runner killed its workers before exiting
    finally:
        if runner.poll() is None:
            os.killpg(runner.pid, signal.SIGKILL)
            runner.communicate()
    assert runner.returncode == 128 + number, stderr
    assert f"interrupted by {signal_name}" in stderr and str(store) in stderr
    assert "Traceback" not in stderr
    with SweepStore(store, readonly=True) as reader:  # intact and loadable
        counts = reader.counts()
        assert len(reader.table(SWEEP_GRID)) == len(SWEEP_GRID)
    assert counts["failed"] == 0 and counts["pending"] > 0
    _resume_and_check(store, call_log, _finished_records(store), local_tables[1])


# --------------------------------------------------------------------------------------------
# dask.distributed


def test_a_real_dask_cluster_gives_the_local_table(tmp_path, dask_scheduler_address, local_tables):
    table = run_sweep(
        SWEEP_GRID, DEMO, tmp_path / "dask.sqlite", scheduler=dask_scheduler_address, progress=False
    )
    assert _without_bookkeeping(table) == _without_bookkeeping(local_tables[1])
    # Both workers took part, and neither is this process.
    assert len({row["worker"] for row in table}) == 2
    assert f"{os.uname().nodename}:{os.getpid()}" not in {row["worker"] for row in table}


def test_dask_workers_run_with_one_blas_thread(tmp_path, dask_scheduler_address):
    # The fixture's workers start without any pinning variable: the task wrapper pins.
    grid = ParameterGrid({"seed": [0, 1, 2, 3]})
    table = run_sweep(
        grid,
        "sweep_helpers:thread_point",
        tmp_path / "threads.sqlite",
        scheduler=dask_scheduler_address,
        progress=False,
    )
    _assert_points_ran_pinned(table, processes=2)


def test_an_unreachable_scheduler_is_an_input_error(tmp_path, monkeypatch):
    import toughcal.calibration.sweep as sweep

    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(InputError, match="running dask scheduler") as raised:
        run_sweep(
            SWEEP_GRID,
            DEMO,
            tmp_path / "none.sqlite",
            scheduler="tcp://127.0.0.1:9",
            progress=False,
        )
    assert raised.value.parameter == "scheduler"
