"""Numba version of the fluid model's dense Jacobian assembly (optional: used when numba imports).

``jacobian_block`` writes ``J[rows, cols] = dt (L_k C[:, cols] + S[:, cols])[rows] + diag(A)``
for contiguous ranges of the break order, the block that
:meth:`toughcal.growth.hydraulic_solver.NewtonSolver._dense` assembles with SciPy (a sparse x
dense product on a contiguous copy of C, the entries of S added in place, the scaling, the
diagonal; then, for a factor, a cast to a Fortran-ordered float32 copy). The kernel does the same
floating-point operations in the same order for every entry, so the two agree bit for bit (the
tests check it), and writes the result straight in the dtype and memory order the LU wants,
without the copies: 20 ms instead of 72 ms for a full block at n = 1 764 here (BENCHMARKS.md).
"""

from __future__ import annotations

import numpy as np

try:  # numba is an optional ("fast") dependency
    import numba
except ImportError:  # pragma: no cover - exercised only without the extra
    numba = None

__all__ = ["AVAILABLE", "jacobian_block"]

AVAILABLE = numba is not None

#: Rows accumulated at a time before they are written (contiguous runs in a Fortran-ordered out).
_ROW_BLOCK = 16


def _jacobian_block(
    indptr,
    indices,
    data,
    s_indptr,
    s_indices,
    s_data,
    matrix,
    row0,
    row1,
    col0,
    col1,
    dt,
    areas,
    out,
):
    ncols = col1 - col0
    accumulator = np.zeros((_ROW_BLOCK, ncols))
    for start in range(row0, row1, _ROW_BLOCK):
        stop = min(start + _ROW_BLOCK, row1)
        for i in range(start, stop):
            row = accumulator[i - start]
            for j in range(ncols):
                row[j] = 0.0
            # (L_k C)[i, cols]: the stored entries of row i in order, as SciPy's csr_matvecs.
            for k in range(indptr[i], indptr[i + 1]):
                weight = data[k]
                source = matrix[indices[k]]
                for j in range(ncols):
                    row[j] += weight * source[col0 + j]
            for k in range(s_indptr[i], s_indptr[i + 1]):
                column = s_indices[k]
                if col0 <= column < col1:
                    row[column - col0] += s_data[k]
            for j in range(ncols):
                row[j] *= dt
            if col0 <= i < col1:
                row[i - col0] += areas[i]
        for j in range(ncols):
            for i in range(start, stop):
                out[i - row0, j] = accumulator[i - start, j]


if AVAILABLE:
    _jacobian_block = numba.njit(cache=True)(_jacobian_block)


def jacobian_block(laplacian, sensitivity, matrix, dt, areas, rows, cols, dtype, order):
    """J[rows, cols] (``rows``, ``cols``: slices of the break order) as a new array of ``dtype``
    in memory ``order`` ('C' or 'F'); ``laplacian`` and ``sensitivity`` are CSR with sorted
    indices, ``matrix`` C[B, B] (any strides with contiguous rows)."""
    n = matrix.shape[0]
    row0, row1, _ = rows.indices(n)
    col0, col1, _ = cols.indices(n)
    out = np.empty((row1 - row0, col1 - col0), dtype=dtype, order=order)
    _jacobian_block(
        laplacian.indptr,
        laplacian.indices,
        laplacian.data,
        sensitivity.indptr,
        sensitivity.indices,
        sensitivity.data,
        matrix,
        row0,
        row1,
        col0,
        col1,
        float(dt),
        areas,
        out,
    )
    return out
