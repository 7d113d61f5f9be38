"""Numba versions of the edge-sum kernel (optional: used when numba imports).

Same formula, branches and conventions as :func:`toughcal.elasticity.kernels.edge_factor`; the
tests check the two against each other. Compiled lazily on first use and cached on disk.
"""

from __future__ import annotations

import math

import numpy as np

try:  # numba is an optional ("fast") dependency
    import numba
except ImportError:  # pragma: no cover - exercised only without the extra
    numba = None

__all__ = ["AVAILABLE", "factor_matrix", "factor_pairs", "grid_near_values"]

AVAILABLE = numba is not None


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


if AVAILABLE:
    _grid_near_values = numba.njit(cache=True, parallel=True)(_grid_near_values)
    _edge_term = numba.njit(cache=True, error_model="numpy", inline="always")(_edge_term)
    _factor_matrix = numba.njit(cache=True, parallel=True, error_model="numpy")(_factor_matrix)
    _factor_pairs = numba.njit(cache=True, parallel=True, error_model="numpy")(_factor_pairs)


def factor_matrix(targets, starts, ends, counts) -> np.ndarray:
    """(m, n) G[i, j]: targets (m, 2), cells as padded edges (n, c, 2) with counts (n,)."""
    out = np.empty((targets.shape[0], starts.shape[0]))
    _factor_matrix(
        np.ascontiguousarray(targets, dtype=np.float64),
        np.ascontiguousarray(starts, dtype=np.float64),
        np.ascontiguousarray(ends, dtype=np.float64),
        np.ascontiguousarray(counts, dtype=np.int64),
        out,
    )
    return out


def factor_pairs(targets, starts, ends, counts, rows, cols) -> np.ndarray:
    """G(targets[rows[p]]; cell cols[p]) for index pairs p (sparse near-field entries)."""
    out = np.empty(rows.shape[0])
    _factor_pairs(
        np.ascontiguousarray(targets, dtype=np.float64),
        np.ascontiguousarray(starts, dtype=np.float64),
        np.ascontiguousarray(ends, dtype=np.float64),
        np.ascontiguousarray(counts, dtype=np.int64),
        np.ascontiguousarray(rows, dtype=np.int64),
        np.ascontiguousarray(cols, dtype=np.int64),
        out,
    )
    return out


def grid_near_values(indptr, cols, base, interpolation, projection, table, centre, order, reach):
    """Grid approximation I_i^T K P_j of near pairs in CSR order (see precorrected.py)."""
    out = np.empty(cols.shape[0])
    _grid_near_values(
        np.ascontiguousarray(indptr, dtype=np.int64),
        np.ascontiguousarray(cols, dtype=np.int64),
        np.ascontiguousarray(base, dtype=np.int64),
        np.ascontiguousarray(interpolation, dtype=np.float64),
        np.ascontiguousarray(projection, dtype=np.float64),
        np.ascontiguousarray(table, dtype=np.float64),
        int(centre[0]),
        int(centre[1]),
        int(order),
        int(reach),
        out,
    )
    return out
