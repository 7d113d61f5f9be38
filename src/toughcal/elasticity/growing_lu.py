"""An LU factorisation that grows by bordering (toughness-dominated growth and the block model).

:class:`IncrementalLU` extends the factors of an n x n matrix by k rows and columns at O(n^2 k)
cost instead of a fresh O(n^3) factorisation: the exact factor of a growing principal sub-matrix
C[B, B], without pivoting (stable for the M-matrices below), in float64 with L^{-1} 1 kept for the
unit-pressure solve; symmetric matrices store U only. (The fluid-driven model's preconditioner is
a sparse factor of the near-field Jacobian, :mod:`toughcal.growth.hydraulic_solver`.)

Incremental LU factors of a growing principal sub-matrix C[B, B].

A fracture only grows: the broken set B gains cells and never loses them. The factors of
C[B, B] therefore grow by bordering (new rows of L, new columns of U) at O(n^2 k) cost for k new
cells, instead of O(n^3) for a fresh factorisation, and every event's solve costs two
triangular sweeps.

No pivoting is needed: the displacement-discontinuity collocation matrix restricted to any cell
set is a Z-matrix (self influence > 0, every other influence < 0: an opening pulls its
neighbours' traction down) with positive row sums (a uniform opening over a region needs a
positive traction everywhere in it), hence a non-singular M-matrix, for which Gaussian elimination
without pivoting is stable. Each new pivot is checked: a non-positive pivot means the matrix is
not of that class and raises :class:`~toughcal.validation.SolverError`.

For a symmetric matrix only ``U`` is stored (``L = U^T D^{-1}``, D the diagonal of U).
Storage is one pre-allocated (capacity, capacity) array per factor, doubled when full; the
triangular sweeps run block by block so that the off-diagonal work is BLAS on views (no copies).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from toughcal.validation import SolverError

__all__ = ["IncrementalLU"]

_BLOCK = 256


class IncrementalLU:
    """LU factors of ``C[B, B]`` for an index set B that grows by appending.

    Parameters
    ----------
    symmetric:
        The matrix is symmetric (uniform grids): store only U and use L = U^T D^-1.
    capacity:
        Initial number of rows reserved; doubled when exceeded.
    """

    def __init__(self, symmetric: bool, capacity: int = 512):
        self.symmetric = bool(symmetric)
        self.size = 0
        self._capacity = max(int(capacity), 16)
        self._upper = np.zeros((self._capacity, self._capacity))
        self._lower = None if self.symmetric else np.zeros((self._capacity, self._capacity))
        # L^{-1} 1, kept up to date by every extension, so that C x = 1 costs one sweep.
        self._forward_ones = np.zeros(0)

    # ------------------------------------------------------------------ storage
    def _reserve(self, size: int) -> None:
        if size <= self._capacity:
            return
        capacity = self._capacity
        while capacity < size:
            capacity *= 2
        n = self.size
        upper = np.zeros((capacity, capacity))
        upper[:n, :n] = self._upper[:n, :n]
        self._upper = upper
        if self._lower is not None:
            lower = np.zeros((capacity, capacity))
            lower[:n, :n] = self._lower[:n, :n]
            self._lower = lower
        self._capacity = capacity

    @property
    def nbytes(self) -> int:
        total = self._upper.nbytes
        if self._lower is not None:
            total += self._lower.nbytes
        return total

    # ------------------------------------------------------------------ sweeps
    @staticmethod
    def _forward_sweep(rhs: np.ndarray, n: int, off_diagonal, solve_diagonal) -> np.ndarray:
        """Blocked forward substitution: ``off_diagonal(start, stop)`` is the block of rows
        start:stop left of the diagonal, ``solve_diagonal(start, stop, b)`` solves with the
        diagonal block (views, no copies of the factors)."""
        z = np.array(rhs, dtype=float, copy=True)
        for start in range(0, n, _BLOCK):
            stop = min(start + _BLOCK, n)
            if start:
                z[start:stop] -= off_diagonal(start, stop) @ z[:start]
            z[start:stop] = solve_diagonal(start, stop, z[start:stop])
        return z

    def _forward_upper_transpose(self, rhs: np.ndarray, n: int) -> np.ndarray:
        """Solve U[:n,:n]^T z = rhs (lower triangular system), rhs of shape (n,) or (n, k)."""
        upper = self._upper
        return self._forward_sweep(
            rhs,
            n,
            lambda start, stop: upper[:start, start:stop].T,
            lambda start, stop, b: solve_triangular(
                upper[start:stop, start:stop], b, trans="T", lower=False, check_finite=False
            ),
        )

    def _forward_lower(self, rhs: np.ndarray, n: int) -> np.ndarray:
        """Solve L[:n,:n] y = rhs, L unit lower triangular."""
        lower = self._lower
        return self._forward_sweep(
            rhs,
            n,
            lambda start, stop: lower[start:stop, :start],
            lambda start, stop, b: solve_triangular(
                lower[start:stop, start:stop],
                b,
                lower=True,
                unit_diagonal=True,
                check_finite=False,
            ),
        )

    def _backward_upper(self, rhs: np.ndarray, n: int) -> np.ndarray:
        """Solve U[:n,:n] x = rhs."""
        x = np.array(rhs, dtype=float, copy=True)
        upper = self._upper
        starts = list(range(0, n, _BLOCK))
        for start in reversed(starts):
            stop = min(start + _BLOCK, n)
            x[start:stop] = solve_triangular(
                upper[start:stop, start:stop], x[start:stop], lower=False, check_finite=False
            )
            if start:
                x[:start] -= upper[:start, start:stop] @ x[start:stop]
        return x

    def _apply_lower_inverse(self, rhs: np.ndarray, n: int) -> np.ndarray:
        """L^{-1} rhs for the leading n x n block (symmetric: L^{-1} = D U^{-T})."""
        if self.symmetric:
            diagonal = np.diagonal(self._upper)[:n]
            z = self._forward_upper_transpose(rhs, n)
            return z * (diagonal if z.ndim == 1 else diagonal[:, None])
        return self._forward_lower(rhs, n)

    # ------------------------------------------------------------------ public
    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve C[B, B] x = rhs for the current set B (rhs of shape (n,) or (n, k))."""
        n = self.size
        rhs = np.asarray(rhs, dtype=float)
        if rhs.shape[0] != n:
            raise ValueError(f"right-hand side has {rhs.shape[0]} rows, the factor has {n}")
        if n == 0:
            return rhs.copy()
        return self._backward_upper(self._apply_lower_inverse(rhs, n), n)

    def solve_ones(self) -> np.ndarray:
        """Solve C[B, B] x = 1 (the unit-pressure problem) with one backward sweep."""
        if self.size == 0:
            return np.zeros(0)
        return self._backward_upper(self._forward_ones, self.size)

    def extend(
        self,
        column_block: np.ndarray | None,
        row_block: np.ndarray | None,
        corner_block: np.ndarray,
    ) -> None:
        """Append k indices: ``column_block`` = C[B, K] (n, k), ``row_block`` = C[K, B] (k, n),
        ``corner_block`` = C[K, K] (k, k). For a symmetric factor ``row_block`` is ignored."""
        corner = np.array(corner_block, dtype=float, copy=True)
        k = corner.shape[0]
        if corner.shape != (k, k) or k == 0:
            raise ValueError("corner_block must be a non-empty square matrix")
        n = self.size
        self._reserve(n + k)
        if n:
            column = np.asarray(column_block, dtype=float)
            upper_border = self._apply_lower_inverse(column, n)  # U12 = L11^{-1} A12
            if self.symmetric:
                diagonal = np.diagonal(self._upper)[:n]
                lower_border = (upper_border / diagonal[:, None]).T  # L21 = U12^T D^{-1}
            else:
                row = np.asarray(row_block, dtype=float)
                # L21 U11 = A21  <=>  U11^T L21^T = A21^T
                lower_border = self._forward_upper_transpose(row.T, n).T
            corner -= lower_border @ upper_border
            ones_border = np.ones(k) - lower_border @ self._forward_ones
            self._upper[:n, n : n + k] = upper_border
            if not self.symmetric:
                self._lower[n : n + k, :n] = lower_border
        else:
            ones_border = np.ones(k)
        lower_corner, upper_corner = _unpivoted_lu(corner, n)
        self._upper[n : n + k, n : n + k] = upper_corner
        if not self.symmetric:
            self._lower[n : n + k, n : n + k] = lower_corner
        forward = solve_triangular(
            lower_corner, ones_border, lower=True, unit_diagonal=True, check_finite=False
        )
        self._forward_ones = np.concatenate((self._forward_ones, forward))
        self.size = n + k


def _unpivoted_lu(matrix: np.ndarray, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """Doolittle LU without pivoting of a small Schur complement; pivots must stay positive."""
    k = matrix.shape[0]
    upper = matrix.copy()
    lower = np.eye(k)
    scale = np.max(np.abs(np.diagonal(matrix))) if k else 1.0
    for i in range(k):
        pivot = upper[i, i]
        if not pivot > 1e-13 * scale:
            raise SolverError(
                f"non-positive pivot {pivot:.3e} at row {offset + i} of the incremental LU "
                "factorisation: the influence matrix is not an M-matrix on this cell set "
                "(overlapping or inverted cells?)"
            )
        if i + 1 < k:
            factors = upper[i + 1 :, i] / pivot
            lower[i + 1 :, i] = factors
            upper[i + 1 :, i:] -= np.outer(factors, upper[i, i:])
            upper[i + 1 :, i] = 0.0
    return lower, upper
