"""Reliability: interruption of real processes, determinism, solver health, no NaN in results.

Interruption tests start ``python -m toughcal ...`` and send it SIGINT, SIGTERM or SIGKILL
(children of a background shell ignore SIGINT unless restored: ``default_sigint``). Everything a
run finished must be on disk, complete and loadable (atomic writes: temporary file + rename).
Determinism tests compare whole GrowthHistory objects bit for bit. Solver-health tests force
non-convergence and check that a SolverError with the residual comes out, never an answer.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from process_helpers import default_sigint
from reliability_helpers import history_digest
from toughcal.cli import main
from toughcal.growth.history import GrowthHistory
from toughcal.validation import InputError, SolverError

#: A grow run long enough to be interrupted (~20 000 cells, R = 60 d, about a minute).
LONG_GROW = ["grow", "--case", "toughness", "--element-size", "0.7", "--quiet"]
#: Bound on waiting for a process to reach a state; hitting it means a hang, not slowness.
PROCESS_TIMEOUT = 120.0


def _start(arguments: list[str], **options) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "toughcal", *arguments],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
        **options,
    )


def _load_when_ready(
    path: Path, process: subprocess.Popen, minimum_events: int = 1, newer_than: float = 0.0
) -> GrowthHistory:
    """Wait for a checkpoint at ``path`` with at least ``minimum_events`` events, written after
    ``newer_than`` (mtime); every file seen on the way must load."""
    deadline = time.monotonic() + PROCESS_TIMEOUT
    while time.monotonic() < deadline:
        assert process.poll() is None, f"the run ended early: {process.stderr.read()}"
        if path.exists() and path.stat().st_mtime > newer_than:
            history = GrowthHistory.load(path)  # an atomic checkpoint always loads
            if history.n_events >= minimum_events:
                return history
        time.sleep(0.02)
    pytest.fail(f"no checkpoint with {minimum_events} events at {path} in {PROCESS_TIMEOUT} s")


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.kill()
    process.communicate(timeout=PROCESS_TIMEOUT)


def _assert_consistent(history: GrowthHistory) -> None:
    """A partial history is a prefix of a run: ordered events and the cells they broke."""
    assert np.all(np.diff(history.event_time) >= 0)
    assert np.all(np.diff(history.event_broken_count) > 0)
    counts = np.bincount(
        history.break_event[history.break_event >= 0], minlength=history.n_events + 1
    )
    np.testing.assert_array_equal(np.cumsum(counts), history.event_broken_count)
    assert history.non_finite_field() is None


def _wait_for_group_exit(group: int) -> None:
    """A worker may outlive its coordinator by a moment while the kernel tears it down (and
    hold the store's lock until then): wait until the whole process group is gone."""
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"process group {group} still alive 30 s after the signal")


def _no_temporary_files(directory: Path) -> None:
    assert not [p.name for p in directory.iterdir() if p.name.startswith(".")]


# --------------------------------------------------------------------------------------------
# toughcal grow: checkpoints, SIGKILL, SIGINT, SIGTERM


def test_killed_grow_leaves_its_last_checkpoint_and_a_rerun_starts_afresh(tmp_path):
    """`grow --output DIR` checkpoints DIR/history.npz (status running) every interval; SIGKILL
    leaves the last one complete and loadable with every event it had; running the command
    again starts from the beginning and replaces it (documented: grow does not resume)."""
    output = tmp_path / "run"
    process = _start([*LONG_GROW, "--output", str(output), "--checkpoint-interval", "0.3"])
    try:
        first = _load_when_ready(output / "history.npz", process)
        stamp = (output / "history.npz").stat().st_mtime
        later = _load_when_ready(output / "history.npz", process, first.n_events + 1, stamp)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=PROCESS_TIMEOUT)
    finally:
        _stop(process)
    assert process.returncode == -signal.SIGKILL
    kept = GrowthHistory.load(output / "history.npz")
    assert kept.status == "running" and kept.n_events >= later.n_events > first.n_events
    _assert_consistent(kept)
    # The checkpoint is a prefix of the same run: its first events are those seen earlier.
    np.testing.assert_array_equal(kept.event_time[: first.n_events + 1], first.event_time)
    assert not (output / "summary.json").exists()  # only finished runs get a summary
    code = main(
        [
            "grow",
            "--case",
            "toughness",
            "--element-size",
            "4",
            "--time",
            "300",
            "--output",
            str(output),
            "--quiet",
            "--json",
        ]
    )
    assert code == 0
    rerun = GrowthHistory.load(output / "history.npz")
    assert rerun.status == "final_time" and rerun.element_size == 4.0


def test_sigkill_at_any_moment_never_leaves_a_broken_history(tmp_path):
    """Checkpoints every 0.02 s (the process is writing most of the time) and SIGKILL at
    several moments: the history file is always absent or complete, never half written."""
    output = tmp_path / "run"
    kills = 0
    for delay in (0.0, 0.11, 0.23, 0.37):
        process = _start([*LONG_GROW, "--output", str(output), "--checkpoint-interval", "0.02"])
        try:
            stamp = (output / "history.npz").stat().st_mtime if output.exists() else 0.0
            _load_when_ready(output / "history.npz", process, 1, stamp)
            time.sleep(delay)
            process.send_signal(signal.SIGKILL)
            process.wait(timeout=PROCESS_TIMEOUT)
        finally:
            _stop(process)
        kills += 1
        _assert_consistent(GrowthHistory.load(output / "history.npz"))
    assert kills == 4


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_interrupted_grow_writes_complete_outputs(tmp_path, signal_name):
    """SIGINT (Ctrl-C) or SIGTERM (a batch system's cancel) after a checkpoint: exit 128 + n,
    and history.npz (status interrupted, at least the checkpoint's events), summary.json and
    figure.png are complete; no temporary file is left behind."""
    number = getattr(signal, signal_name)
    output = tmp_path / "run"
    process = _start([*LONG_GROW, "--output", str(output), "--checkpoint-interval", "0.3"])
    try:
        checkpoint = _load_when_ready(output / "history.npz", process)
        process.send_signal(number)
        _, error = process.communicate(timeout=PROCESS_TIMEOUT)
    finally:
        _stop(process)
    assert process.returncode == 128 + number, error
    assert "Traceback" not in error and str(output / "history.npz") in error
    history = GrowthHistory.load(output / "history.npz")
    assert history.status == "interrupted" and history.n_events >= checkpoint.n_events
    _assert_consistent(history)
    summary = json.loads((output / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["broken_elements"] == int(np.count_nonzero(history.break_event >= 0))
    figure = (output / "figure.png").read_bytes()
    assert figure.startswith(b"\x89PNG\r\n\x1a\n") and figure.endswith(b"IEND\xaeB`\x82")
    _no_temporary_files(output)


def test_sigterm_to_a_fluid_driven_grow_writes_its_history(tmp_path):
    """`grow --fluid` shares the ending of `grow`: SIGTERM after a checkpoint stops the run
    between time steps, exit 143, and the history so far (status interrupted, every step's mass
    balance within the 1e-6 the model checks) and summary.json are written."""
    from toughcal.growth.history import HydraulicHistory

    output = tmp_path / "fluid"
    process = _start(
        [
            "grow",
            "--fluid",
            "--case",
            "viscosity",
            "--element-size",
            "2",
            "--output",
            str(output),
            "--checkpoint-interval",
            "0.3",
            "--quiet",
        ]
    )
    try:
        deadline = time.monotonic() + PROCESS_TIMEOUT
        while not (output / "history.npz").exists():
            assert process.poll() is None, f"the run ended early: {process.stderr.read()}"
            assert time.monotonic() < deadline, "no checkpoint"
            time.sleep(0.02)
        checkpoint = HydraulicHistory.load(output / "history.npz")
        process.send_signal(signal.SIGTERM)
        _, error = process.communicate(timeout=PROCESS_TIMEOUT)
    finally:
        _stop(process)
    assert process.returncode == 128 + signal.SIGTERM, error
    assert "Traceback" not in error and str(output / "history.npz") in error
    history = HydraulicHistory.load(output / "history.npz")
    assert history.status == "interrupted" and history.n_steps >= checkpoint.n_steps
    assert np.max(np.abs(history.mass_balance_error())) < 1e-6
    assert json.loads((output / "summary.json").read_text())["status"] == "interrupted"
    _no_temporary_files(output)


def test_checkpoint_interval_is_checked(capsys):
    assert main(["grow", "--case", "toughness", "--checkpoint-interval", "0"]) == 2
    assert "checkpoint_interval = 0.0" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# toughcal calibrate: SIGINT and SIGTERM (SIGKILL: tests/test_calibrate_cli.py)

CALIBRATE = ["calibrate", "--quick", "--final-radius-cells", "12", "--quiet", "--workers", "1"]


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_interrupted_calibration_keeps_finished_points_and_resumes(tmp_path, signal_name):
    """SIGINT or SIGTERM to the calibrate process group in the middle of the fit sweep: exit
    128 + n naming the store, finished points intact; the re-run recomputes none of them and
    writes the relation."""
    from toughcal.calibration.store import SweepStore

    number = getattr(signal, signal_name)
    store = tmp_path / "store.sqlite"
    arguments = [*CALIBRATE, "--store", str(store), "--output", str(tmp_path)]
    process = _start(arguments, start_new_session=True)
    finished: dict[str, str] = {}
    try:
        deadline = time.monotonic() + PROCESS_TIMEOUT
        while len(finished) < 2:
            assert process.poll() is None and time.monotonic() < deadline, "no two points"
            if store.exists():
                try:
                    with SweepStore(store, readonly=True) as reader:
                        finished = {
                            r["key"]: r["finished"]
                            for r in reader.records()
                            if r["status"] == "finished"
                        }
                except InputError:  # the store is being created
                    pass
            time.sleep(0.1)
        os.killpg(process.pid, number)
        _, error = process.communicate(timeout=PROCESS_TIMEOUT)
        _wait_for_group_exit(process.pid)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 128 + number, error
    assert f"interrupted by {signal_name}" in error and "Traceback" not in error
    assert main([*arguments]) == 0
    with SweepStore(store, readonly=True) as reader:
        after = {r["key"]: r for r in reader.records()}
    for key, stamp in finished.items():
        assert after[key]["finished"] == stamp and after[key]["attempts"] == 1
    assert json.loads((tmp_path / "relation.json").read_text())["families"]


# --------------------------------------------------------------------------------------------
# toughcal study


def test_interrupted_and_killed_study_resume_from_finished_pieces(tmp_path):
    """`toughcal study --quick` as a user runs it (about 30 s): SIGINT once two pieces are on
    disk, exit 130, every finished piece's record loads; SIGKILL of the re-run, the same; the
    third run re-uses the finished pieces and completes. (tests/test_study.py interrupts
    run_study itself with a tiny plan and checks the resumed results against a fresh run.)"""
    output = tmp_path / "report"
    pieces = output / "pieces"
    arguments = ["study", "--quick", "--output", str(output), "--workers", "1", "--quiet"]
    for number, expected in ((signal.SIGINT, 130), (signal.SIGKILL, -signal.SIGKILL)):
        before = len(list(pieces.glob("*.json"))) if pieces.exists() else 0
        process = _start(arguments, start_new_session=True)
        try:
            deadline = time.monotonic() + 4 * PROCESS_TIMEOUT
            while len(list(pieces.glob("*.json"))) < before + 2:
                assert process.poll() is None and time.monotonic() < deadline
                time.sleep(0.1)
            os.killpg(process.pid, number)
            process.communicate(timeout=PROCESS_TIMEOUT)
            _wait_for_group_exit(process.pid)
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.communicate()
        assert process.returncode == expected
        for record in pieces.glob("*.json"):
            json.loads(record.read_text())
    result = subprocess.run(
        [sys.executable, "-m", "toughcal", *arguments],
        capture_output=True,
        text=True,
        timeout=10 * PROCESS_TIMEOUT,
    )
    assert result.returncode == 0, result.stderr
    assert "pieces re-used" in result.stdout and "(0 pieces re-used)" not in result.stdout


# --------------------------------------------------------------------------------------------
# Determinism


def _grow_history(tmp_path: Path, name: str, *arguments: str) -> GrowthHistory:
    output = tmp_path / name
    assert (
        main(
            [
                "grow",
                "--case",
                "toughness",
                "--time",
                "300",
                "--quiet",
                "--json",
                "--output",
                str(output),
                *arguments,
            ]
        )
        == 0
    )
    return GrowthHistory.load(output / "history.npz")


@pytest.mark.parametrize("mesh", ["square", "triangles", "polygons"])
def test_the_same_run_twice_gives_bit_identical_histories(tmp_path, mesh, capsys):
    """Two runs of the same command: every array of the two histories equal bit for bit
    (FFT operator on grids, dense operator and numba kernels on unstructured meshes)."""
    first = _grow_history(tmp_path, "first", "--mesh", mesh, "--element-size", "3")
    second = _grow_history(tmp_path, "second", "--mesh", mesh, "--element-size", "3")
    assert first.n_events > 10
    assert history_digest(first) == history_digest(second)


def _grow_in_subprocess(output: Path, threads: int, mesh: str) -> GrowthHistory:
    environment = dict(os.environ)
    for variable in (
        "OMP_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
        "NUMBA_NUM_THREADS",
    ):
        environment[variable] = str(threads)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "toughcal",
            "grow",
            "--case",
            "toughness",
            "--time",
            "300",
            "--element-size",
            "4",
            "--mesh",
            mesh,
            "--quiet",
            "--json",
            "--output",
            str(output),
        ],
        env=environment,
        capture_output=True,
        text=True,
        timeout=PROCESS_TIMEOUT,
    )
    assert result.returncode == 0, result.stderr
    return GrowthHistory.load(output / "history.npz")


@pytest.mark.parametrize("mesh", ["square", "triangles"])
def test_histories_do_not_depend_on_the_thread_count(tmp_path, mesh):
    """BLAS, OpenMP and numba allowed one thread or two (environment of a fresh process): the
    same history bit for bit (the driver pins one thread; the rest is elementwise)."""
    one = _grow_in_subprocess(tmp_path / "one", 1, mesh)
    two = _grow_in_subprocess(tmp_path / "two", 2, mesh)
    assert history_digest(one) == history_digest(two)


def test_fft_operator_gives_the_same_bits_on_one_or_two_fft_workers():
    """scipy.fft splits independent 1-D transforms between workers: same bits (the default,
    None, is one worker)."""
    from toughcal.elasticity.operators import GridOperator
    from toughcal.mesh import square_grid

    mesh = square_grid(1.0, 61.0)
    openings = np.random.default_rng(3).uniform(0.0, 1e-3, mesh.n_cells)
    default = GridOperator(mesh, 5e9).matvec(openings)
    one = GridOperator(mesh, 5e9, workers=1).matvec(openings)
    two = GridOperator(mesh, 5e9, workers=2).matvec(openings)
    assert default.tobytes() == one.tobytes() == two.tobytes()


def test_calibration_sweep_histories_are_bit_identical_on_one_or_two_workers(tmp_path):
    """A small sweep of whole growth runs (square, perturbed, triangles; R = 8 d) on one worker
    process, on two, and in this process: every point's history digest is the same."""
    from toughcal.calibration.sweep import ParameterGrid, run_sweep

    grid = ParameterGrid(
        [
            {"mesh": ["square"], "seed": [0], "final_radius_cells": [8.0]},
            {"mesh": ["perturbed", "triangles"], "seed": [0, 1], "final_radius_cells": [8.0]},
        ]
    )
    tables = {}
    for workers in (0, 1, 2):
        table = run_sweep(
            grid,
            "reliability_helpers:digest_point",
            tmp_path / f"w{workers}.sqlite",
            workers=workers,
            progress=False,
        )
        assert {row["status"] for row in table} == {"finished"}, table[0]["error"]
        tables[workers] = [
            (row["key"], row["result_digest"], row["result_events"]) for row in table
        ]
    assert tables[0] == tables[1] == tables[2]
    assert len({digest for _, digest, _ in tables[1]}) == 5  # square ignores the seed


# --------------------------------------------------------------------------------------------
# Solver health: non-convergence is an error with the residual, never an answer


def _spd_system(size: int = 40):
    rng = np.random.default_rng(0)
    basis = rng.normal(size=(size, size))
    matrix = basis @ basis.T + size * np.eye(size)
    return matrix, rng.normal(size=size)


def test_conjugate_gradients_out_of_iterations_raise_with_the_residual():
    from toughcal.elasticity.linalg import conjugate_gradient

    matrix, rhs = _spd_system()
    solution, _ = conjugate_gradient(lambda v: matrix @ v, rhs, tolerance=1e-10)
    assert np.linalg.norm(matrix @ solution - rhs) <= 1e-10 * np.linalg.norm(rhs)
    with pytest.raises(
        SolverError,
        match=r"did not converge in 2 iterations: relative residual "
        r"\d\.\d+e[-+]\d+ > tolerance",
    ):
        conjugate_gradient(lambda v: matrix @ v, rhs, tolerance=1e-10, max_iterations=2)


def test_conjugate_gradients_refuse_an_indefinite_operator_and_nan():
    from toughcal.elasticity.linalg import conjugate_gradient

    matrix, rhs = _spd_system()
    with pytest.raises(SolverError, match="not positive definite"):
        conjugate_gradient(lambda v: -(matrix @ v), rhs)
    with pytest.raises(SolverError, match="residual nan"):
        conjugate_gradient(lambda v: matrix @ v, np.full(rhs.size, np.nan))


def test_gmres_that_cannot_reach_its_tolerance_raises_with_the_residual():
    from toughcal.elasticity.linalg import gmres

    matrix, rhs = _spd_system()
    matrix[0, 1] += 5.0  # non-symmetric
    solution, _ = gmres(lambda v: matrix @ v, rhs, tolerance=1e-10)
    assert np.linalg.norm(matrix @ solution - rhs) <= 1e-10 * np.linalg.norm(rhs)
    with pytest.raises(SolverError, match=r"GMRES did not converge .* relative residual"):
        gmres(lambda v: matrix @ v, rhs, tolerance=1e-10, restart=2, max_iterations=2)


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")
def test_direct_solve_of_a_singular_matrix_raises():
    from toughcal.elasticity.linalg import direct_solve

    singular = np.ones((4, 4))
    for symmetric in (True, False):
        with pytest.raises(SolverError, match="direct solve failed"):
            direct_solve(singular, np.ones(4), symmetric=symmetric)


@pytest.mark.parametrize("mesh_kind", ["square", "triangles"])
def test_operator_solve_on_the_iterative_path_raises_when_it_cannot_converge(mesh_kind):
    """The operators' restricted solve forced onto its iterative path (CG on grids, GMRES on
    triangles) with an unreachable tolerance: SolverError naming the residual; with a
    reachable one the answer matches the direct solve (1e-9: the iterative tolerance)."""
    from toughcal.elasticity import make_operator
    from toughcal.mesh.factory import MeshSpec, build_mesh

    mesh = build_mesh(MeshSpec(kind=mesh_kind, element_size=1.0, domain_size=15.0))
    operator = make_operator(mesh, 5e9)
    subset = np.flatnonzero(np.hypot(*mesh.centroids.T) < 5.0)
    tractions = np.ones(subset.size)
    direct = operator.solve(subset, tractions)
    operator.direct_solve_limit = 0
    iterative = operator.solve(subset, tractions, tolerance=1e-11)
    np.testing.assert_allclose(iterative, direct, rtol=1e-9)
    with pytest.raises(SolverError, match="relative residual"):
        operator.solve(subset, tractions, tolerance=1e-300)


def test_incremental_lu_refuses_a_non_positive_pivot():
    from toughcal.elasticity.growing_lu import IncrementalLU

    factor = IncrementalLU(symmetric=True)
    factor.extend(None, None, np.array([[2.0]]))
    with pytest.raises(SolverError, match="non-positive pivot .* at row 1"):
        # [[2, 3], [3, 2]]: the Schur complement 2 - 9/2 < 0 (not an M-matrix).
        factor.extend(np.array([[3.0]]), None, np.array([[2.0]]))
    nonsymmetric = IncrementalLU(symmetric=False)
    with pytest.raises(SolverError, match="non-positive pivot"):
        nonsymmetric.extend(None, None, np.array([[0.0, 1.0], [1.0, 1.0]]))


def test_a_growth_solve_that_cannot_converge_is_exit_1_with_the_residual(monkeypatch, capsys):
    """`grow --response iterative` whose solves cannot reach their tolerance: exit code 1 and
    the residual on stderr, no summary printed. On square grids the iterative back end is
    GridResponse (single-layer preconditioned CG on the grid's FFTs)."""
    from toughcal.growth import grid_response

    original = grid_response.GridResponse.__init__

    def unreachable(self, operator, tolerance=1e-12, **options):
        original(self, operator, tolerance=1e-300, **options)

    monkeypatch.setattr(grid_response.GridResponse, "__init__", unreachable)
    code = main(
        [
            "grow",
            "--case",
            "toughness",
            "--element-size",
            "4",
            "--time",
            "300",
            "--response",
            "iterative",
            "--json",
            "--quiet",
        ]
    )
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    assert "solver failed" in captured.err and "relative residual" in captured.err


# --------------------------------------------------------------------------------------------
# No NaN or inf in results


def _small_history() -> GrowthHistory:
    from toughcal.cases import build_case, builtin_case_parameters
    from toughcal.growth.runner import ToughnessRunSpec, run_toughness
    from toughcal.mesh.factory import MeshSpec

    case = build_case({**builtin_case_parameters("toughness"), "time": 300.0})
    return run_toughness(case, ToughnessRunSpec(mesh=MeshSpec(element_size=4.0)))


@pytest.mark.parametrize(
    "field, value",
    [
        ("event_net_pressure", np.nan),
        ("snapshot_openings", np.inf),
        ("final_net_pressure", np.nan),
        ("metadata", {"x": float("nan")}),
    ],
)
def test_a_history_with_nan_or_inf_is_not_saved_or_loaded(tmp_path, field, value):
    from dataclasses import replace

    history = _small_history()
    original = getattr(history, field)
    if isinstance(original, np.ndarray):
        changed = original.copy()
        changed.flat[1] = value
    else:
        changed = value
    broken = replace(history, **{field: changed})
    with pytest.raises(SolverError, match=field if field != "metadata" else "metadata"):
        broken.save(tmp_path / "history.npz")
    assert not list(tmp_path.iterdir())  # nothing written, not even a temporary file
    if field != "metadata":  # a file made by other means is refused on loading
        arrays = {name: getattr(history, name) for name in ("centroids",)}
        history.save(tmp_path / "good.npz")
        with np.load(tmp_path / "good.npz") as archive:
            arrays = {name: archive[name] for name in archive.files}
        arrays[field] = np.asarray(changed)
        np.savez(tmp_path / "bad.npz", **arrays)
        with pytest.raises(InputError, match=f"must hold finite numbers.*{field}"):
            GrowthHistory.load(tmp_path / "bad.npz")


def test_cli_json_refuses_nan_instead_of_printing_null(monkeypatch, capsys):
    """A NaN in a summary (forced here) is exit 1 naming the field; nothing is printed."""
    from toughcal.cli import grow

    original = grow.toughness_summary

    def poisoned(history, case):
        summary = original(history, case)
        summary["radius_error"] = float("nan")
        return summary

    monkeypatch.setattr(grow, "toughness_summary", poisoned)
    code = main(
        ["grow", "--case", "toughness", "--element-size", "4", "--time", "300", "--json", "--quiet"]
    )
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    assert "output.radius_error = nan" in captured.err


def test_radial_json_says_null_only_for_overflowing_groups(capsys):
    """tau and t_mk overflow doubles for extreme (valid) inputs: explicit nulls beside their
    always-finite log10 forms; every other number is finite."""
    code = main(
        [
            "radial",
            "--plane-strain-modulus",
            "1e90",
            "--scaled-toughness",
            "1e-90",
            "--scaled-viscosity",
            "1e90",
            "--injection-rate",
            "1",
            "--time",
            "1",
            "--json",
        ]
    )
    document = json.loads(capsys.readouterr().out)
    assert code == 0
    assert document["transition_time"] is None and np.isfinite(document["log10_transition_time"])
    assert document["radius"] > 0 and np.isfinite(document["log10_tau"])


def test_corrupted_history_files_are_input_errors(tmp_path):
    """Truncated, bit-flipped or foreign files given as a history: InputError, never another
    exception (zip, zlib and format errors included)."""
    history = _small_history()
    path = history.save(tmp_path / "history.npz")
    good = path.read_bytes()
    rng = np.random.default_rng(7)
    variants = [good[:cut] for cut in (0, 10, 100, len(good) // 2, len(good) - 1)]
    for _ in range(40):
        data = bytearray(good)
        for position in rng.integers(0, len(data), size=3):
            data[position] ^= 0xFF
        variants.append(bytes(data))
    np.save(tmp_path / "plain.npy", np.zeros(3))
    variants += [b"PK\x03\x04", (tmp_path / "plain.npy").read_bytes(), b"not a history"]
    loaded = 0
    for index, data in enumerate(variants):
        candidate = tmp_path / f"variant{index}.npz"
        candidate.write_bytes(data)
        try:
            GrowthHistory.load(candidate)
            loaded += 1  # a flip in an unused byte (e.g. a timestamp) can leave it loadable
        except InputError as error:
            assert error.parameter == "history"
    assert loaded < len(variants)


# --------------------------------------------------------------------------------------------
# Bad-input paths found by the fuzz tests (tests/test_properties.py), pinned as examples


def _cli_error(capsys, argv: list[str]) -> str:
    code = main(argv)
    error = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in error and "Traceback" not in error, (code, error)
    return error


def test_unreadable_mesh_files_are_input_errors_not_meshio_exits(tmp_path, capsys):
    """meshio prints and calls sys.exit(1) for some unreadable files (an empty .vtu)."""
    for name, content in (("empty.vtu", b""), ("garbage.vtk", b"\x00\x01"), ("bad.obj", b"v x")):
        path = tmp_path / name
        path.write_bytes(content)
        error = _cli_error(capsys, ["grow", "--case", "toughness", "--mesh", str(path)])
        assert error.startswith("toughcal: error: mesh file = ")


def test_overlapping_cells_that_share_no_edge_are_refused():
    """A triangle drawn over two squares of a grid with the grid's own vertices: every other
    check passes, and a centroid on its edge made the influence matrix infinite."""
    from toughcal.mesh.io import mesh_from_points_and_cells

    points = [[x, y] for x in (0.0, 1.0, 2.0) for y in (0.0, 1.0, 2.0)]
    squares = [[0, 3, 4, 1], [1, 4, 5, 2], [3, 6, 7, 4], [4, 7, 8, 5]]
    mesh_from_points_and_cells(points, squares)  # the grid itself is fine
    with pytest.raises(InputError, match=r"mesh.cells\[\d\].*overlapping cell"):
        mesh_from_points_and_cells(points, [*squares, [0, 6, 2]])


def test_oversized_csv_fields_and_non_positive_strengths_are_input_errors(tmp_path, capsys):
    from toughcal.strength.files import strength_csv_text
    from toughcal.strength.rules import uniform_strength

    small = [
        "grow",
        "--case",
        "toughness",
        "--element-size",
        "4",
        "--domain-size",
        "40",
        "--time",
        "60",  # R = 13.5 m, R/d = 3.4: at 30 s (R/d = 2.6) the run itself is refused
    ]
    unclosed = tmp_path / "unclosed.csv"
    unclosed.write_text('element_id,x,y,area,tensile_strength\n"' + "9" * 200_000)
    assert "field larger than field limit" in _cli_error(
        capsys, [*small, "--strength-field", str(unclosed)]
    )
    from test_properties import _small_grow_mesh

    case, mesh = _small_grow_mesh()
    strength = uniform_strength(mesh, case.rock.toughness)
    strength[60] = 0.0  # the central cell: breaks at zero injected volume
    zero = tmp_path / "zero.csv"
    zero.write_text(strength_csv_text(mesh, strength))
    error = _cli_error(capsys, [*small, "--strength-field", str(zero)])
    assert "strength_field" in error and "element 60" in error and "> 0 Pa" in error


def test_damaged_report_inputs_are_input_errors(tmp_path, capsys):
    """`toughcal report` on a damaged history, a CSV with more fields than its header, and a
    CSV that is not a sweep export."""
    damaged = tmp_path / "history.npz"
    damaged.write_bytes(b"PK\x03\x04" + bytes(100))
    assert "history = " in _cli_error(
        capsys, ["report", str(damaged), "--output", str(tmp_path / "r")]
    )
    extra = tmp_path / "extra.csv"
    extra.write_text("key,status,param_a\nk,finished,1,surplus\n")
    assert "more fields than the header" in _cli_error(
        capsys, ["report", str(extra), "--output", str(tmp_path / "r")]
    )
    foreign = tmp_path / "foreign.csv"
    foreign.write_text("a,b\n")
    assert "param_* columns" in _cli_error(
        capsys, ["report", str(foreign), "--output", str(tmp_path / "r")]
    )


@pytest.mark.parametrize(
    "arguments, expected",
    [
        (["radial", "--case", "toughness", "--viscosity", "1e-300"], "scaled_viscosity = "),
        (["radial", "--case", "toughness", "--time", "1e101"], "time = 1e+101: must be in"),
        (
            ["grow", "--case", "toughness", "--element-size", "abc"],
            "element_size = 'abc': must be a number",
        ),
        (["grow", "--case", "toughness", "--seed", "1.5"], "seed = '1.5': must be an integer"),
        (
            ["grow", "--case", "toughness", "--ahead-pressure", "x"],
            "ahead_pressure = 'x': must be one of 'fracture', 'pore'",
        ),
        (["grow", "--case", "toughness", "--time"], "time = None: needs a value"),
        (["grow", "--case", "toughness", "--element-size", "1e-60"], "the range meshes support"),
        (
            ["strength", "--case", "toughness", "--element-size", "2", "--mesh", "hexagons"],
            "mesh = 'hexagons': must be a mesh family or an existing mesh file",
        ),
    ],
)
def test_command_line_messages_name_parameter_value_and_range(arguments, expected, capsys):
    assert expected in _cli_error(capsys, arguments)


def test_huge_mesh_coordinates_are_refused_before_any_overflow():
    from toughcal.mesh.core import Mesh

    with pytest.raises(InputError, match=r"within \+-1e\+50 m"):
        Mesh(vertices=[[0.0, 0.0], [1e300, 0.0], [0.0, 1e300]], cells=[[0, 1, 2]])


def _without_numba_threads_variable(script: str) -> list[str]:
    """The words ``script`` prints in a fresh process without NUMBA_NUM_THREADS set."""
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    done = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=environment,
        timeout=PROCESS_TIMEOUT,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_a_worker_compiles_numba_kernels_after_pinning_its_threads():
    """A spawned worker imports numba with its initializer's module, then pins the thread
    variables (toughcal._runtime.pin_thread_environment), then runs under single_threaded
    (numba's pool starts) and compiles a kernel on first use (the fluid model's Jacobian kernel
    does). numba's compiler re-reads NUMBA_NUM_THREADS and refused the changed value once the
    pool ran ("Cannot set NUMBA_NUM_THREADS ..."): every fluid piece of the study failed so on
    its first compilation (measured, 18 December 2026). Here the whole sequence must run."""
    pytest.importorskip("numba", reason="numba is the optional 'fast' extra; nothing to pin")
    script = (
        "import numba\n"
        "from toughcal._runtime import pin_thread_environment, single_threaded\n"
        "pin_thread_environment()\n"
        "with single_threaded():\n"
        "    kernel = numba.njit(lambda x: x + 1)\n"
        "    print(kernel(41), numba.get_num_threads())\n"
    )
    assert _without_numba_threads_variable(script) == ["42", "1"]


def test_numba_loaded_inside_a_single_threaded_section_runs_on_one_thread():
    """numba is imported on a kernel's first use (toughcal._runtime.numba_module), not with the
    package. Loaded inside single_threaded (a growth run), it must start on one thread like the
    rest of the section (one thread is what keeps a run bit for bit reproducible) and have its
    default pool size back after the section."""
    pytest.importorskip("numba", reason="numba is the optional 'fast' extra; nothing to pin")
    script = (
        "import sys\n"
        "from toughcal._runtime import numba_module, single_threaded\n"
        "loaded_before = 'numba' in sys.modules\n"
        "with single_threaded():\n"
        "    numba = numba_module()\n"
        "    inside = numba.get_num_threads()\n"
        "print(loaded_before, inside, numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS)\n"
    )
    assert _without_numba_threads_variable(script) == ["False", "1", "True"]


def test_a_numba_that_does_not_import_falls_back_to_the_numpy_kernels():
    """numba installed but broken (it refuses a numpy newer than it supports with an
    ImportError) must not break a run: toughcal finds out when a kernel first runs
    (toughcal._runtime.numba_module) and takes the NumPy and SciPy paths, which give the same
    blocks bit for bit (tests/test_hydraulic.py) and the same edge kernels to round-off
    (tests/test_elasticity.py). A fluid-driven run on triangles uses both kinds of kernel; with
    numba blocked it must finish with the same broken set as with numba."""
    pytest.importorskip("numba", reason="without numba there is only the fallback to run")
    script = (
        "import sys, io, json, contextlib\n"
        "if sys.argv[1] == 'blocked':\n"
        "    sys.modules['numba'] = None  # import numba now raises ImportError\n"
        "from toughcal.cli import main\n"
        "from toughcal.growth import _compiled\n"
        "out = io.StringIO()\n"
        "with contextlib.redirect_stdout(out):\n"
        "    main(['grow', '--fluid', '--case', 'toughness', '--mesh', 'triangles',"
        " '--element-size', '6', '--final-radius', '24', '--json', '--quiet'])\n"
        "summary = json.loads(out.getvalue())\n"
        "print(_compiled.available(), summary['status'], summary['broken_elements'],"
        " summary['events'])\n"
    )
    runs = {}
    for mode in ("blocked", "numba"):
        done = subprocess.run(
            [sys.executable, "-c", script, mode],
            capture_output=True,
            text=True,
            timeout=PROCESS_TIMEOUT,
        )
        assert done.returncode == 0, done.stderr
        runs[mode] = done.stdout.split()
    assert runs["blocked"][0] == "False" and runs["numba"][0] == "True"
    assert runs["blocked"][1:] == runs["numba"][1:], runs
