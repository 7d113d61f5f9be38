"""Elasticity operators: one protocol, several back ends.

An operator represents the collocation influence matrix C (Pa/m) of a mesh: ``t = C w`` is the
normal traction (compression-positive, docs/physics.md section 4) needed at every cell centroid to
hold
the piecewise-constant openings ``w`` (m). ``C[j, i] = E'/(8 pi) G(x_j; cell i)`` with G from
:mod:`toughcal.elasticity.kernels`; the induced tensile stress at an intact cell is ``-t``.

Back ends (choose with :func:`make_operator`):

- ``"dense"``: :class:`DenseOperator`, the full matrix from the edge-sum kernel. The reference.
- ``"fft"``: :class:`GridOperator` for uniform square grids (also rotated): C is block Toeplitz,
  a table of C(i - i', j - j') is computed once and applied by zero-padded FFT (scipy.fft).
- ``"pfft"``: :class:`~toughcal.elasticity.precorrected.PrecorrectedFFTOperator` for large
  unstructured meshes (background-grid FFT far field, exact sparse near field).

The protocol (:class:`ElasticityOperator`): ``matvec``, ``block``, ``diagonal`` and ``solve`` on a
subset of cells with zero opening elsewhere. Solves take the dense direct path for subsets of up to
``direct_solve_limit`` cells and iterate otherwise (CG if the operator is symmetric, GMRES if not,
warm-started from ``initial``; CG with Jacobi, GMRES with an incomplete LU of the exact near
field, :meth:`ElasticityOperator.near_field_preconditioner`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
import scipy.spatial

from toughcal.elasticity import kernels
from toughcal.elasticity import linalg as solvers
from toughcal.elasticity.toeplitz import ToeplitzConvolver
from toughcal.mesh.core import Mesh
from toughcal.validation import InputError, check_positive, check_registration

__all__ = [
    "ElasticityOperator",
    "DenseOperator",
    "GridOperator",
    "make_operator",
    "register_operator",
    "operator_kinds",
    "DENSE_MEMORY_LIMIT",
]

#: Largest dense matrix DenseOperator will allocate (bytes).
DENSE_MEMORY_LIMIT = 4 * 2**30


class ElasticityOperator(ABC):
    """The influence matrix C of a mesh behind one small interface.

    Attributes
    ----------
    mesh : the :class:`~toughcal.mesh.core.Mesh`.
    plane_strain_modulus : E' (Pa).
    symmetric : True when C = C^T (to round-off), e.g. uniform grids; collocation on unequal cells
        is not symmetric.
    direct_solve_limit : subsets up to this many cells are solved by a dense factorisation.
    """

    kind: str = ""
    direct_solve_limit: int = 2000

    def __init__(self, mesh: Mesh, plane_strain_modulus: float):
        if not isinstance(mesh, Mesh):
            raise InputError("mesh", type(mesh).__name__, "must be a toughcal.mesh.Mesh")
        self.mesh = mesh
        self.plane_strain_modulus = check_positive(
            "plane_strain_modulus", plane_strain_modulus, "Pa"
        )
        self.symmetric = False

    @property
    def n_cells(self) -> int:
        return self.mesh.n_cells

    @property
    def prefactor(self) -> float:
        """E' / (8 pi) (Pa): C = prefactor * G."""
        return kernels.traction_prefactor(self.plane_strain_modulus)

    # -- the protocol ---------------------------------------------------------------------------
    @abstractmethod
    def matvec(self, openings: np.ndarray) -> np.ndarray:
        """Tractions (n_cells,) (Pa, compression-positive) of openings (n_cells,) (m)."""

    @abstractmethod
    def block(self, rows, cols) -> np.ndarray:
        """Dense sub-matrix C[rows][:, cols], shape (len(rows), len(cols)) (Pa/m)."""

    @abstractmethod
    def diagonal(self) -> np.ndarray:
        """The self-influence coefficients C[i, i] (n_cells,) (Pa/m)."""

    def subset_matvec(self, subset: np.ndarray, openings: np.ndarray) -> np.ndarray:
        """C[subset][:, subset] @ openings for a validated index array ``subset``."""
        full = np.zeros(self.n_cells)
        full[subset] = openings
        return self.matvec(full)[subset]

    def restricted_apply(self, subset: np.ndarray):
        """A function v -> C[subset][:, subset] @ v for repeated use (iterative solves)."""
        return lambda vector: self.subset_matvec(subset, vector)

    def solve(self, subset, tractions, initial=None, tolerance: float = 1e-12) -> np.ndarray:
        """Openings on ``subset`` that produce ``tractions`` there, zero opening elsewhere.

        Parameters
        ----------
        subset : cell indices (int array, any order, no repeats) or a boolean mask (n_cells,).
        tractions : (len(subset),) required tractions (Pa), in the order of ``subset``.
        initial : optional (len(subset),) warm start for the iterative path (m).
        tolerance : relative residual ||C_SS w - t|| / ||t|| to reach (iterative path).

        Returns
        -------
        (len(subset),) openings (m). Raises SolverError with the residual on non-convergence.
        """
        subset = self._check_subset(subset)
        tractions = _check_vector("tractions", tractions, len(subset))
        tolerance = check_positive("tolerance", tolerance)
        if initial is not None:
            initial = _check_vector("initial", initial, len(subset))
        if len(subset) == 0:
            return np.zeros(0)
        if len(subset) <= self.direct_solve_limit:
            matrix = self.block(subset, subset)
            return solvers.direct_solve(matrix, tractions, symmetric=self.symmetric)
        inverse_diagonal = 1.0 / self.diagonal()[subset]
        apply = self.restricted_apply(subset)

        # CG with Jacobi on symmetric operators; GMRES with Jacobi and the near-field ILU else.
        if self.symmetric:
            solve, options = solvers.conjugate_gradient, {}
        else:
            options = {"preconditioner": self.near_field_preconditioner(subset)}
            solve = solvers.gmres
        options.update(initial=initial, inverse_diagonal=inverse_diagonal, tolerance=tolerance)
        return solve(apply, tractions, **options)[0]

    def near_field_preconditioner(self, subset: np.ndarray, radius_factor: float = 2.5):
        """Approximate inverse of C_SS from its exact entries between cells of ``subset`` closer
        than ``radius_factor`` d (sparse, about 19 a row by default), by incomplete LU.

        Cuts GMRES iterations by about 2.5 against Jacobi on triangles (measured: 73 -> 30 on
        7 800 cells). Returns None (Jacobi is then used) if the incomplete factorisation fails.
        """

        centroids = self.mesh.centroids[subset]
        tree = scipy.spatial.cKDTree(centroids)
        pairs = tree.query_pairs(radius_factor * self.mesh.element_size, output_type="ndarray")
        local = np.arange(len(subset))
        rows = np.concatenate([pairs[:, 0], pairs[:, 1], local])
        cols = np.concatenate([pairs[:, 1], pairs[:, 0], local])
        starts, ends, mask = self.mesh.edges()
        values = self.prefactor * kernels.cell_factor_pairs(
            self.mesh.centroids, starts, ends, mask, subset[rows], subset[cols]
        )
        matrix = scipy.sparse.csc_matrix((values, (rows, cols)), shape=(len(subset),) * 2)
        try:
            factor = scipy.sparse.linalg.spilu(matrix, drop_tol=1e-4, fill_factor=10)
        except RuntimeError:
            return None
        return factor.solve

    # -- input checks shared by the back ends ---------------------------------------------------
    def _check_openings(self, openings) -> np.ndarray:
        return _check_vector("openings", openings, self.n_cells)

    def _check_subset(self, subset, name: str = "subset") -> np.ndarray:
        array = np.asarray(subset)
        if array.dtype == bool:
            if array.shape != (self.n_cells,):
                raise InputError(
                    name, array.shape, f"a boolean mask must have shape ({self.n_cells},)"
                )
            return np.flatnonzero(array)
        array = array.reshape(-1)
        if array.size == 0:
            return array.astype(np.int64)
        if not np.issubdtype(array.dtype, np.integer):
            raise InputError(name, array.dtype, "must be integer cell indices or a boolean mask")
        if array.min() < 0 or array.max() >= self.n_cells:
            raise InputError(
                name, f"[{array.min()}, {array.max()}]", f"indices must be in [0, {self.n_cells})"
            )
        # Repeats by counting (O(n + cells), no sort): this runs on every restricted solve.
        if np.bincount(array).max() > 1:
            raise InputError(name, "repeated indices", "each cell may appear once")
        return array.astype(np.int64, copy=False)

    def _check_indices(self, indices, name) -> np.ndarray:
        array = np.asarray(indices).reshape(-1)
        if array.dtype == bool:
            return self._check_subset(indices, name)
        if array.size and (
            not np.issubdtype(array.dtype, np.integer)
            or array.min() < 0
            or array.max() >= self.n_cells
        ):
            raise InputError(
                name, "out of range", f"must be integer indices in [0, {self.n_cells})"
            )
        return array.astype(np.int64)


def _check_vector(name: str, values, size: int) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (size,):
        raise InputError(name, array.shape, f"must have shape ({size},)")
    if not np.all(np.isfinite(array)):
        raise InputError(name, "non-finite entries", "must be finite numbers")
    return array


class DenseOperator(ElasticityOperator):
    """The full collocation matrix from the edge-sum kernel: the reference back end.

    Memory n_cells^2 * 8 bytes (refused above :data:`DENSE_MEMORY_LIMIT`); matvec O(n^2).
    ``symmetric`` is decided from the assembled matrix (max |C - C^T| <= 1e-12 max |C|).
    """

    kind = "dense"
    direct_solve_limit = 6000

    def __init__(self, mesh: Mesh, plane_strain_modulus: float):
        super().__init__(mesh, plane_strain_modulus)
        size = mesh.n_cells
        if 8 * size * size > DENSE_MEMORY_LIMIT:
            raise InputError(
                "mesh.n_cells",
                size,
                f"the dense operator needs {8 * size * size / 2**30:.1f} GiB (limit "
                f"{DENSE_MEMORY_LIMIT / 2**30:.0f} GiB): use a fast operator",
            )
        starts, ends, mask = mesh.edges()
        factors = kernels.cell_factor_matrix(mesh.centroids, starts, ends, mask)
        self.matrix = self.prefactor * factors
        self.matrix.setflags(write=False)
        asymmetry = np.abs(self.matrix - self.matrix.T).max()
        self.symmetric = bool(asymmetry <= 1e-12 * np.abs(self.matrix).max())

    def matvec(self, openings):
        return self.matrix @ self._check_openings(openings)

    def subset_matvec(self, subset, openings):
        return self.matrix[np.ix_(subset, subset)] @ openings

    def restricted_apply(self, subset):
        block = self.matrix[np.ix_(subset, subset)]  # extracted once per solve
        return lambda vector: block @ vector

    def block(self, rows, cols):
        rows = self._check_indices(rows, "rows")
        cols = self._check_indices(cols, "cols")
        return self.matrix[np.ix_(rows, cols)]

    def diagonal(self):
        return self.matrix.diagonal().copy()


class GridOperator(ElasticityOperator):
    """Uniform square grids (axis-aligned or rotated): block-Toeplitz C applied by FFT.

    The table ``C(di, dj)``, di = i_target - i_source in [-(nx-1), nx-1] (likewise dj), is the
    edge-sum kernel of a square of side d at the offset (di d, dj d) in grid axes (the kernel is
    isotropic, so the grid's rotation does not enter). It is symmetrised exactly
    (C(di, dj) = C(|di|, |dj|)), so the operator is symmetric to the last bit and CG applies.

    ``matvec`` zero-pads the openings on the grid, multiplies by the precomputed FFT of the table
    embedded in a circulant of size next_fast_len(2 n - 1) per axis, and crops (O(N log N)).
    Restricted matvecs inside solves use only the bounding box of the subset (kernel transforms
    cached per padded box shape). ``workers`` is passed to scipy.fft (None: scipy's default, one
    thread, bit-for-bit reproducible).
    """

    kind = "fft"
    direct_solve_limit = 1500

    def __init__(self, mesh: Mesh, plane_strain_modulus: float, *, workers: int | None = None):
        super().__init__(mesh, plane_strain_modulus)
        if mesh.grid is None:
            raise InputError("mesh.kind", mesh.kind, "the FFT operator needs a uniform grid")
        self.grid = mesh.grid
        self.workers = workers
        nx, ny = self.grid.shape
        d = self.grid.spacing
        # Quadrant table for |di| <= nx - 1, |dj| <= ny - 1, mirrored.
        di = np.arange(nx, dtype=np.float64)[:, None] * d
        dj = np.arange(ny, dtype=np.float64)[None, :] * d
        targets = np.stack(np.broadcast_arrays(di, dj), axis=-1)
        half = 0.5 * d
        quadrant = self.prefactor * kernels.rectangle_factor(
            targets, np.array([-half, -half]), np.array([half, half])
        )
        full_x = np.concatenate([quadrant[:0:-1], quadrant], axis=0)
        self.table = np.concatenate([full_x[:, :0:-1], full_x], axis=1)  # index di + nx - 1
        self.table.setflags(write=False)
        self.symmetric = True
        self._self_coefficient = float(self.table[nx - 1, ny - 1])
        self._convolve = ToeplitzConvolver(self.table, workers=workers)

    def matvec(self, openings):
        openings = self._check_openings(openings)
        return self._convolve(openings.reshape(self.grid.shape)).ravel()

    def subset_matvec(self, subset, openings):
        i, j = self.grid.cell_ij(subset)
        i0, j0 = int(i.min()), int(j.min())
        box = np.zeros((int(i.max()) - i0 + 1, int(j.max()) - j0 + 1))
        box[i - i0, j - j0] = openings
        return self._convolve(box)[i - i0, j - j0]

    def block(self, rows, cols):
        rows = self._check_indices(rows, "rows")
        cols = self._check_indices(cols, "cols")
        nx, ny = self.grid.shape
        ir, jr = self.grid.cell_ij(rows)
        ic, jc = self.grid.cell_ij(cols)
        offset_i = ir[:, None] - ic[None, :] + (nx - 1)
        offset_j = jr[:, None] - jc[None, :] + (ny - 1)
        return self.table[offset_i, offset_j]

    def diagonal(self):
        return np.full(self.n_cells, self._self_coefficient)


# -- registry ----------------------------------------------------------------------------------
OperatorFactory = Callable[..., ElasticityOperator]
_REGISTRY: dict[str, OperatorFactory] = {}
# "auto" picks the first rule whose test accepts the mesh.
_AUTO_RULES: list[tuple[Callable[[Mesh], bool], str]] = []

#: Unstructured meshes up to this many cells get the dense operator under kind="auto".
DENSE_AUTO_LIMIT = 6000


def register_operator(kind: str, factory: OperatorFactory, auto_rule=None, *, first=False):
    """Add a back end under ``kind``; ``auto_rule(mesh) -> bool`` makes it an "auto" choice."""
    check_registration(kind, factory, "factory(mesh, **options)", reserved=("auto",))
    _REGISTRY[kind] = factory
    if auto_rule is not None:
        if first:
            _AUTO_RULES.insert(0, (auto_rule, kind))
        else:
            _AUTO_RULES.append((auto_rule, kind))


def operator_kinds() -> tuple[str, ...]:
    """Registered back-end names (plus "auto")."""
    return ("auto", *sorted(_REGISTRY))


def make_operator(
    mesh: Mesh, plane_strain_modulus: float, kind: str = "auto", **options
) -> ElasticityOperator:
    """Build the elasticity operator of ``mesh``.

    ``kind="auto"`` chooses by mesh type: uniform grids -> "fft"; unstructured meshes up to
    :data:`DENSE_AUTO_LIMIT` cells -> "dense"; larger -> the fast unstructured back end.
    ``options`` go to the back end's constructor.
    """
    if kind == "auto":
        kind = next((name for rule, name in _AUTO_RULES if rule(mesh)), "dense")
    if kind not in _REGISTRY:
        raise InputError("operator kind", kind, f"must be one of {', '.join(operator_kinds())}")
    return _REGISTRY[kind](mesh, plane_strain_modulus, **options)


register_operator("fft", GridOperator, lambda mesh: mesh.grid is not None)
register_operator("dense", DenseOperator, lambda mesh: mesh.n_cells <= DENSE_AUTO_LIMIT)
