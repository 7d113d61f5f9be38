"""Deterministic parameter sweeps: grids, one executor code path, a resumable store.

Public API
----------
:class:`ParameterGrid`
    scikit-learn style grids: ``ParameterGrid({"b": [1, 2], "a": [0.1]})`` expands to the
    Cartesian product, sorted by parameter name, values in the order given, the last name
    varying fastest; lists of mappings are concatenated; ``fixed=`` adds constant parameters.
:func:`point_key`
    the stable 16-hex-digit key of a point (SHA-256 of its canonical JSON).
:class:`~toughcal.calibration.store.SweepStore`
    the SQLite (WAL) store; re-exported here.
:func:`run_sweep`
    runs the points not finished yet through a ``concurrent.futures`` executor (local spawned
    processes, in-process for ``workers=0``, or a dask.distributed cluster for
    ``scheduler="tcp://HOST:PORT"``), records each result as it arrives and returns the table.
:class:`SweepProgress`, :class:`SweepInterrupted`, :class:`SweepError`
    the progress-callback event, the interruption (SIGINT/SIGTERM) and a broken worker pool.

Example::

    grid = ParameterGrid({"element_size": [0.5, 1.0, 2.0], "toughness": [1e6, 3e6]},
                         fixed={"mesh": "square"})
    with SweepStore("runs/calibration.sqlite") as store:
        table = run_sweep(grid, "toughcal.calibration.points:growth_point", store, workers=2)

Execution: ``workers >= 1`` runs every point in spawned worker processes, also for one worker,
so that the computing environment (fresh interpreter, pinned threads, the coordinator's state
out of reach) is the same for any worker count and a crashing point cannot take the store's
writer down; the cost is about a second of start-up per sweep. ``workers=0`` runs the points in
this process through a trivial executor with the same submit/wait code, for debuggers and
profilers. Spawned workers re-import the main module: run sweeps from a script with an
``if __name__ == "__main__":`` guard, a console script, ``python -c`` or a notebook, not from
standard input.

Determinism: every point runs under a BLAS thread limit of one (``threadpoolctl`` plus
``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS``/``MKL_NUM_THREADS``/... = 1 in worker processes), so
a point's results are bit-identical whatever the number of workers. scipy.fft uses one worker
unless the point function asks for more.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import importlib
import itertools
import multiprocessing
import os
import signal
import socket
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from toughcal._runtime import (
    COORDINATOR_SIGNALS,
    THREAD_LIMIT_VARIABLES,
    Interrupted,
    initialise_worker_process,
    pin_thread_environment,
    signal_name,
    single_threaded,
    terminate_as_interrupt,
)
from toughcal.calibration.store import (
    PointOutcome,
    SweepStore,
    canonical_parameters,
    point_key,
    results_json,
)
from toughcal.validation import InputError

__all__ = [
    "ParameterGrid",
    "PointFunction",
    "SweepError",
    "SweepInterrupted",
    "SweepProgress",
    "SweepStore",
    "THREAD_LIMIT_VARIABLES",
    "point_key",
    "resolve_function",
    "run_sweep",
]

#: A point function: parameters dict -> JSON-compatible dict of finite results.
PointFunction = Callable[[dict], Mapping[str, object]]


#: Seconds to wait for a dask scheduler to answer when connecting.
CONNECT_TIMEOUT = 30.0
#: Seconds between two checks of a dask cluster's size (it may grow, e.g. with ``adapt``).
_CLUSTER_SIZE_REFRESH = 10.0
#: Seconds the runner sleeps at most between two looks at its futures.
_POLL_INTERVAL = 0.5


# --------------------------------------------------------------------------------------------
# Grids


def _value_list(name: str, values: object) -> list:
    accepted = "must be a non-empty list (or tuple, range, 1-D array) of values"
    is_sequence = isinstance(values, Sequence) and not isinstance(values, str | bytes)
    is_vector = getattr(values, "ndim", None) == 1  # a 1-D numpy array
    if not (is_sequence or is_vector):
        raise InputError(name, values, accepted)
    values = list(values)
    if not values:
        raise InputError(name, values, accepted)
    return values


class ParameterGrid:
    """A deterministic, duplicate-free sequence of parameter points (dicts).

    Parameters
    ----------
    grid:
        A mapping ``name -> list of values``, or a list of such mappings (their points are
        concatenated in list order). Each mapping expands to the Cartesian product of its value
        lists, sorted by parameter name, values in the order given, the last name varying
        fastest (scikit-learn's ``ParameterGrid`` order). An empty mapping gives one empty point.
    fixed:
        Parameters added unchanged to every point; a name may not also be swept.

    Values must be finite numbers, strings or bools (numpy scalars are converted; ``1``, ``1.0``
    and ``True`` stay distinct); anything else raises
    :class:`~toughcal.validation.InputError`. A point that occurs twice (same key) is kept once,
    at its first position, so ``len(grid)`` is the number of points a sweep runs.

    ``grid[i]`` and iteration give fresh dicts with sorted names; :attr:`point_keys` are the
    stable keys; ``grid_a + grid_b`` concatenates.
    """

    def __init__(
        self,
        grid: Mapping[str, object] | Iterable[Mapping[str, object]],
        fixed: Mapping[str, object] | None = None,
    ):
        if isinstance(grid, ParameterGrid):
            mappings = None
            points = list(grid)
        elif isinstance(grid, Mapping):
            mappings = [grid]
        elif isinstance(grid, str | bytes) or not isinstance(grid, Iterable):
            raise InputError(
                "grid",
                grid,
                "must be a mapping of name -> list of values, or a list of such mappings",
            )
        else:
            mappings = list(grid)
        constant = canonical_parameters(fixed or {})
        if mappings is not None:
            points = []
            for mapping in mappings:
                if not isinstance(mapping, Mapping):
                    raise InputError(
                        "grid", mapping, "each entry must be a mapping of name -> list of values"
                    )
                names = sorted(canonical_parameters(dict.fromkeys(mapping, 0)))  # checks names
                value_lists = [_value_list(name, mapping[name]) for name in names]
                for combination in itertools.product(*value_lists):
                    points.append(dict(zip(names, combination, strict=True)))
        self._points: list[dict] = []
        self._keys: list[str] = []
        seen: set[str] = set()
        for point in points:
            clash = sorted(set(point) & set(constant))
            if clash:
                raise InputError("fixed", clash, "a fixed parameter may not also be swept")
            canonical = canonical_parameters({**point, **constant})
            key = point_key(canonical)
            if key not in seen:
                seen.add(key)
                self._points.append(canonical)
                self._keys.append(key)

    def __len__(self) -> int:
        return len(self._points)

    def __iter__(self) -> Iterator[dict]:
        return (dict(point) for point in self._points)

    def __getitem__(self, index: int) -> dict:
        return dict(self._points[index])

    def __add__(self, other: ParameterGrid) -> ParameterGrid:
        if not isinstance(other, ParameterGrid):
            return NotImplemented
        return ParameterGrid([])._extended(self, other)

    def _extended(self, *grids: ParameterGrid) -> ParameterGrid:
        seen: set[str] = set()
        for grid in grids:
            for key, point in zip(grid._keys, grid._points, strict=True):
                if key not in seen:
                    seen.add(key)
                    self._keys.append(key)
                    self._points.append(point)
        return self

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ParameterGrid):
            return NotImplemented
        return self._keys == other._keys

    __hash__ = None  # a sequence compared by content

    def __repr__(self) -> str:
        return f"ParameterGrid(<{len(self)} points over {', '.join(self.names) or 'nothing'}>)"

    @property
    def point_keys(self) -> tuple[str, ...]:
        """The stable key of each point, in grid order (see :func:`point_key`)."""
        return tuple(self._keys)

    @property
    def names(self) -> tuple[str, ...]:
        """Sorted union of the parameter names of all points."""
        return tuple(sorted({name for point in self._points for name in point}))


# --------------------------------------------------------------------------------------------
# Point functions and the task wrapper (runs on the worker)


def _function_path(function: Callable) -> str:
    module = getattr(function, "__module__", None)
    qualname = getattr(function, "__qualname__", None)
    accepted = (
        "must be a module-level function or an import path 'package.module:function', "
        "so that worker processes can import it"
    )
    if not callable(function) or not module or not qualname or "<" in qualname:
        raise InputError("function", function, accepted)
    try:
        found = _import_attribute(module, qualname)
    except (ImportError, AttributeError):
        found = None
    if found is not function:
        raise InputError(
            "function", function, accepted, detail=f"{module}:{qualname} does not name this object"
        )
    return f"{module}:{qualname}"


def _import_attribute(module_name: str, attribute_path: str) -> object:
    target: object = importlib.import_module(module_name)
    for part in attribute_path.split("."):
        target = getattr(target, part)
    return target


def resolve_function(function: str | Callable) -> tuple[str, Callable]:
    """``(import path, callable)`` of a point function given as a callable or as a path.

    A path is ``"package.module:function"`` (dotted attributes allowed after the colon). The
    callable must be reachable by that path, so that worker processes, local or remote, can
    import it. Raises :class:`~toughcal.validation.InputError` otherwise.
    """
    if not isinstance(function, str):
        return _function_path(function), function
    module_name, colon, attribute_path = function.partition(":")
    accepted = "must be an import path 'package.module:function' of a callable"
    if not colon or not module_name or not attribute_path:
        raise InputError("function", function, accepted)
    try:
        target = _import_attribute(module_name, attribute_path)
    except (ImportError, AttributeError) as error:
        raise InputError("function", function, accepted, detail=str(error)) from None
    if not callable(target):
        raise InputError("function", function, accepted, detail="not callable")
    return function, target


def _run_point(
    function: str | Callable, key: str, parameters: dict, pin_environment: bool
) -> PointOutcome:
    """Run one point on a worker and describe the outcome; never raises for a point's error.

    The point function runs under :func:`toughcal._runtime.single_threaded` (entered after its
    module is imported, so that the libraries it loads are covered). Its return value is
    validated here, so a NaN or a non-JSON value fails this point with a clear message.
    """

    if pin_environment:
        pin_thread_environment()
    started = time.time()
    clock = time.perf_counter()
    results = error = None
    try:
        # Resolved at every point (an import-cache lookup and a getattr, microseconds): the
        # module's current attribute is what runs, also in-process.
        target = resolve_function(function)[1] if isinstance(function, str) else function
        with single_threaded():
            returned = target(dict(parameters))
        results = results_json(returned)
        status = "finished"
    except (Exception, SystemExit):
        status = "failed"
        error = traceback.format_exc()
    return PointOutcome(
        key=key,
        status=status,
        results=results,
        error=error,
        started=started,
        finished=time.time(),
        duration=time.perf_counter() - clock,
        worker=f"{socket.gethostname()}:{os.getpid()}",
    )


# --------------------------------------------------------------------------------------------
# Back ends: one concurrent.futures executor each


class _InlineExecutor(cf.Executor):
    """Runs each task at submission, in this process (``workers=0``: debugging, profiling)."""

    def submit(self, fn, /, *args, **kwargs):
        future: cf.Future = cf.Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:  # KeyboardInterrupt and SystemExit propagate
            future.set_exception(error)
        return future


class _Backend:
    """An executor plus how many tasks to keep in flight and how to stop it."""

    description = "in this process"
    pin_environment = False

    def __init__(self) -> None:
        self.executor: cf.Executor = _InlineExecutor()

    def window(self) -> int:
        return 1

    def close(self) -> None:
        self.executor.shutdown(wait=True)

    def abort(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)


class _ProcessBackend(_Backend):
    pin_environment = True

    def __init__(self, workers: int) -> None:

        self.workers = workers
        self.description = f"{workers} local process{'es' if workers > 1 else ''}"
        self.executor = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=initialise_worker_process,
            initargs=(os.getpid(),),
        )
        # Start every worker now with SIGINT and SIGTERM blocked: a fresh interpreter inherits
        # the mask, so a Ctrl-C while it imports (before its initializer ignores the signals)
        # waits instead of printing a KeyboardInterrupt traceback from the worker. The
        # coordinator gets any such signal as soon as the mask is restored.
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, COORDINATOR_SIGNALS)
        try:
            for _ in range(workers):  # a spawn-context pool starts one process per submit
                self.executor.submit(os.getpid)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)

    def window(self) -> int:
        return 2 * self.workers  # keeps every worker busy while the coordinator writes

    def abort(self) -> None:
        # Workers ignore SIGTERM (see initialise_worker_process): kill them.
        kill = getattr(self.executor, "kill_workers", None)  # Python >= 3.14
        if kill is not None:
            kill()
        else:
            for process in list((getattr(self.executor, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):
                    process.kill()
        self.executor.shutdown(wait=True, cancel_futures=True)


class _DaskBackend(_Backend):
    pin_environment = True

    def __init__(self, address: str) -> None:
        import distributed  # heavy: only with a scheduler address

        try:
            self.client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise InputError(
                "scheduler",
                address,
                "must be the address of a running dask scheduler, such as tcp://HOST:PORT",
                detail=f"no connection within {CONNECT_TIMEOUT:g} s: {error}",
            ) from None
        self.description = f"dask scheduler {address}"
        self.executor = self.client.get_executor(pure=False)
        self._threads = 0
        self._checked = -float("inf")

    def window(self) -> int:
        now = time.monotonic()
        if now - self._checked > _CLUSTER_SIZE_REFRESH:
            self._threads = sum(self.client.nthreads().values())
            self._checked = now
        return max(2, 2 * self._threads)

    def close(self) -> None:
        try:
            self.executor.shutdown(wait=True)
        finally:
            self.client.close()

    def abort(self) -> None:
        try:
            self.executor.shutdown(wait=False)  # cancels its futures on the cluster
        finally:
            self.client.close()


@contextlib.contextmanager
def _backend(workers: int, scheduler: str | None) -> Iterator[_Backend]:
    if scheduler is not None:
        backend: _Backend = _DaskBackend(scheduler)
    elif workers == 0:
        backend = _Backend()
    else:
        backend = _ProcessBackend(workers)
    try:
        yield backend
    except BaseException:
        backend.abort()
        raise
    backend.close()


# --------------------------------------------------------------------------------------------
# Progress, interruption


@dataclass(frozen=True)
class SweepProgress:
    """What the progress callback receives: once at the start, then after each recorded point.

    ``done`` counts the grid points with a recorded outcome (including those skipped as already
    done), ``failed`` those among them that failed. ``key``, ``status`` and ``duration`` (worker
    seconds) describe the point just recorded; they are None for the start event.
    """

    done: int
    total: int
    failed: int
    key: str | None = None
    status: str | None = None
    duration: float | None = None


class SweepInterrupted(Interrupted):
    """A sweep stopped by SIGINT (Ctrl-C) or SIGTERM; every finished point is in the store.

    Attributes: ``store_path``, ``signal_name``, ``finished`` (points finished in the store),
    ``total``.
    """

    def __init__(self, store_path: Path, signal_name: str, finished: int, total: int):
        self.store_path = Path(store_path).resolve()
        self.finished = finished
        self.total = total
        super().__init__(
            f"sweep interrupted by {signal_name}: {finished} of {total} points "
            f"finished are kept in {self.store_path}; run it again to resume",
            signal_name,
        )


class SweepError(RuntimeError):
    """The sweep could not go on (a worker process died); finished points are in the store."""


class _Reporter:
    """Counts recorded points; drives the rich progress bar (stderr) and the callback."""

    def __init__(
        self,
        total: int,
        done: int,
        failed: int,
        show: bool,
        callback: Callable[[SweepProgress], None] | None,
        label: str,
    ):
        self.total, self.done, self.failed = total, done, failed
        self.callback = callback
        self._bar = None
        if show:
            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[failed]} failed"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
            )
            self._task = self._bar.add_task(label, total=total, completed=done, failed=failed)

    def __enter__(self) -> _Reporter:
        if self._bar is not None:
            self._bar.start()
        if self.callback is not None:
            self.callback(SweepProgress(self.done, self.total, self.failed))
        return self

    def __exit__(self, *exc_info) -> None:
        if self._bar is not None:
            self._bar.stop()

    def advance(self, outcome: PointOutcome) -> None:
        self.done += 1
        self.failed += outcome.status == "failed"
        if self._bar is not None:
            self._bar.update(self._task, advance=1, failed=self.failed)
        if self.callback is not None:
            self.callback(
                SweepProgress(
                    self.done,
                    self.total,
                    self.failed,
                    outcome.key,
                    outcome.status,
                    outcome.duration,
                )
            )


# --------------------------------------------------------------------------------------------
# The runner


def _outcome_of(future: cf.Future, key: str) -> PointOutcome:
    """The outcome a finished future carries; an executor-level failure fails the point."""
    error = future.exception()
    if error is None:
        return future.result()
    text = "".join(traceback.format_exception(error))
    if isinstance(error, cf.BrokenExecutor):
        text = (
            "the worker process died while this point was running (this point, or one "
            "running beside it, crashed the process: out of memory, a segfault, an "
            "external kill), or the worker could not start (spawned workers re-import the "
            "main module: run from a file with an `if __name__ == '__main__':` guard, not "
            "from standard input)\n" + text
        )
    now = time.time()
    return PointOutcome(
        key=key,
        status="failed",
        results=None,
        error=text,
        started=now,
        finished=now,
        duration=0.0,
        worker="",
    )


def _drive(
    backend: _Backend,
    todo: list[tuple[str, dict]],
    function: str | Callable,
    store: SweepStore,
    reporter: _Reporter,
) -> None:
    """Keep ``backend.window()`` points in flight; record each outcome as it arrives."""
    queue = iter(todo)
    in_flight: dict[cf.Future, str] = {}
    exhausted = broken = False
    try:
        while True:
            while not exhausted and not broken and len(in_flight) < backend.window():
                item = next(queue, None)
                if item is None:
                    exhausted = True
                    break
                key, parameters = item
                try:
                    future = backend.executor.submit(
                        _run_point, function, key, parameters, backend.pin_environment
                    )
                except cf.BrokenExecutor:  # broke since the last look: the point stays pending
                    broken = True
                    break
                in_flight[future] = key
            if not in_flight:
                break
            finished, _ = cf.wait(in_flight, timeout=_POLL_INTERVAL, return_when=cf.FIRST_COMPLETED)
            for future in finished:
                key = in_flight.pop(future)
                broken |= isinstance(future.exception(), cf.BrokenExecutor)
                outcome = _outcome_of(future, key)
                store.record(outcome)
                reporter.advance(outcome)
        if broken:
            raise SweepError(
                "a worker process died, so the pool stopped; the points that "
                f"were running are marked failed in {store.path}; run again to "
                "continue (retry_failed=True retries them)"
            )
    except KeyboardInterrupt:
        # Keep what already came back, then drop the rest.
        for future in list(in_flight):
            if future.done() and not future.cancelled() and future.exception() is None:
                outcome = future.result()
                store.record(outcome)
                reporter.advance(outcome)
            else:
                future.cancel()
        raise
    except BaseException:
        for future in in_flight:
            future.cancel()
        raise


def _check_workers(workers: object) -> int:
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise InputError(
            "workers", workers, "must be an integer >= 0 (0 runs the points in this process)"
        )
    return workers


def run_sweep(
    grid: ParameterGrid | Mapping[str, object] | Iterable[Mapping[str, object]],
    function: str | PointFunction,
    store: SweepStore | str | os.PathLike,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    callback: Callable[[SweepProgress], None] | None = None,
) -> list[dict]:
    """Run every point of ``grid`` not yet finished in ``store``; return the sweep's table.

    Parameters
    ----------
    grid:
        A :class:`ParameterGrid` (or what its constructor accepts).
    function:
        The point function, ``parameters dict -> dict of results``: a module-level callable or
        an import path ``"package.module:function"``. Results must be JSON-compatible and
        finite (numpy scalars/arrays are converted); an exception, a NaN or a non-JSON value
        marks that point ``failed`` with the traceback text, and the sweep goes on. A store is
        tied to one function (by import path).
    store:
        A :class:`SweepStore` or a path to one (created if missing). Only this process writes
        it: workers return outcomes and the runner commits each in its own transaction as it
        arrives, so a killed sweep loses no finished point.
    workers:
        Local worker processes (``spawn`` context); ``workers=1`` is one worker process, so the
        computing environment is the same for any count. ``0`` runs the points in this process
        (same executor interface; handy for a debugger or a profiler, but not isolated: a crash
        in a point ends the sweep, finished points are still kept). Ignored with ``scheduler``.
    scheduler:
        Address of a dask.distributed scheduler (``"tcp://HOST:PORT"``): the points run on its
        workers through ``Client.get_executor()``, by the same code path. The workers must be
        able to import toughcal and ``function``; they never see the store.
    progress:
        Show a rich progress bar (points done / total, failures, elapsed, ETA) on stderr.
    retry_failed:
        Also re-run points that failed before (by default they are skipped, like finished ones).
    callback:
        Called with a :class:`SweepProgress` at the start and after each recorded point.

    Returns
    -------
    ``store.table(grid)``: one flat row per grid point in grid order (see
    :meth:`SweepStore.table`).

    Raises
    ------
    SweepInterrupted
        On SIGINT (Ctrl-C) or SIGTERM: no new submissions, pending points cancelled, running
        worker processes terminated, every finished point kept; the message names the store.
    SweepError
        When a worker process dies (the points it was running are marked failed).
    toughcal.validation.InputError
        For a bad grid, function, worker count, scheduler address or store.
    """
    if not isinstance(grid, ParameterGrid):
        grid = ParameterGrid(grid)
    function_path, target = resolve_function(function)
    payload = function if isinstance(function, str) else target
    workers = _check_workers(workers)
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise InputError(
            "scheduler", scheduler, "must be a dask scheduler address such as tcp://HOST:PORT"
        )
    owned = not isinstance(store, SweepStore)
    if owned:
        store = SweepStore(store)
    try:
        with store.coordinator():
            store.claim_function(function_path)
            store.register(grid)
            statuses = store.statuses()
            skipped = {"finished"} if retry_failed else {"finished", "failed"}
            todo = [
                (key, point)
                for key, point in zip(grid.point_keys, grid, strict=True)
                if statuses[key] not in skipped
            ]
            failed_before = sum(
                statuses[key] == "failed" for key in grid.point_keys if not retry_failed
            )
            total = len(grid)
            try:
                with (
                    _Reporter(
                        total,
                        total - len(todo),
                        failed_before,
                        progress,
                        callback,
                        f"sweep {store.path.name}",
                    ) as reporter,
                    terminate_as_interrupt(),
                ):
                    if todo:
                        with _backend(workers, scheduler) as backend:
                            _drive(backend, todo, payload, store, reporter)
            except KeyboardInterrupt as error:
                name = signal_name(error)
                statuses = store.statuses()
                finished = sum(statuses.get(key) == "finished" for key in grid.point_keys)
                raise SweepInterrupted(store.path, name, finished, total) from error
        return store.table(grid)
    finally:
        if owned:
            store.close()
