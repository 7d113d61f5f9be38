"""LU factorisations that grow by bordering, for the two growth models.

Both extend the factors of an n x n matrix by k rows and columns at O(n^2 k) cost instead of a
fresh O(n^3) factorisation, but they keep different promises, so they are two classes:

- :class:`IncrementalLU` (toughness-dominated growth and the block model): the exact factor of a
  growing principal sub-matrix C[B, B], without pivoting (stable for the M-matrices below), in
  float64 with L^{-1} 1 kept for the unit-pressure solve; symmetric matrices store U only.
- :class:`BorderedLU` (the fluid-driven model): a pivoted factor of a general matrix used as a
  GMRES preconditioner that may be stale, pivoting restricted to the new block, float32 allowed.

IncrementalLU: incremental LU factors of a growing principal sub-matrix C[B, B].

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
from scipy.linalg import lapack, solve_triangular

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


# -- BorderedLU ---------------------------------------------------------------------------------
# A pivoted LU factorisation of a general square matrix that grows by bordering.
#
# ``BorderedLU`` factorises ``M`` (n x n) with LAPACK (``getrf``, partial pivoting) and, when k
# rows and columns are appended, extends the factors without refactorising::
#
#     [[M11, M12],     rows permuted:   [[L11,  0 ],   [[U11, U12],
#      [M21, M22]]  ->                   [L21, L22]] x  [ 0,  U22]]
#
# with ``U12 = L11^{-1} P1 M12``, ``L21 = P2 M21 U11^{-1}`` and the Schur complement
# ``M22 - M21 U11^{-1} L11^{-1} P1 M12 = P2^T L22 U22`` factorised by ``getrf`` (pivoting within
# the new block only). The extension costs O(n^2 k) instead of O(n^3); a solve costs O(n^2).
#
# The hydraulic driver uses it as a preconditioner that is allowed to be stale (its blocks come
# from Jacobians of different moments), so pivoting restricted to blocks is enough: GMRES absorbs
# the difference, and a refactorisation restores a fresh factor when it stops being good.
#
# ``dtype=np.float32`` halves the memory traffic of every solve and extension and the time of the
# factorisation; a preconditioner needs no more (its error is absorbed by the Krylov method).
#
# Storage: L (unit lower, diagonal implied) and U packed in one Fortran-ordered (n, n) array and
# the row permutation ``perm`` (``M[perm] = L U``). The array is exactly n x n, reallocated on each
# extension (an O(n^2) copy, cheaper than the triangular work of the extension itself), so that a
# solve is one LAPACK ``getrs`` call and the border sweeps are single ``trsm`` calls, with no
# copies of sub-blocks.


def _lapack_lu(matrix: np.ndarray, dtype) -> tuple[np.ndarray, np.ndarray]:
    """(packed LU in Fortran order, row permutation perm with matrix[perm] = L U) by getrf."""
    getrf = lapack.sgetrf if dtype == np.float32 else lapack.dgetrf
    packed, pivots, info = getrf(np.asfortranarray(matrix, dtype=dtype), overwrite_a=True)
    if info > 0:
        raise SolverError(f"singular matrix in the LU factorisation (zero pivot at row {info - 1})")
    if info < 0:  # pragma: no cover - a LAPACK argument error
        raise SolverError(f"dgetrf argument error {info}")
    permutation = np.arange(matrix.shape[0])
    for row, pivot in enumerate(pivots.tolist()):
        if pivot != row:
            permutation[row], permutation[pivot] = permutation[pivot], permutation[row]
    return packed, permutation


class BorderedLU:
    """LU factors of a growing square matrix (see the module docstring)."""

    def __init__(self, matrix: np.ndarray, dtype=np.float64):
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ValueError(f"dtype must be float32 or float64, not {self.dtype}")
        if np.asarray(matrix).dtype != self.dtype:  # a matrix in the factor's dtype goes as is
            matrix = np.asarray(matrix, dtype=float)
        self._getrs = lapack.sgetrs if self.dtype == np.float32 else lapack.dgetrs
        self._packed, self.perm = _lapack_lu(matrix, self.dtype)
        self.size = int(matrix.shape[0])
        self._no_swaps = np.arange(self.size, dtype=np.int32)

    @property
    def nbytes(self) -> int:
        return self._packed.nbytes

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x with M x = rhs (rhs (n,) or (n, k))."""
        rhs = np.asarray(rhs, dtype=float)
        if rhs.shape[0] != self.size:
            raise ValueError(f"right-hand side has {rhs.shape[0]} rows, the factor {self.size}")
        permuted = rhs[self.perm].astype(self.dtype)
        solution, info = self._getrs(self._packed, self._no_swaps, permuted)
        if info != 0:  # pragma: no cover - a LAPACK argument error
            raise SolverError(f"getrs argument error {info}")
        return solution.astype(float, copy=False)

    def extend(self, column_block: np.ndarray, row_block: np.ndarray, corner: np.ndarray) -> None:
        """Append k rows and columns: ``column_block`` = M[:n, n:] (n, k), ``row_block`` =
        M[n:, :n] (k, n), ``corner`` = M[n:, n:] (k, k)."""
        corner = np.asarray(corner, dtype=float)
        k = corner.shape[0]
        if k == 0:
            return
        n = self.size
        packed = self._packed
        column_block = np.asarray(column_block, dtype=self.dtype)
        row_block = np.asarray(row_block, dtype=self.dtype)
        # U12 = L^-1 P M12 (unit lower sweep); M21 U^-1 from U^T X^T = M21^T.
        upper_border = solve_triangular(
            packed, column_block[self.perm], lower=True, unit_diagonal=True, check_finite=False
        )
        lower_raw = solve_triangular(
            packed, row_block.T, trans="T", lower=False, check_finite=False
        ).T
        schur = corner - lower_raw @ upper_border
        schur_packed, permutation = _lapack_lu(schur, self.dtype)
        grown = np.empty((n + k, n + k), dtype=self.dtype, order="F")
        grown[:n, :n] = packed
        grown[:n, n:] = upper_border
        grown[n:, :n] = lower_raw[permutation]
        grown[n:, n:] = schur_packed
        self._packed = grown
        self.perm = np.concatenate((self.perm, n + permutation))
        self.size = n + k
        self._no_swaps = np.arange(self.size, dtype=np.int32)
