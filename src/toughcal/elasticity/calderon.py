r"""Restricted solves on uniform grids, preconditioned by the single layer (Calderon-type).

Why
---
The hypersingular operator C of a planar displacement discontinuity has the Fourier symbol
E'|k|/4 (C = E'/(8 pi) times minus the finite part of 1/r^3, whose transform in the plane is
-2 pi |k|): an operator of order +1, so the restricted system C[S, S] w = t on a disc of radius R
has a condition number growing like R/d, and Jacobi-preconditioned conjugate gradients need a
number of iterations growing like (R/d)^(1/2) (measured: 20, 28, 41, 58, 80 iterations to 1e-10
for R/d = 10, 20, 40, 80, 160).

The single-layer operator (V f)(x) = Int f(x') / |x - x'| dA' has the symbol 2 pi / |k|: order
-1, and (2/(pi E')) V has exactly the inverse symbol 4 / (E'|k|) of C. Restricted to the same
cells and discretised the same way (uniform cell density, centroid collocation), M = (2/(pi E'))
V[S, S] is a symmetric positive definite Toeplitz matrix applied by the same FFT machinery, and
M C[S, S] is spectrally close to the identity away from the fracture's edge (Calderon-type
operator preconditioning; on a screen the edge leaves a slow, about logarithmic, growth).
Measured: 11, 12, 13, 14, 16 iterations for the same discs (``benchmarks/results/scale.md``).

Kernel
------
For a square cell of side d centred at offset (a, b) from the target,

    S(a, b) = Int_{a-d/2}^{a+d/2} Int_{b-d/2}^{b+d/2} dx dy / (x^2 + y^2)^(1/2)     (m),

by the antiderivative F(x, y) = x ln(y + r) + y ln(x + r) (d^2F/dxdy = 1/r) at the four corners
(x ln(y + r) -> 0 as x -> 0). The self term is S(0, 0) = 4 d ln(1 + sqrt 2). ln(y + r) is
evaluated as ln(x^2 / (r - y)) for y < 0.

Costs: one apply of M is one FFT pair of the padded bounding box, like one apply of C. The
preconditioner is applied in single precision by default (half the FFT cost): its rounding
(~1e-7 relative) perturbs only the preconditioner, not the operator whose true residual CG
checks; it costs one or two more iterations at tolerances 1e-10 to 1e-12 (measured on discs of
R = 10 to 160 d: 12-22 iterations instead of 11-19 at 1e-12), and
``preconditioner_precision="double"`` is there when that matters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toughcal.elasticity import linalg as solvers
from toughcal.elasticity.operators import GridOperator
from toughcal.elasticity.toeplitz import ToeplitzConvolver
from toughcal.validation import InputError, check_positive

__all__ = [
    "single_layer_square_factor",
    "single_layer_table",
    "RestrictedGridSolution",
    "CalderonGridSolver",
]


def _corner_term(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x ln(y + r), r = (x^2 + y^2)^(1/2), with ln(y + r) = ln(x^2 / (r - y)) for y < 0 (no
    cancellation) and the limit 0 at x = 0."""
    r = np.hypot(x, y)
    positive = y > 0
    zero = x == 0
    argument = np.where(positive, y + r, x * x / np.where(positive | zero, 1.0, r - y))
    return np.where(zero, 0.0, x * np.log(np.where(zero, 1.0, argument)))


def single_layer_square_factor(offsets: np.ndarray, side: float) -> np.ndarray:
    """Int over a square of side ``side`` centred at ``offsets`` (..., 2) of dA / |x|  (m).

    The target is the origin (anywhere, also inside the square: the 1/r singularity is
    integrable). Pure function, vectorised over the leading dimensions.
    """
    offsets = np.asarray(offsets, dtype=np.float64)
    side = check_positive("side", side, "m")
    half = 0.5 * side
    total = np.zeros(offsets.shape[:-1])
    for sign_x in (-1.0, 1.0):
        for sign_y in (-1.0, 1.0):
            x = offsets[..., 0] + sign_x * half
            y = offsets[..., 1] + sign_y * half
            total += sign_x * sign_y * (_corner_term(x, y) + _corner_term(y, x))
    return total


def single_layer_table(shape: tuple[int, int], spacing: float) -> np.ndarray:
    """Toeplitz table S(di d, dj d) for |di| <= nx - 1, |dj| <= ny - 1 (index di + nx - 1), m.

    Symmetrised exactly (computed on the quadrant and mirrored), like the grid operator's table.
    """
    nx, ny = (int(value) for value in shape)
    di = np.arange(nx, dtype=np.float64)[:, None] * spacing
    dj = np.arange(ny, dtype=np.float64)[None, :] * spacing
    quadrant = single_layer_square_factor(np.stack(np.broadcast_arrays(di, dj), axis=-1), spacing)
    full_x = np.concatenate([quadrant[:0:-1], quadrant], axis=0)
    return np.concatenate([full_x[:, :0:-1], full_x], axis=1)


@dataclass(frozen=True)
class RestrictedGridSolution:
    """Result of a restricted solve on a grid.

    openings : (n,) solution on the subset (m), in the subset's order.
    iterations : conjugate-gradient iterations.
    box_origin : (i0, j0) grid indices of the box's first cell; box_tractions : (bx, by) tractions
        C w (Pa) at every cell of the box (the subset's bounding box grown by ``margin`` cells and
        clipped to the grid), from the true-residual check of the solve: inside the subset they
        match the right-hand side to the tolerance, outside they are the tractions induced at
        intact cells (the tensile stress there is their negative).
    """

    openings: np.ndarray
    iterations: int
    box_origin: tuple[int, int]
    box_tractions: np.ndarray

    def tractions_at(self, grid, cells: np.ndarray) -> np.ndarray | None:
        """C w at ``cells`` if all lie in the box, else None."""
        i, j = grid.cell_ij(np.asarray(cells, dtype=np.int64))
        i = i - self.box_origin[0]
        j = j - self.box_origin[1]
        bx, by = self.box_tractions.shape
        if i.size and (i.min() < 0 or j.min() < 0 or i.max() >= bx or j.max() >= by):
            return None
        return self.box_tractions[i, j]


class CalderonGridSolver:
    """Restricted solves C[S, S] w = t on a uniform grid by single-layer-preconditioned CG.

    Parameters
    ----------
    operator : a :class:`~toughcal.elasticity.operators.GridOperator` (its table is reused).
    preconditioner : ``"calderon"`` (default; M = 2 V[S, S] / (pi E'), module docstring) or
        ``"jacobi"`` (the diagonal, for comparison).
    preconditioner_precision : ``"single"`` (default) or ``"double"`` FFTs for M.
    workers : scipy.fft workers (None: the operator's).
    """

    PRECONDITIONERS = ("calderon", "jacobi")

    def __init__(
        self,
        operator: GridOperator,
        *,
        preconditioner: str = "calderon",
        preconditioner_precision: str = "single",
        workers: int | None = None,
    ):
        if not isinstance(operator, GridOperator):
            raise InputError(
                "operator", type(operator).__name__, "must be a GridOperator (uniform square grid)"
            )
        if preconditioner not in self.PRECONDITIONERS:
            raise InputError("preconditioner", preconditioner, "must be 'calderon' or 'jacobi'")
        if preconditioner_precision not in ("single", "double"):
            raise InputError(
                "preconditioner_precision", preconditioner_precision, "must be 'single' or 'double'"
            )
        self.operator = operator
        self.grid = operator.grid
        self.preconditioner = preconditioner
        self.preconditioner_precision = preconditioner_precision
        self.workers = operator.workers if workers is None else workers
        self._traction = ToeplitzConvolver(
            operator.table, self.workers, even=True, dtype=np.float64
        )
        self._self = float(operator.diagonal()[0])
        if preconditioner == "calderon":
            scale = 2.0 / (math.pi * operator.plane_strain_modulus)
            table = scale * single_layer_table(self.grid.shape, self.grid.spacing)
            dtype = np.float32 if preconditioner_precision == "single" else np.float64
            self._single_layer = ToeplitzConvolver(table, self.workers, even=True, dtype=dtype)

    def sibling(self) -> CalderonGridSolver:
        """A solver sharing this one's tables but with its own FFT caches (for other box sizes)."""
        other = object.__new__(CalderonGridSolver)
        other.__dict__.update(self.__dict__)
        other._traction = ToeplitzConvolver(
            self._traction.table, self.workers, even=True, dtype=np.float64
        )
        if self.preconditioner == "calderon":
            other._single_layer = ToeplitzConvolver(
                self._single_layer.table, self.workers, even=True, dtype=self._single_layer.dtype
            )
        return other

    def solve(
        self,
        subset,
        tractions,
        initial=None,
        tolerance: float = 1e-12,
        margin: int = 1,
        output_margin: int | None = None,
        max_iterations: int | None = None,
    ) -> RestrictedGridSolution:
        """Openings on ``subset`` (cell indices, no repeats) producing ``tractions`` there.

        Conjugate gradients run on the subset's bounding box grown by ``margin`` cells (clipped
        to the grid); the tractions are returned on the box grown by ``output_margin`` cells
        (default ``margin``; a wider output box costs one more product at the end). Raises
        SolverError with the true relative residual if ``tolerance`` is not reached.
        """
        subset = self.operator._check_subset(subset)
        tractions = np.asarray(tractions, dtype=np.float64)
        if tractions.shape != subset.shape:
            raise InputError("tractions", tractions.shape, f"must have shape {subset.shape}")
        if subset.size == 0:
            raise InputError("subset", "empty", "must hold at least one cell")
        output_margin = margin if output_margin is None else output_margin
        if output_margin < margin or margin < 0:
            raise InputError("output_margin", output_margin, f"must be >= margin = {margin} >= 0")
        i, j = self.grid.cell_ij(subset)
        origin, box_shape, padded, embedded = self._box(i, j, margin)
        last = {}
        # Both products run on arrays already at the FFT's padded shape, zero but for the
        # subset's cells (which every call overwrites): no padding or cropping copies per
        # product, the same transforms bit for bit (ToeplitzConvolver.embedded_product).
        box = np.zeros(padded)
        # Scatter through a flat view: ``box.flat[...] = v`` goes through numpy's flat iterator,
        # 50 us against 8 us at 5 000 cells (the same values either way).
        box_cells = box.reshape(-1)

        def apply(vector):
            box_cells[embedded] = vector
            product = self._traction.embedded_product(box, box_shape)
            last["box"] = product[: box_shape[0], : box_shape[1]]
            return product.ravel()[embedded]

        if self.preconditioner == "calderon":
            source = np.zeros(padded, dtype=self._single_layer.dtype)
            source_cells = source.reshape(-1)

            def precondition(vector):
                source_cells[embedded] = vector
                product = self._single_layer.embedded_product(source, box_shape)
                return product.ravel()[embedded].astype(np.float64)

            options = {"preconditioner": precondition}
        else:
            options = {"inverse_diagonal": np.full(subset.size, 1.0 / self._self)}
        solution, iterations = solvers.conjugate_gradient(
            apply,
            tractions,
            initial=initial,
            tolerance=tolerance,
            max_iterations=max_iterations,
            **options,
        )
        if output_margin > margin:
            origin, box_shape, padded, embedded = self._box(i, j, output_margin)
            box = np.zeros(padded)
            box_cells = box.reshape(-1)
            apply(solution)
        elif "box" not in last:  # zero right-hand side: no product was needed
            apply(solution)
        return RestrictedGridSolution(solution, iterations, origin, last["box"])

    def _box(self, i, j, margin):
        """Origin and shape of the bounding box of cells (i, j) grown by ``margin``, the FFT's
        padded shape for it, and the cells' flat positions in an array of that padded shape."""
        nx, ny = self.grid.shape
        i0, j0 = max(int(i.min()) - margin, 0), max(int(j.min()) - margin, 0)
        i1, j1 = min(int(i.max()) + margin, nx - 1), min(int(j.max()) + margin, ny - 1)
        shape = (i1 - i0 + 1, j1 - j0 + 1)
        padded = self._traction.embedded_shape(shape)
        return (i0, j0), shape, padded, (i - i0) * padded[1] + (j - j0)
