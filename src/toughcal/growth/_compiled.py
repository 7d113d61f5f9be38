"""Numba version of the fluid model's dense Jacobian blocks (optional: used when numba imports).

``jacobian_block`` writes ``J[rows, cols] = dt (L_k C[:, cols] + S[:, cols])[rows] + diag(A)``
for sets of cells of the break order: the local block of the stale tip cells that
:class:`toughcal.growth.hydraulic_solver.NewtonSolver` assembles with SciPy when numba is missing
(``_local_block``: a sparse x dense product on C[:, T], the entries of S added, the scaling, the
diagonal). The kernel does the same floating-point operations in the same order for every entry,
so the two agree bit for bit (tests/test_hydraulic.py checks it), and writes the result straight
in the dtype and memory order asked for, without copies. (It was written for the dense float32
factors of J, 11-14 ms instead of about 70 ms a full block at n = 1 764; the near-field sparse
factors replaced those, BENCHMARKS.md, issue 19.)
"""

from __future__ import annotations

import functools

import numpy as np

from toughcal._runtime import numba_available as available
from toughcal._runtime import numba_module

__all__ = ["available", "jacobian_block"]

#: Rows accumulated at a time before they are written (contiguous runs in a Fortran-ordered out).
_ROW_BLOCK = 16


def _jacobian_block(
    indptr, indices, data, s_indptr, s_indices, s_data, source, rows, where, dt, areas, out, fortran
):
    # Row p of the block is cell i = rows[p]; column c of J lands in column where[c] (-1: not in
    # the block); source[m, :] = C[m, the block's columns].
    ncols = source.shape[1]
    accumulator = np.zeros((_ROW_BLOCK, ncols))
    for start in range(0, rows.shape[0], _ROW_BLOCK):
        stop = min(start + _ROW_BLOCK, rows.shape[0])
        for p in range(start, stop):
            i = rows[p]
            row = accumulator[p - start]
            for j in range(ncols):
                row[j] = 0.0
            # (L_k C)[i, cols]: the stored entries of row i in order, as SciPy's csr_matvecs.
            for k in range(indptr[i], indptr[i + 1]):
                row += data[k] * source[indices[k]]
            for k in range(s_indptr[i], s_indptr[i + 1]):
                column = where[s_indices[k]]
                if column >= 0:
                    row[column] += s_data[k]
            for j in range(ncols):
                row[j] *= dt
            if where[i] >= 0:
                row[where[i]] += areas[i]
        if fortran:  # runs of rows are contiguous per column
            for j in range(ncols):
                for p in range(start, stop):
                    out[p, j] = accumulator[p - start, j]
        else:
            for p in range(start, stop):
                out[p, :] = accumulator[p - start]


@functools.cache
def _compile() -> None:
    """Import numba and replace the kernel by its numba version (once)."""
    global _jacobian_block
    _jacobian_block = numba_module().njit(cache=True)(_jacobian_block)


def jacobian_block(laplacian, sensitivity, source, dt, areas, rows, columns, dtype, order):
    """J[rows, columns] as a new array of ``dtype`` in memory ``order`` ('C' or 'F').

    ``rows``, ``columns``: cell indices (break order); ``source`` = C[:, columns] (any strides with
    contiguous rows: a view of the broken set's C for a range of columns); ``laplacian`` and
    ``sensitivity`` CSR with sorted indices."""
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    columns = np.asarray(columns, dtype=np.int64)
    where = np.full(source.shape[0], -1, dtype=np.int64)
    where[columns] = np.arange(columns.size)
    out = np.empty((rows.size, columns.size), dtype=dtype, order=order)
    _compile()
    _jacobian_block(
        laplacian.indptr,
        laplacian.indices,
        laplacian.data,
        sensitivity.indptr,
        sensitivity.indices,
        sensitivity.data,
        source,
        rows,
        where,
        float(dt),
        areas,
        out,
        order == "F",
    )
    return out
