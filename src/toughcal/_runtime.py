"""One-thread sections: BLAS (threadpoolctl) and numba kernels together.

The growth models are long sequences of small memory-bound operations (triangular sweeps, kernel
blocks of a few thousand entries). Thread pools only add start-up cost and contention there —
measured: a 2 x 2000 kernel block takes 0.7 ms on one numba thread and 19 ms on the default pool
when the two cores are shared — and one thread keeps results bit-for-bit reproducible.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

from threadpoolctl import threadpool_limits

__all__ = [
    "COORDINATOR_SIGNALS",
    "numba_available",
    "numba_module",
    "Interrupted",
    "TerminationRequest",
    "signal_name",
    "THREAD_LIMIT_VARIABLES",
    "initialise_worker_process",
    "pin_thread_environment",
    "defer_signals",
    "single_threaded",
    "terminate_as_interrupt",
]


#: Open :func:`single_threaded` sections (numba loaded inside one starts on one thread).
_single_threaded_sections = [0]


@functools.cache
def numba_module():
    """numba, imported on the first call (None without the optional extra, or when it is
    installed but does not import, as after an upgrade of numpy it does not support yet: the
    kernels' NumPy and SciPy paths run then).

    The compiled kernels (``toughcal.elasticity._compiled``, ``toughcal.growth._compiled``) call
    this when they first run, so a command that needs none (toughness growth on a square grid,
    ``--help``) does not pay numba's import, 0.3 s of a 1.6 s start-up here. Loaded inside a
    :func:`single_threaded` section, it starts on one thread like the rest of the section.
    """
    try:
        import numba  # optional extra (fast), imported on first use: 0.3 s of start-up
    except ImportError:  # numba is an optional extra (tests/test_reliability.py runs without it)
        return None
    if _single_threaded_sections[0]:
        numba.set_num_threads(1)
    return numba


def numba_available() -> bool:
    """Whether numba imports (it is imported by this call, once: the kernels are about to run)."""
    return numba_module() is not None


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with one thread in every native pool (BLAS, OpenMP: threadpoolctl) and one
    numba thread, restored afterwards. The one place toughcal pins threads in-process. numba
    is not imported for this: if it loads within the block (:func:`numba_module`), it starts on
    one thread and gets its default pool size back at the end."""
    numba = sys.modules.get("numba")
    previous = numba.get_num_threads() if numba is not None else None
    with threadpool_limits(limits=1):
        if numba is not None:
            numba.set_num_threads(1)
        _single_threaded_sections[0] += 1
        try:
            yield
        finally:
            _single_threaded_sections[0] -= 1
            numba = sys.modules.get("numba")
            if numba is not None and (previous is not None or not _single_threaded_sections[0]):
                numba.set_num_threads(
                    previous if previous is not None else numba.config.NUMBA_NUM_THREADS
                )


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT (Ctrl-C) or SIGTERM whose finished work is kept.

    A ``KeyboardInterrupt``, so code that does not know it still stops. ``signal_name`` is
    ``"SIGINT"`` or ``"SIGTERM"``; the sweep and the study subclass it with what they kept.
    """

    def __init__(self, message: str, signal_name: str):
        self.signal_name = signal_name
        super().__init__(message)


class TerminationRequest(KeyboardInterrupt):
    """Raised by the SIGTERM handler of :func:`terminate_as_interrupt`: SIGTERM takes the
    Ctrl-C path, and ``signal_name(error)`` tells the two apart."""


def signal_name(error: BaseException) -> str:
    """``"SIGTERM"`` for a :class:`TerminationRequest` (or an interrupt raised from one),
    ``"SIGINT"`` for any other ``KeyboardInterrupt``."""
    if isinstance(error, Interrupted):
        return error.signal_name
    return "SIGTERM" if isinstance(error, TerminationRequest) else "SIGINT"


@contextlib.contextmanager
def terminate_as_interrupt(received: list[int] | None = None) -> Iterator[None]:
    """SIGTERM (batch schedulers, ``kill``) ends the block like Ctrl-C, by raising
    :class:`TerminationRequest`: drivers stop between events and keep what they finished. The
    signal number is appended to ``received`` when given. Outside the main thread (no signal
    handlers there) this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if received is not None:
            received.append(signum)
        raise TerminationRequest()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


@contextlib.contextmanager
def defer_signals(received: list[int]) -> Iterator[None]:
    """Ctrl-C and SIGTERM inside the block are only recorded (their numbers appended to
    ``received``), not raised: for the work after a run has finished (its summary and outputs),
    which an interrupt would otherwise throw away with the finished run. Outside the main
    thread this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        received.append(signum)

    numbers = (signal.SIGINT, signal.SIGTERM)
    previous = {number: signal.signal(number, handler) for number in numbers}
    try:
        yield
    finally:
        for number, handler_before in previous.items():
            signal.signal(number, handler_before if handler_before is not None else signal.SIG_DFL)


#: Environment variables set to "1" in every worker process before any numeric library loads.
THREAD_LIMIT_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)


def pin_thread_environment() -> None:
    """Set every variable of :data:`THREAD_LIMIT_VARIABLES` to "1".

    numba reads NUMBA_NUM_THREADS when it is imported and its compiler re-reads the environment
    at every compilation, refusing a changed value once its thread pool runs ("Cannot set
    NUMBA_NUM_THREADS to a different value once the threads have been launched"). A worker's
    initializer may come after numba was imported (the initializer's own module imports the
    library), and a kernel may be compiled on first use after the pool started: so numba's
    configuration is re-read here, while its pool is not running yet; if it already runs, the
    variable is left at the pool's size instead.
    """
    for variable in THREAD_LIMIT_VARIABLES:
        os.environ[variable] = "1"
    numba = sys.modules.get("numba")
    if numba is not None:
        try:
            numba.core.config.reload_config()
        except RuntimeError:  # the pool already runs: keep the value it was started with
            os.environ["NUMBA_NUM_THREADS"] = str(numba.core.config.NUMBA_NUM_THREADS)


#: Seconds between two checks, in a local worker process, that its coordinator is alive.
_PARENT_CHECK_INTERVAL = 0.5


def _exit_when_orphaned(parent: int) -> None:
    while True:
        time.sleep(_PARENT_CHECK_INTERVAL)
        if os.getppid() != parent:  # re-parented: the coordinator died (e.g. SIGKILL)
            os._exit(1)


#: The signals the coordinator handles for its workers (see initialise_worker_process).
COORDINATOR_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def initialise_worker_process(coordinator: int) -> None:
    """Process-pool initializer: one BLAS thread; signals and lifetime owned by the coordinator.

    Runs before the point function's module (and numpy) is imported in the fresh spawned
    process, so the environment variables take effect when the libraries load. SIGINT (a
    terminal's Ctrl-C reaches the whole process group) and SIGTERM (a batch system's cancel
    does too) are ignored: the coordinator receives them, records what is done and kills its
    workers. A watchdog thread ends the worker within a second if the coordinator is killed
    outright, so a SIGKILLed sweep leaves no orphan processes behind.
    """
    pin_thread_environment()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # Started with both blocked (_ProcessBackend): one that arrived meanwhile is discarded now.
    signal.pthread_sigmask(signal.SIG_UNBLOCK, COORDINATOR_SIGNALS)
    if os.getppid() != coordinator:  # the coordinator died while this process started
        os._exit(1)
    threading.Thread(
        target=_exit_when_orphaned,
        args=(coordinator,),
        daemon=True,
        name="toughcal-orphan-watchdog",
    ).start()
