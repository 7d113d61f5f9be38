"""One-thread sections: BLAS (threadpoolctl) and numba kernels together.

The growth models are long sequences of small memory-bound operations (triangular sweeps, kernel
blocks of a few thousand entries). Thread pools only add start-up cost and contention there —
measured: a 2 x 2000 kernel block takes 0.7 ms on one numba thread and 19 ms on the default pool
when the two cores are shared — and one thread keeps results bit-for-bit reproducible.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from threadpoolctl import threadpool_limits

__all__ = ["single_threaded"]


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with one BLAS thread and one numba thread (restored afterwards)."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is an optional extra
        numba = None
    previous = numba.get_num_threads() if numba is not None else None
    with threadpool_limits(limits=1, user_api="blas"):
        if numba is not None:
            numba.set_num_threads(1)
        try:
            yield
        finally:
            if numba is not None:
                numba.set_num_threads(previous)
