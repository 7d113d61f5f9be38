"""A pivoted LU factorisation of a general square matrix that grows by bordering.

``BorderedLU`` factorises ``M`` (n x n) with LAPACK (``getrf``, partial pivoting) and, when k
rows and columns are appended, extends the factors without refactorising::

    [[M11, M12],     rows permuted:   [[L11,  0 ],   [[U11, U12],
     [M21, M22]]  ->                   [L21, L22]] x  [ 0,  U22]]

with ``U12 = L11^{-1} P1 M12``, ``L21 = P2 M21 U11^{-1}`` and the Schur complement
``M22 - M21 U11^{-1} L11^{-1} P1 M12 = P2^T L22 U22`` factorised by ``getrf`` (pivoting within
the new block only). The extension costs O(n^2 k) instead of O(n^3); a solve costs O(n^2).

The hydraulic driver uses it as a preconditioner that is allowed to be stale (its blocks come
from Jacobians of different moments), so pivoting restricted to blocks is enough: GMRES absorbs
the difference, and a refactorisation restores a fresh factor when it stops being good.

``dtype=np.float32`` halves the memory traffic of every solve and extension and the time of the
factorisation; a preconditioner needs no more (its error is absorbed by the Krylov method).

Storage: L (unit lower, diagonal implied) and U packed in one Fortran-ordered (n, n) array and
the row permutation ``perm`` (``M[perm] = L U``). The array is exactly n x n, reallocated on each
extension (an O(n^2) copy, cheaper than the triangular work of the extension itself), so that a
solve is one LAPACK ``getrs`` call and the border sweeps are single ``trsm`` calls, with no
copies of sub-blocks.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack, solve_triangular

from toughcal.validation import SolverError

__all__ = ["BorderedLU"]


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
