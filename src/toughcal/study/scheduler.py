"""Run the study's pieces: dependencies, worker processes, resume, progress, interruption.

- Each finished piece is recorded in ``<directory>/<name>.json`` (written atomically after the
  piece's own files), with its *fingerprint*: a hash of its kind, parameters, the package's code
  and the fingerprints of the pieces it depends on. A re-run re-uses a recorded piece whose
  fingerprint matches and whose files are all there, and runs the others.
- Independent pieces run in ``workers`` spawned processes (``concurrent.futures``), each with
  one BLAS thread; ``workers=0`` runs everything in this process. Cheap ``inline`` pieces (the
  reference solutions, the fit) run in this process between the others.
- SIGINT/SIGTERM: the workers ignore both; the coordinator kills them and raises
  :class:`StudyInterrupted`: finished pieces stay on disk, unfinished ones leave nothing behind
  that could be taken for a result. SIGKILL of the coordinator: the workers notice within a
  second that their parent is gone and exit (the sweep engine's watchdog).
- Progress: workers send ``(name, fraction, text)`` through a queue; a display object gets the
  piece states after every change (see :mod:`toughcal.study.display`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import heapq
import json
import multiprocessing
import os
import queue as queue_module
import signal
import time as clock
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from toughcal._io import atomic_write_bytes
from toughcal._runtime import initialise_worker_process
from toughcal.study import pieces as piece_functions
from toughcal.study.plan import Piece

__all__ = [
    "PieceState",
    "StudyInterrupted",
    "fingerprints",
    "run_pieces",
    "estimate_remaining",
]

RECORD_SCHEMA = 1
_POLL_INTERVAL = 0.25


class StudyInterrupted(KeyboardInterrupt):
    """The study was interrupted; finished pieces are kept in ``directory``."""

    def __init__(self, directory: Path, finished: int, total: int, signal_name: str):
        self.directory = directory
        self.finished = finished
        self.total = total
        self.signal_name = signal_name
        super().__init__(
            f"interrupted ({signal_name}): {finished} of {total} pieces are finished and kept in "
            f"{directory}; run the same command again to resume"
        )


@dataclass
class PieceState:
    """What the coordinator knows about one piece."""

    piece: Piece
    fingerprint: str
    status: str = "waiting"  # waiting running finished cached failed unavailable blocked
    result: dict[str, Any] | None = None
    error: str = ""
    started: float | None = None
    wall_time: float | None = None
    fraction: float | None = None
    text: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def done(self) -> bool:
        return self.status in ("finished", "cached")

    @property
    def settled(self) -> bool:
        return self.status in ("finished", "cached", "failed", "unavailable", "blocked")

    def elapsed(self) -> float:
        if self.status == "running" and self.started is not None:
            return clock.monotonic() - self.started
        return self.wall_time or 0.0


def fingerprints(pieces: list[Piece], code: str) -> dict[str, str]:
    """Each piece's fingerprint (16 hex digits); dependencies are hashed in."""
    by_name = {piece.name: piece for piece in pieces}
    memo: dict[str, str] = {}

    def of(name: str, trail: tuple[str, ...] = ()) -> str:
        if name in memo:
            return memo[name]
        if name in trail:
            raise ValueError(f"dependency cycle through {name}")
        piece = by_name[name]
        document = {
            "kind": piece.kind,
            "parameters": piece.parameters,
            "available": piece.available,
            "code": code,
            "depends": {dep: of(dep, (*trail, name)) for dep in sorted(piece.depends)},
        }
        text = json.dumps(document, sort_keys=True, separators=(",", ":"))
        memo[name] = hashlib.sha256(text.encode()).hexdigest()[:16]
        return memo[name]

    return {piece.name: of(piece.name) for piece in pieces}


def _record_path(directory: Path, name: str) -> Path:
    return directory / f"{name}.json"


def _load_record(directory: Path, state: PieceState) -> bool:
    path = _record_path(directory, state.piece.name)
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    if record.get("schema") != RECORD_SCHEMA or record.get("fingerprint") != state.fingerprint:
        return False
    result = record.get("result")
    if not isinstance(result, dict):
        return False
    if not all((directory / name).is_file() for name in result.get("files", [])):
        return False
    state.status = "cached"
    state.result = result
    state.wall_time = float(record.get("wall_time", 0.0))
    state.extra["recorded"] = record.get("finished", "")
    return True


def _write_record(directory: Path, state: PieceState) -> None:
    record = {
        "schema": RECORD_SCHEMA,
        "name": state.piece.name,
        "kind": state.piece.kind,
        "label": state.piece.label,
        "fingerprint": state.fingerprint,
        "parameters": state.piece.parameters,
        "wall_time": state.wall_time,
        "finished": clock.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "result": state.result,
    }
    text = json.dumps(record, indent=1, allow_nan=False)
    atomic_write_bytes(_record_path(directory, state.piece.name), text.encode())


# ------------------------------------------------------------------------------- workers
_worker_queue = None


def _initialise_worker(coordinator: int, progress_queue) -> None:
    """One BLAS thread, SIGINT/SIGTERM ignored, exit when orphaned (the sweep engine's worker
    set-up), and a progress sink that forwards to the coordinator's queue."""

    initialise_worker_process(coordinator)
    global _worker_queue
    _worker_queue = progress_queue

    def sink(name: str, fraction: float, text: str) -> None:
        with contextlib.suppress(Exception):
            _worker_queue.put_nowait((name, fraction, text))

    piece_functions._progress_sink = sink


def _execute(kind, name, parameters, directory, dependencies) -> tuple[dict, float]:
    started = clock.perf_counter()
    result = piece_functions.run_piece(kind, name, parameters, directory, dependencies)
    return result, clock.perf_counter() - started


@contextlib.contextmanager
def _signals_as_interrupt() -> Iterator[list[str]]:
    """SIGTERM raises KeyboardInterrupt here too; the list receives the signal's name."""
    received: list[str] = []
    previous = {}

    def handler(signum, frame):
        received.append(signal.Signals(signum).name)
        raise KeyboardInterrupt

    for number in (signal.SIGTERM,):
        try:
            previous[number] = signal.signal(number, handler)
        except ValueError:  # not the main thread
            pass
    try:
        yield received
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


def _kill_workers(executor: cf.ProcessPoolExecutor | None) -> None:
    if executor is None:
        return
    kill = getattr(executor, "kill_workers", None)  # Python >= 3.14
    if kill is not None:
        kill()
    else:
        for process in list((getattr(executor, "_processes", None) or {}).values()):
            with contextlib.suppress(Exception):
                process.kill()
    executor.shutdown(wait=True, cancel_futures=True)


# ------------------------------------------------------------------------------- ETA
def _speed(states: list[PieceState]) -> float:
    """Measured wall time over estimate of the pieces finished in this run (1 before any)."""
    measured = [s for s in states if s.status == "finished" and s.wall_time and not s.piece.inline]
    estimate = sum(s.piece.estimate for s in measured)
    return sum(s.wall_time for s in measured) / estimate if estimate > 0 else 1.0


def piece_remaining(state: PieceState, speed: float) -> float:
    """Seconds left for one piece: from its work fraction once it has made some progress, from
    its estimate (times the measured speed) before."""
    if state.settled:
        return 0.0
    expected = state.piece.estimate * speed
    if state.status != "running":
        return expected
    elapsed = state.elapsed()
    if state.fraction is not None and state.fraction >= 0.05:
        return elapsed * (1.0 - state.fraction) / state.fraction
    return max(expected - elapsed, 0.1 * expected)


def estimate_remaining(states: list[PieceState], workers: int) -> float:
    """Seconds until every piece is settled: running pieces' remainders, then the waiting ones
    handed to the first free worker in order (dependencies are not modelled)."""
    speed = _speed(states)
    lanes = max(int(workers), 1)
    free = sorted(piece_remaining(s, speed) for s in states if s.status == "running")
    free = (free + [0.0] * lanes)[: max(lanes, len(free))]
    heapq.heapify(free)
    for state in states:
        if state.status == "waiting":
            cost = piece_remaining(state, speed)
            if state.piece.inline:
                continue
            heapq.heappush(free, heapq.heappop(free) + cost)
    return max(free) if free else 0.0


# ------------------------------------------------------------------------------- driver
class _NullDisplay:
    def update(self, states, workers) -> None:  # noqa: D401
        pass


def run_pieces(
    pieces: list[Piece],
    directory: str | Path,
    *,
    workers: int = 2,
    code: str,
    display=None,
) -> list[PieceState]:
    """Run (or re-use) every piece; return their states in the order given.

    A failing piece is recorded as ``failed`` (with its traceback in ``error``) and the pieces
    that need it as ``blocked``; the others still run. Raises :class:`StudyInterrupted` on
    SIGINT/SIGTERM.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    display = display or _NullDisplay()
    prints = fingerprints(pieces, code)
    states = [PieceState(piece=piece, fingerprint=prints[piece.name]) for piece in pieces]
    by_name = {state.piece.name: state for state in states}
    for state in states:
        if not state.piece.available:
            state.status = "unavailable"
            state.error = state.piece.note
        else:
            _load_record(directory, state)
    executor = None
    progress_queue = None
    running: dict[cf.Future, PieceState] = {}

    def dependencies_of(state: PieceState) -> dict[str, dict[str, Any]]:
        return {name: by_name[name].result or {} for name in state.piece.depends}

    def finish(state: PieceState, result: dict[str, Any], wall: float) -> None:
        state.result = result
        state.wall_time = wall
        state.fraction = 1.0
        _write_record(directory, state)
        state.status = "finished"

    def fail(state: PieceState, error: str) -> None:
        state.status = "failed"
        state.error = error
        state.wall_time = state.elapsed()

    def inline_sink(name: str, fraction: float, text: str) -> None:
        target = by_name.get(name)
        if target is not None:
            target.fraction, target.text = fraction, text
            display.update(states, workers)

    def drain() -> None:
        if progress_queue is None:
            return
        while True:
            try:
                name, fraction, text = progress_queue.get_nowait()
            except (queue_module.Empty, OSError, EOFError, ValueError):
                return
            target = by_name.get(name)
            if target is not None and target.status == "running":
                target.fraction, target.text = fraction, text

    with _signals_as_interrupt() as received:
        try:
            while True:
                for state in states:  # dependencies that can no longer be met
                    if state.status == "waiting" and any(
                        by_name[dep].status in ("failed", "unavailable", "blocked")
                        for dep in state.piece.depends
                    ):
                        state.status = "blocked"
                        missing = [dep for dep in state.piece.depends if not by_name[dep].done]
                        state.error = f"needs {', '.join(missing)}"
                ready = [
                    s
                    for s in states
                    if s.status == "waiting" and all(by_name[d].done for d in s.piece.depends)
                ]
                inline = [s for s in ready if s.piece.inline or workers == 0]
                if inline:
                    state = inline[0]
                    state.status, state.started = "running", clock.monotonic()
                    display.update(states, workers)
                    previous_sink = piece_functions._progress_sink
                    piece_functions._progress_sink = inline_sink
                    try:
                        result, wall = _execute(
                            state.piece.kind,
                            state.piece.name,
                            state.piece.parameters,
                            str(directory),
                            dependencies_of(state),
                        )
                        finish(state, result, wall)
                    except Exception:  # a piece's failure is reported, the others go on
                        fail(state, traceback.format_exc())
                    finally:
                        piece_functions._progress_sink = previous_sink
                    display.update(states, workers)
                    continue
                for state in ready:
                    if len(running) >= workers:
                        break
                    if executor is None:
                        context = multiprocessing.get_context("spawn")
                        progress_queue = context.Queue()
                        executor = cf.ProcessPoolExecutor(
                            max_workers=workers,
                            mp_context=context,
                            initializer=_initialise_worker,
                            initargs=(os.getpid(), progress_queue),
                        )
                    future = executor.submit(
                        _execute,
                        state.piece.kind,
                        state.piece.name,
                        state.piece.parameters,
                        str(directory),
                        dependencies_of(state),
                    )
                    state.status, state.started = "running", clock.monotonic()
                    running[future] = state
                display.update(states, workers)
                if not running:
                    if any(s.status == "waiting" for s in states):
                        continue  # newly unblocked inline pieces or blocked ones
                    break
                done, _ = cf.wait(
                    list(running), timeout=_POLL_INTERVAL, return_when=cf.FIRST_COMPLETED
                )
                drain()
                for future in done:
                    state = running.pop(future)
                    try:
                        result, wall = future.result()
                        finish(state, result, wall)
                    except cf.process.BrokenProcessPool:
                        fail(state, "a worker process died (out of memory or killed)")
                        _kill_workers(executor)
                        executor, progress_queue = None, None
                        for other in list(running.values()):
                            other.status, other.started, other.fraction = "waiting", None, None
                        running.clear()
                        break
                    except Exception:
                        fail(state, traceback.format_exc())
        except KeyboardInterrupt:
            _kill_workers(executor)
            executor = None
            finished = sum(1 for s in states if s.done)
            raise StudyInterrupted(
                directory, finished, len(states), received[0] if received else "SIGINT"
            ) from None
        finally:
            if executor is not None:
                executor.shutdown(wait=True)
    display.update(states, workers)
    return states
