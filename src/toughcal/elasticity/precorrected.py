r"""Precorrected-FFT operator for large unstructured meshes (triangles, polygons, perturbed grids).

Why this back end
-----------------
The influence matrix of N unstructured cells is dense and not Toeplitz: 50 000 triangles would
need 20 GB as a dense matrix. Three fast alternatives were considered:

- a Laplace fast multipole method (fmm3dpy): the hypersingular traction of a planar opening field
  is t = (E' / (8 pi)) d^2/dz^2 of the single-layer potential Int w / |x - x'| dA' (at z = 0,
  -(d^2/dx^2 + d^2/dy^2) of it), so an FMM with Hessians plus near-field corrections works. But
  each cell needs several quadrature sources to make the far field accurate to 1e-6, and one
  Hessian FMM over ~10^5-10^6 points costs seconds here (benchmarks/results/elasticity.md): too
  slow for the hundreds of matvecs of a growth simulation.
- adaptive cross approximation on a cluster tree: memory O(N log N k), fast matvec, but assembly
  is thousands of small blocks driven from Python, and accuracy control per block is heuristic.
- the precorrected FFT (Phillips and White, IEEE TCAD 16, 1997), chosen here. The fracture is
  planar, so a uniform 2-D background grid covers it exactly and the far field is a Toeplitz
  convolution on that grid, done by scipy.fft like the uniform-grid operator.

Method
------
Background grid of spacing h (default d/2, d = element size) and a p x p node stencil per cell
(default p = 6, tensor Lagrange interpolation of degree p - 1) chosen from the cell's centroid.

1. Projection: cell j's uniform opening becomes node "charges" P[j, k] = Int_cell L_k(x) dA (L_k
   the stencil's Lagrange basis; Gauss quadrature on a fan of triangles, exact for the polynomial
   degree). These match every moment Int x^a y^b dA with a, b <= p - 1 of the cell.
2. Convolution: node potentials with the point kernel -1/|x - x'|^3 (the far-field form of
   -Int dA'/|x - x'|^3), by zero-padded FFT over the grid.
3. Interpolation: the potential at a centroid is sum_k L_k(x_i) phi_k.
4. Precorrection: for pairs (i, j) whose stencils are within ``near_cells`` grid cells (Chebyshev
   distance of the stencil origins), the grid's contribution is subtracted and the exact edge-sum
   value added (a sparse matrix built once).

Steps 1-3 are exact for the moments up to degree p - 1 on both sides, so the error of a far pair at
distance r decays as (h / r)^p; the near radius is set so that the operator agrees with the dense
one to better than 1e-6 relative (the contract test; measured in benchmarks/results).

Costs: memory O(N p^2 + N_near) (about 140 near pairs a cell with the defaults); matvec one real FFT
pair of about (2 L / h)^2 points plus a sparse product; ``block`` and ``diagonal`` come from the
exact kernel. The collocation matrix is not symmetric on unequal cells: solves use GMRES.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.spatial

from toughcal.elasticity import _compiled, kernels
from toughcal.elasticity.operators import ElasticityOperator, register_operator
from toughcal.elasticity.toeplitz import ToeplitzConvolver
from toughcal.mesh.core import Mesh
from toughcal.validation import InputError, check_in_range, check_positive

__all__ = ["PrecorrectedFFTOperator", "lagrange_basis", "cell_quadrature"]


def lagrange_basis(positions: np.ndarray, order: int) -> np.ndarray:
    """Lagrange basis on nodes 0..order-1 at ``positions`` (...) -> (..., order).

    L_a(t) = prod_{b != a} (t - b) / (a - b), by prefix and suffix products (O(order) passes).
    """
    positions = np.asarray(positions, dtype=np.float64)
    nodes = np.arange(order, dtype=np.float64)
    factors = positions[..., None] - nodes
    ones = np.ones((*positions.shape, 1))
    prefix = np.concatenate([ones, np.cumprod(factors[..., :-1], axis=-1)], axis=-1)
    suffix = np.concatenate([np.cumprod(factors[..., :0:-1], axis=-1)[..., ::-1], ones], axis=-1)
    denominators = np.array(
        [np.prod([a - b for b in range(order) if b != a]) for a in range(order)], dtype=np.float64
    )
    return prefix * suffix / denominators


def cell_quadrature(
    mesh: Mesh, points_per_axis: int, cells: slice = slice(None)
) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature points (n, q, 2) and weights (n, q) over the cells ``cells`` of ``mesh``.

    A fan of triangles from the centroid, each with a collapsed (Duffy) Gauss-Legendre rule of
    ``points_per_axis``^2 points, exact for polynomials of degree 2 points_per_axis - 2 (and more
    in one direction). Padding corners give zero-weight points.
    """
    nodes, weights = np.polynomial.legendre.leggauss(points_per_axis)
    u = 0.5 * (nodes + 1.0)
    wu = 0.5 * weights
    # Triangle (0,0), (1,0), (0,1): x = u, y = v (1 - u), Jacobian (1 - u).
    uu, vv = np.meshgrid(u, u, indexing="ij")
    wuu, wvv = np.meshgrid(wu, wu, indexing="ij")
    ref_x = uu.ravel()
    ref_y = (vv * (1.0 - uu)).ravel()
    ref_w = (wuu * wvv * (1.0 - uu)).ravel()
    starts, ends, valid = (array[cells] for array in mesh.edges())
    centre = mesh.centroids[cells, None, :]
    a = starts - centre
    b = ends - centre
    jacobian = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # twice the sub-triangle area
    points = (
        centre[:, :, None, :]
        + ref_x[None, None, :, None] * a[:, :, None, :]
        + ref_y[None, None, :, None] * b[:, :, None, :]
    )
    weights = np.where(valid[..., None], jacobian[..., None] * ref_w[None, None, :], 0.0)
    n = len(centre)
    return points.reshape(n, -1, 2), weights.reshape(n, -1)


class PrecorrectedFFTOperator(ElasticityOperator):
    """Precorrected-FFT collocation operator (module docstring).

    Parameters
    ----------
    mesh, plane_strain_modulus : as for every operator.
    grid_spacing : background grid spacing h (m); default ``grid_factor * mesh.element_size``.
    grid_factor : h / d when ``grid_spacing`` is not given (default 0.5).
    stencil : nodes per axis p of the projection/interpolation stencil (default 6).
    near_cells : Chebyshev radius, in grid cells, of the precorrected near field (default 12,
        i.e. 6 d with the default h = d/2). The defaults were chosen by measurement
        (benchmarks/results/elasticity.md): about 1e-8 relative matvec error for random openings
        and below 1e-6 for smooth ones on a few thousand triangles, 140 near pairs a cell.
    workers : scipy.fft workers (None: one thread, reproducible bit for bit).
    """

    kind = "pfft"
    direct_solve_limit = 2000

    def __init__(
        self,
        mesh: Mesh,
        plane_strain_modulus: float,
        *,
        grid_spacing: float | None = None,
        grid_factor: float = 0.5,
        stencil: int = 6,
        near_cells: int = 12,
        workers: int | None = None,
    ):
        super().__init__(mesh, plane_strain_modulus)
        if stencil not in (2, 3, 4, 5, 6):
            raise InputError("stencil", stencil, "must be an integer in [2, 6]")
        self.stencil = int(stencil)
        factor = check_in_range("grid_factor", grid_factor, 0.05, 4.0)
        spacing = (
            factor * mesh.element_size
            if grid_spacing is None
            else check_positive("grid_spacing", grid_spacing, "m")
        )
        self.grid_spacing = spacing
        self.near_cells = int(near_cells)
        if self.near_cells < self.stencil - 1:
            raise InputError(
                "near_cells", near_cells, f"must be >= stencil - 1 = {self.stencil - 1}"
            )
        self.symmetric = False
        self.workers = workers
        self._edges = mesh.edges()
        self._build_grid()
        self._build_near_field()

    # -- set-up ---------------------------------------------------------------------------------
    def _build_grid(self):
        mesh, h, p = self.mesh, self.grid_spacing, self.stencil
        lower = mesh.vertices.min(axis=0) - (p + 1) * h
        self.grid_origin = lower
        scaled = (mesh.centroids - lower) / h
        base = np.floor(scaled).astype(np.int64) - (p // 2 - 1)
        self.stencil_base = base
        self.grid_shape = tuple(int(v) for v in base.max(axis=0) + p + 1)
        if self.grid_shape[0] * self.grid_shape[1] > 50_000_000:
            raise InputError("grid_spacing", h, "gives a background grid of more than 5e7 nodes")
        # Interpolation weights at the centroids.
        local = scaled - base
        wx, wy = lagrange_basis(local[:, 0], p), lagrange_basis(local[:, 1], p)
        self.interpolation = (wx[:, :, None] * wy[:, None, :]).reshape(-1, p * p)
        # Projection weights: Int_cell L_a(x) L_b(y) dA, exact for degree 2 (p - 1) (collapsed
        # Gauss with p points a direction is exact to degree 2 p - 2 = 2 (p - 1) + 0 in v and
        # 2 p - 1 in u, which carries the Jacobian). Chunked over cells to bound memory.
        self.projection = np.empty((mesh.n_cells, p * p))
        chunk = 4096
        for begin in range(0, mesh.n_cells, chunk):
            cells = slice(begin, begin + chunk)
            points, weights = cell_quadrature(mesh, points_per_axis=p, cells=cells)
            qlocal = (points - lower) / h - base[cells, None, :]
            qx, qy = lagrange_basis(qlocal[..., 0], p), lagrange_basis(qlocal[..., 1], p)
            weighted = np.swapaxes(qx * weights[..., None], 1, 2)  # (n, p, q)
            self.projection[cells] = np.matmul(weighted, qy).reshape(-1, p * p)
        # Flat node index of every stencil entry.
        ax, ay = np.meshgrid(np.arange(p), np.arange(p), indexing="ij")
        node_x = base[:, 0, None] + ax.ravel()[None, :]
        node_y = base[:, 1, None] + ay.ravel()[None, :]
        self.stencil_nodes = node_x * self.grid_shape[1] + node_y
        # Grid kernel -1/|x - x'|^3 between nodes (0 at zero offset; precorrected anyway).
        gx, gy = self.grid_shape
        di = np.arange(-(gx - 1), gx, dtype=np.float64)[:, None]
        dj = np.arange(-(gy - 1), gy, dtype=np.float64)[None, :]
        distance = h * np.sqrt(di * di + dj * dj)
        with np.errstate(divide="ignore"):
            table = -1.0 / distance**3
        table[gx - 1, gy - 1] = 0.0
        self._kernel_table_centre = (gx - 1, gy - 1)
        self._kernel_table = table
        self._convolve = ToeplitzConvolver(table, workers=self.workers)

    def _grid_pair_values(self, indptr, rows, cols, *, compiled: bool | None = None):
        """The grid's (far-field) approximation of G for near pairs (CSR order by rows)."""
        if _compiled.available() if compiled is None else compiled:
            return _compiled.grid_near_values(
                indptr,
                cols,
                self.stencil_base,
                self.interpolation,
                self.projection,
                self._kernel_table,
                self._kernel_table_centre,
                self.stencil,
                self.near_cells,
            )
        # numpy: group the pairs by stencil offset, one small matrix per offset.
        p = self.stencil
        offsets = self.stencil_base[rows] - self.stencil_base[cols]
        values = np.empty(rows.size)
        ax, ay = np.meshgrid(np.arange(p), np.arange(p), indexing="ij")
        ax, ay = ax.ravel(), ay.ravel()
        cx, cy = self._kernel_table_centre
        side = 2 * self.near_cells + 1
        keys = (offsets[:, 0] + self.near_cells) * side + (offsets[:, 1] + self.near_cells)
        order = np.argsort(keys, kind="stable")
        boundaries = np.flatnonzero(np.diff(keys[order])) + 1
        for group in np.split(order, boundaries):
            dx, dy = offsets[group[0]]
            # M[a, b] = K(offset + a - b): target stencil entry a, source stencil entry b.
            matrix = self._kernel_table[
                cx + dx + ax[:, None] - ax[None, :], cy + dy + ay[:, None] - ay[None, :]
            ]
            left = self.interpolation[rows[group]] @ matrix
            values[group] = np.einsum("ij,ij->i", left, self.projection[cols[group]])
        return values

    def _build_near_field(self):
        mesh = self.mesh
        n = mesh.n_cells
        tree = scipy.spatial.cKDTree(self.stencil_base.astype(np.float64))
        pairs = tree.query_pairs(self.near_cells + 0.5, p=np.inf, output_type="ndarray")
        # Both directions and the diagonal, in CSR order (scipy's O(nnz) conversion and sort).
        pattern = scipy.sparse.coo_matrix(
            (
                np.ones(2 * len(pairs) + n, dtype=np.int8),
                (
                    np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)]).astype(np.int32),
                    np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)]).astype(np.int32),
                ),
            ),
            shape=(n, n),
        ).tocsr()
        del pairs
        pattern.sort_indices()
        indptr = pattern.indptr.astype(np.int64)
        cols = pattern.indices.astype(np.int64)
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
        del pattern
        starts, ends, mask = self._edges
        exact = kernels.cell_factor_pairs(mesh.centroids, starts, ends, mask, rows, cols)
        self._diagonal = self.prefactor * exact[rows == cols]
        approximate = self._grid_pair_values(indptr, rows, cols)
        correction = self.prefactor * (exact - approximate)
        del exact, approximate
        self.near_field = scipy.sparse.csr_matrix(
            (correction, cols.astype(np.int32), indptr), shape=(n, n)
        )
        self.near_pairs = int(rows.size)

    # -- protocol -------------------------------------------------------------------------------
    @property
    def memory_bytes(self) -> int:
        """Bytes held by the operator's arrays (near field, stencils, kernel transforms)."""
        near = self.near_field
        arrays = (
            near.data.nbytes
            + near.indices.nbytes
            + near.indptr.nbytes
            + self.interpolation.nbytes
            + self.projection.nbytes
            + self.stencil_nodes.nbytes
            + self._kernel_table.nbytes
        )
        mx, my = (2 * n for n in self.grid_shape)
        return int(arrays + 16 * mx * (my // 2 + 1))

    def _far_field(self, openings: np.ndarray) -> np.ndarray:
        gx, gy = self.grid_shape
        charges = np.bincount(
            self.stencil_nodes.ravel(),
            weights=(self.projection * openings[:, None]).ravel(),
            minlength=gx * gy,
        ).reshape(gx, gy)
        potential = self._convolve(charges).ravel()
        return np.einsum("ij,ij->i", self.interpolation, potential[self.stencil_nodes])

    def matvec(self, openings):
        openings = self._check_openings(openings)
        return self.prefactor * self._far_field(openings) + self.near_field @ openings

    def subset_matvec(self, subset, openings):
        full = np.zeros(self.n_cells)
        full[subset] = openings
        return self.matvec(full)[subset]

    def block(self, rows, cols):
        rows = self._check_indices(rows, "rows")
        cols = self._check_indices(cols, "cols")
        starts, ends, mask = self._edges
        factors = kernels.cell_factor_matrix(
            self.mesh.centroids[rows], starts[cols], ends[cols], mask[cols]
        )
        return self.prefactor * factors

    def diagonal(self):
        return self._diagonal.copy()


register_operator("pfft", PrecorrectedFFTOperator, lambda mesh: True)
