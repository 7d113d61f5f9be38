"""Numba versions of the edge-sum kernel (optional: used when numba is installed).

Same formula, branches and conventions as :func:`toughcal.elasticity.kernels.edge_factor`; the
tests check the two against each other. numba is imported and the kernels compiled on first use
(:func:`_compile`; compilations are cached on disk), so importing this module costs nothing.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from toughcal._runtime import numba_available as available
from toughcal._runtime import numba_module

__all__ = ["available", "factor_matrix", "factor_pairs", "grid_near_values"]

#: The numba module once :func:`_compile` ran (the kernels' ``numba.prange`` resolves to it).
numba = None


def _edge_term(px, py, ax, ay, bx, by):
    ex = bx - ax
    ey = by - ay
    length = math.sqrt(ex * ex + ey * ey)
    if length == 0.0:
        return 0.0
    tx = ex / length
    ty = ey / length
    rx = ax - px
    ry = ay - py
    h = rx * ty - ry * tx
    s1 = rx * tx + ry * ty
    s2 = s1 + length
    r1 = math.sqrt(h * h + s1 * s1)
    r2 = math.sqrt(h * h + s2 * s2)
    if s1 * s2 > 0.0:
        return h * (s2 * s2 - s1 * s1) / (r1 * r2 * (s2 * r1 + s1 * r2))
    return (s2 / r2 - s1 / r1) / h


def _factor_matrix(targets, starts, ends, counts, out):
    n_targets = targets.shape[0]
    n_cells = starts.shape[0]
    for i in numba.prange(n_targets):
        px = targets[i, 0]
        py = targets[i, 1]
        for j in range(n_cells):
            total = 0.0
            for k in range(counts[j]):
                total += _edge_term(
                    px, py, starts[j, k, 0], starts[j, k, 1], ends[j, k, 0], ends[j, k, 1]
                )
            out[i, j] = total


def _factor_pairs(targets, starts, ends, counts, rows, cols, out):
    for p in numba.prange(rows.shape[0]):
        i = rows[p]
        j = cols[p]
        px = targets[i, 0]
        py = targets[i, 1]
        total = 0.0
        for k in range(counts[j]):
            total += _edge_term(
                px, py, starts[j, k, 0], starts[j, k, 1], ends[j, k, 0], ends[j, k, 1]
            )
        out[p] = total


def _grid_near_values(
    indptr, cols, base, interpolation, projection, table, cx, cy, order, reach, out
):
    # For each target i: V[u, v] = sum_a I_i[a] K(a - (u - reach, v - reach)) over the window of
    # source-node offsets from i's stencil origin, then for each near j: sum_b P_j[b] V[...].
    width = 2 * reach + order
    n_targets = indptr.shape[0] - 1
    for i in numba.prange(n_targets):
        window = np.zeros((width, width))
        for u in range(width):
            du = u - reach
            for v in range(width):
                dv = v - reach
                total = 0.0
                for ax in range(order):
                    for ay in range(order):
                        total += (
                            interpolation[i, ax * order + ay] * table[cx + ax - du, cy + ay - dv]
                        )
                window[u, v] = total
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            ox = base[j, 0] - base[i, 0] + reach
            oy = base[j, 1] - base[i, 1] + reach
            total = 0.0
            for bx in range(order):
                for by in range(order):
                    total += projection[j, bx * order + by] * window[ox + bx, oy + by]
            out[k] = total


@functools.cache
def _compile() -> None:
    """Import numba and replace the kernels by their numba versions (once; numba resolves a
    kernel's globals, ``numba.prange`` and the inlined ``_edge_term``, when it compiles)."""
    global numba, _grid_near_values, _edge_term, _factor_matrix, _factor_pairs
    numba = numba_module()
    _grid_near_values = numba.njit(cache=True, parallel=True)(_grid_near_values)
    _edge_term = numba.njit(cache=True, error_model="numpy", inline="always")(_edge_term)
    _factor_matrix = numba.njit(cache=True, parallel=True, error_model="numpy")(_factor_matrix)
    _factor_pairs = numba.njit(cache=True, parallel=True, error_model="numpy")(_factor_pairs)


def _reals(*arrays) -> list[np.ndarray]:
    """The arrays as the kernels take them: C-contiguous float64."""
    return [np.ascontiguousarray(array, dtype=np.float64) for array in arrays]


def _indices(*arrays) -> list[np.ndarray]:
    """The arrays as the kernels take them: C-contiguous int64."""
    return [np.ascontiguousarray(array, dtype=np.int64) for array in arrays]


def _edges(targets, starts, ends, counts) -> list[np.ndarray]:
    """Target points, padded cell edges (starts, ends) and edge counts for the kernels."""
    return [*_reals(targets, starts, ends), *_indices(counts)]


def factor_matrix(targets, starts, ends, counts) -> np.ndarray:
    """(m, n) G[i, j]: targets (m, 2), cells as padded edges (n, c, 2) with counts (n,)."""
    _compile()
    out = np.empty((targets.shape[0], starts.shape[0]))
    _factor_matrix(*_edges(targets, starts, ends, counts), out)
    return out


def factor_pairs(targets, starts, ends, counts, rows, cols) -> np.ndarray:
    """G(targets[rows[p]]; cell cols[p]) for index pairs p (sparse near-field entries)."""
    _compile()
    out = np.empty(rows.shape[0])
    _factor_pairs(*_edges(targets, starts, ends, counts), *_indices(rows, cols), out)
    return out


def grid_near_values(indptr, cols, base, interpolation, projection, table, centre, order, reach):
    """Grid approximation I_i^T K P_j of near pairs in CSR order (see precorrected.py)."""
    _compile()
    out = np.empty(cols.shape[0])
    _grid_near_values(
        *_indices(indptr, cols, base),
        *_reals(interpolation, projection, table),
        int(centre[0]),
        int(centre[1]),
        int(order),
        int(reach),
        out,
    )
    return out
