"""The linear algebra and Newton solves of the fluid-driven growth model (internal).

:mod:`toughcal.growth.hydraulic` drives the time stepping and the breaks; this module holds the
state of the broken set (:class:`BrokenSet`: break order, internal faces, C[B, B], the FFT
convolution of grids) and the backward-Euler step (:class:`NewtonSolver`): Newton's method on the
openings with GMRES, preconditioned by stale sparse LU factors of the Jacobian's near field
and a fresh local block at the tip (see the class docstring), and the active set of dry cells
under leak-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
import scipy.spatial

from toughcal.elasticity.linalg import right_preconditioned_gmres
from toughcal.elasticity.toeplitz import ToeplitzConvolver
from toughcal.growth import _compiled
from toughcal.growth.hydraulic_settings import HydraulicGrowthSettings
from toughcal.validation import SolverError

__all__ = [
    "NEAR_RADIUS",
    "NEGATIVE_OPENING",
    "BrokenSet",
    "GridConvolution",
    "NewtonSolver",
    "StepFailure",
    "StepResult",
    "refresh_cost",
]

# Openings below -NEGATIVE_OPENING * max(w) reject a step; above it they are round-off.
NEGATIVE_OPENING = 1e-9
# Newton safeguards: line-search halvings, and the iteration after which a step that still
# changes the openings by > 1 % is declared too long (the caller halves it).
_LINE_SEARCH_HALVINGS = 6
# Re-solves allowed for the set of dry cells to settle (leak-off).
_ACTIVE_SET_PASSES = 8
_FAIL_FAST_ITERATIONS = 8
#: Cells whose centroids are within NEAR_RADIUS element sizes of each other couple in the
#: near-field preconditioner (:class:`NewtonSolver`; on a grid: the eight neighbours). Measured
#: on the toughness case at 25 across (grid): 16.4 s with 1.5, 17.9 s with 1.1 (the four edge
#: neighbours), 19.0 s with 2.3 (fewer GMRES iterations, but twice the fill).
NEAR_RADIUS = 1.5


# ============================================================================ broken-set state


class GridConvolution:
    """C x on a uniform grid by FFT over a box that covers the fracture and its front.

    The collocation matrix of a grid is block Toeplitz, ``C[(i, j), (i', j')] = T(i - i',
    j - j')`` with ``T`` the operator's table (:class:`~toughcal.elasticity.GridOperator`). The
    product over the cells inside a box of (bx, by) cells is a linear convolution, done by
    zero-padded real FFTs of size ``next_fast_len(2 b - 1)``; the openings are scattered straight
    into the padded array and the results gathered from it. The box grows with a margin of
    ``margin`` cells so that it (and its cached kernel transform) changes only every few
    events: a re-box costs one kernel transform, a wider box every product (measured on the
    toughness case at 25 across: 15.2-15.4 s with margins of 1 to 3 cells, 15.8-16.5 s with
    6); the flat
    positions of the broken cells in the padded array are cached in break order.
    """

    def __init__(self, operator, margin: int = 2):
        self.table = operator.table
        self.shape = operator.grid.shape
        self.i, self.j = operator.grid.cell_ij(np.arange(operator.mesh.n_cells))
        self.margin = int(margin)
        self.origin = (0, 0)
        self.box = (0, 0)
        self.embedded = (0, 0)  # the box's zero-padded FFT shape
        self.convolver = ToeplitzConvolver(self.table)
        self.boxed = False
        self.positions = np.zeros(0, dtype=np.int64)  # broken cells, in break order
        self.cells = np.zeros(0, dtype=np.int64)

    def _covers(self, cells) -> bool:
        i0, j0 = self.origin
        bx, by = self.box
        i, j = self.i[cells], self.j[cells]
        return bool(
            cells.size == 0
            or (i.min() >= i0 and i.max() < i0 + bx and j.min() >= j0 and j.max() < j0 + by)
        )

    def _rebox(self, cells) -> None:
        nx, ny = self.shape
        i, j = self.i[cells], self.j[cells]
        i0 = max(int(i.min()) - self.margin, 0)
        j0 = max(int(j.min()) - self.margin, 0)
        i1 = min(int(i.max()) + self.margin + 1, nx)
        j1 = min(int(j.max()) + self.margin + 1, ny)
        self.origin, self.box = (i0, j0), (i1 - i0, j1 - j0)
        self.embedded = self.convolver.embedded_shape(self.box)
        self.boxed = True
        self.positions = self.position(self.cells)

    def position(self, cells) -> np.ndarray:
        """Flat positions of ``cells`` in the box's zero-padded FFT array (row length my)."""
        i0, j0 = self.origin
        return (self.i[cells] - i0) * self.embedded[1] + (self.j[cells] - j0)

    def add(self, cells, front) -> None:
        """Append broken cells (break order) and make the box cover them and the front."""
        self.cells = np.concatenate((self.cells, cells))
        both = np.concatenate((self.cells, front))
        if not self.boxed or not self._covers(both):
            self._rebox(both)
        else:
            self.positions = np.concatenate((self.positions, self.position(cells)))

    def apply(self, openings: np.ndarray, front_positions: np.ndarray | None):
        """(C[B, B] w, C[F, B] w) with the front given by its box positions (or None)."""
        values = np.zeros(self.embedded)
        values.ravel()[self.positions] = openings
        product = self.convolver.embedded_product(values, self.box).ravel()
        ahead = product[front_positions] if front_positions is not None else None
        return product[self.positions], ahead


class BrokenSet:
    """The broken cells in break order, their internal faces and C[B, B] (grown by blocks).

    A rock that varies over the plane adds, in break order, ``offset`` (sigma0_i - sigma0: the
    fluid pressure less sigma0 is ``C w + offset``, which drives the flux) and ``leak_off`` (the
    cells' own C' = 2 C_L); both None for a homogeneous rock. ``near_radius`` (element sizes):
    the pairs of cells the near-field preconditioner couples (:data:`NEAR_RADIUS`).
    """

    def __init__(
        self,
        mesh,
        operator,
        transmissibility: np.ndarray,
        *,
        stress_offset: np.ndarray | None = None,
        leak_off: np.ndarray | None = None,
        near_radius: float = NEAR_RADIUS,
    ):
        self.mesh = mesh
        self.near_radius = float(near_radius)
        self.operator = operator
        self._stress_offset = stress_offset
        self._leak_off = leak_off
        self.offset = None if stress_offset is None else np.zeros(0)
        self.leak_off = None if leak_off is None else np.zeros(0)
        self.n_cells = mesh.n_cells
        self.local = np.full(mesh.n_cells, -1, dtype=np.int64)
        self.order = np.zeros(0, dtype=np.int64)
        self.areas = np.zeros(0)
        self.face_a = np.zeros(0, dtype=np.int64)  # local indices
        self.face_b = np.zeros(0, dtype=np.int64)
        self.face_factor = np.zeros(0)  # L_f / l_f
        self._transmissibility = transmissibility
        faces = mesh.faces
        ids = np.arange(faces.shape[0])
        owners = np.concatenate((faces[:, 0], faces[:, 1]))
        others = np.concatenate((faces[:, 1], faces[:, 0]))
        face_ids = np.concatenate((ids, ids))
        order = np.argsort(owners, kind="stable")
        self._cell_face_offsets = np.zeros(mesh.n_cells + 1, dtype=np.int64)
        np.cumsum(np.bincount(owners, minlength=mesh.n_cells), out=self._cell_face_offsets[1:])
        self._cell_face_other = others[order]
        self._cell_face_id = face_ids[order]
        self._capacity = 0
        self._matrix = np.zeros((0, 0))
        self._matrix32 = np.zeros((0, 0), dtype=np.float32)  # its float32 copy (dense only)
        self.convolution = (
            GridConvolution(operator) if getattr(operator, "grid", None) is not None else None
        )
        self.front = np.zeros(0, dtype=np.int64)
        self._front_positions = None
        self._front_block = None  # C[F, B] of a dense operator, kept up to date once computed
        self._near_graph = None  # the mesh's cells within NEAR_RADIUS d of each other (CSR)
        self.near_rows = np.zeros(0, dtype=np.int64)  # local pairs (a, c) of broken near cells
        self.near_cols = np.zeros(0, dtype=np.int64)

    @property
    def size(self) -> int:
        return int(self.order.size)

    @property
    def matrix(self) -> np.ndarray:
        """C[B, B] (n, n), a view of the grown storage."""
        return self._matrix[: self.size, : self.size]

    def columns(self, cells: np.ndarray) -> np.ndarray:
        """C[B, cells] as a C-contiguous (n, k) array. On a uniform grid C is symmetric to the
        last bit (its table is), so the columns are copied from the rows C[cells, B],
        contiguous in memory, and transposed: the same numbers, six times faster than
        gathering k entries of every row of the n x n storage (1.3 ms against 7.7 ms at
        n = 2 000, k = 300). Other operators (symmetric at most to round-off) gather."""
        if self.convolution is not None and self.operator.symmetric:
            return np.ascontiguousarray(self.matrix[cells].T)
        return self.matrix[:, cells]

    def incident(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(owner, other, face id) for every face of ``cells``."""
        starts = self._cell_face_offsets[cells]
        stops = self._cell_face_offsets[cells + 1]
        counts = stops - starts
        total = int(counts.sum())
        position = np.repeat(starts - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
        position = position + np.arange(total)
        owner = np.repeat(cells, counts)
        return owner, self._cell_face_other[position], self._cell_face_id[position]

    def add(self, cells: np.ndarray) -> None:
        cells = np.asarray(cells, dtype=np.int64)
        n, k = self.size, cells.size
        if k == 0:
            return
        if n + k > self._capacity:
            capacity = max(64, self._capacity)
            while capacity < n + k:
                capacity *= 2
            grown = np.zeros((capacity, capacity))
            grown[:n, :n] = self._matrix[:n, :n]
            self._matrix = grown
            if self.convolution is None:
                grown32 = np.zeros((capacity, capacity), dtype=np.float32)
                grown32[:n, :n] = self._matrix32[:n, :n]
                self._matrix32 = grown32
            self._capacity = capacity
        new_order = np.concatenate((self.order, cells))
        self._matrix[n : n + k, : n + k] = self.operator.block(cells, new_order)
        if self.operator.symmetric:
            self._matrix[:n, n : n + k] = self._matrix[n : n + k, :n].T
        else:
            self._matrix[:n, n : n + k] = self.operator.block(self.order, cells)
        if self.convolution is None:
            self._matrix32[n : n + k, : n + k] = self._matrix[n : n + k, : n + k]
            self._matrix32[:n, n : n + k] = self._matrix[:n, n : n + k]
        self.local[cells] = np.arange(n, n + k)
        self.order = new_order
        self.areas = np.concatenate((self.areas, self.mesh.areas[cells]))
        if self.offset is not None:
            self.offset = np.concatenate((self.offset, self._stress_offset[cells]))
        if self.leak_off is not None:
            self.leak_off = np.concatenate((self.leak_off, self._leak_off[cells]))
        owner, other, face = self.incident(cells)
        # A face joins when both its cells are broken; count faces between two new cells once.
        keep = (self.local[other] >= 0) & ((self.local[other] < n) | (other > owner))
        self.face_a = np.concatenate((self.face_a, self.local[owner[keep]]))
        self.face_b = np.concatenate((self.face_b, self.local[other[keep]]))
        self.face_factor = np.concatenate((self.face_factor, self._transmissibility[face[keep]]))
        if self._front_block is not None:  # the front's rows gain the new cells' columns
            columns = self.operator.block(self.front, cells)
            self._front_block = np.concatenate((self._front_block, columns), axis=1)
        self._add_near(cells, n)
        if self.convolution is not None:
            self.convolution.add(cells, self.front)

    def _add_near(self, cells: np.ndarray, n_old: int) -> None:
        """Add the near pairs (both orders, and each cell with itself) of the new ``cells``
        (local indices from ``n_old``) to ``near_rows``, ``near_cols``."""
        if self._near_graph is None:
            centroids = self.mesh.centroids
            radius = self.near_radius * float(self.mesh.element_size)
            pairs = scipy.spatial.cKDTree(centroids).query_pairs(radius, output_type="ndarray")
            count = self.n_cells
            rows = np.concatenate((pairs[:, 0], pairs[:, 1], np.arange(count)))
            cols = np.concatenate((pairs[:, 1], pairs[:, 0], np.arange(count)))
            self._near_graph = scipy.sparse.csr_matrix(
                (np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(count, count)
            )
        graph = self._near_graph
        starts, stops = graph.indptr[cells], graph.indptr[cells + 1]
        counts = stops - starts
        owner = np.repeat(cells, counts)
        offset = np.repeat(starts - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
        other = graph.indices[offset + np.arange(int(counts.sum()))]
        keep = self.local[other] >= 0
        a, c = self.local[owner[keep]], self.local[other[keep]]
        back = c < n_old  # pairs with an old cell: add the mirrored entry too
        self.near_rows = np.concatenate((self.near_rows, a, c[back]))
        self.near_cols = np.concatenate((self.near_cols, c, a[back]))

    def near_matrix(self) -> scipy.sparse.csr_matrix:
        """C[B, B] restricted to the pairs of cells within ``near_radius`` element sizes (the
        same entries; zero elsewhere), sparse (n, n)."""
        n = self.size
        values = self.matrix[self.near_rows, self.near_cols]
        return scipy.sparse.csr_matrix((values, (self.near_rows, self.near_cols)), shape=(n, n))

    def set_front(self, front: np.ndarray) -> None:
        """The intact cells whose traction ``tractions(..., front=True)`` returns.

        A dense operator's C[F, B] keeps the rows of the cells that stay in the front (and
        :meth:`add` appends the new cells' columns), so an event computes only the rows of the
        cells that joined the front: the whole block was 6 % of a run on the issue's Delaunay
        mesh, rebuilt at every event."""
        front = np.asarray(front, dtype=np.int64)
        if self._front_block is not None:
            previous = np.full(self.n_cells, -1, dtype=np.int64)
            previous[self.front] = np.arange(self.front.size)
            row = previous[front]
            kept = row >= 0
            block = np.empty((front.size, self.size))
            block[kept] = self._front_block[row[kept]]
            if not np.all(kept):
                block[~kept] = self.operator.block(front[~kept], self.order)
            self._front_block = block
        self.front = front
        if self.convolution is not None:
            if not self.convolution._covers(self.front):
                self.convolution._rebox(np.concatenate((self.order, self.front)))
            self._front_positions = self.convolution.position(self.front)

    def flow_pressure(self, pressure: np.ndarray) -> np.ndarray:
        """The pressure whose differences drive the flux: the net pressure C w, plus the
        stress offset of a varying sigma0 (the fluid pressure less sigma0)."""
        return pressure if self.offset is None else pressure + self.offset

    def jacobian_tractions(self, vector: np.ndarray) -> np.ndarray:
        """C[B, B] v for the Jacobian's products in GMRES: as :meth:`tractions` on a grid;
        with a dense operator from the float32 copy of C[B, B] (to ~1e-7 relative).

        Why float32 is enough there: the product only has to define the Newton direction,
        whose error then shrinks the next residual by the product's relative error instead of
        to zero (inexact Newton); the residual Newton stops on is the float64 one
        (:meth:`tractions`). And why it pays: the dense product reads all of C[B, B] from
        memory, and half the bytes take 0.21 ms instead of 0.72 ms at n = 1 750 (one thread).
        """
        if self.convolution is not None:
            return self.tractions(vector)[0]
        n = self.size
        return (self._matrix32[:n, :n] @ vector.astype(np.float32)).astype(float)

    def tractions(self, openings: np.ndarray, front: bool = False):
        """C[B, B] w, and C[F, B] w for the front cells F (``front=True``; else None)."""
        if self.convolution is not None:
            return self.convolution.apply(openings, self._front_positions if front else None)
        broken = self.matrix @ openings
        ahead = None
        if front:
            if not self.front.size:
                return broken, np.zeros(0)
            if self._front_block is None:
                self._front_block = self.operator.block(self.front, self.order)
            ahead = self._front_block @ openings
        return broken, ahead


# ============================================================================ Newton solver


class StepFailure(Exception):
    """An implicit step did not converge (or broke positivity); the caller shortens it."""


@dataclass
class StepResult:
    openings: np.ndarray
    net_pressure: np.ndarray
    front_traction: np.ndarray
    newton_iterations: int
    linear_iterations: int
    leaked: float


def refresh_cost(n: int) -> float:
    """The cost of building a factor of size n, in GMRES iterations (a model, not a timing, so
    that the solver's choices, and hence the results, do not depend on the machine's load).

    Building (:meth:`NewtonSolver._build`): the sparse product L_k C_near, its sum with S and
    diag(A), and SuperLU's factorisation, about 4.5 us per cell plus 0.3 ms (measured on the
    toughness case's grid Jacobians: 2.1 ms at n = 400, 3.5 ms at 800, 8 ms at 1 600). One GMRES
    iteration: the factor's solve (0.04 ms at n = 400, 0.19 ms at 1 600), the FFT product and
    the Gram-Schmidt and Python-level work, about 0.2 us per cell plus 0.1 ms. The ratio is ~12
    at n = 400, ~18 at 1 600, ~20 for large n.
    """
    factorisation = 4.5e-6 * n + 3e-4
    iteration = 0.2e-6 * n + 1e-4
    return factorisation / iteration


class NearFieldLU:
    """Sparse LU (SuperLU) of the near-field Jacobian ``diag(A) + dt (L_k C_near + S)``.

    Its pattern is structurally symmetric (the faces and the near pairs are), so SuperLU runs
    in its symmetric mode: minimum-degree ordering of A + A^T, the diagonal preferred as pivot
    (threshold 0.1). Measured at n = 1 600 (grid, 8 neighbours): 6 ms to factorise, 0.19 ms a
    solve, 1.9e5 entries in L + U (COLAMD: 21 ms, 0.42 ms, 2.8e5).
    """

    def __init__(self, matrix):
        matrix = scipy.sparse.csc_matrix(matrix)
        self.size = int(matrix.shape[0])
        try:
            self._lu = scipy.sparse.linalg.splu(
                matrix,
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.1,
                options={"SymmetricMode": True},
            )
        except RuntimeError as error:
            raise SolverError(f"near-field factor: {error}") from None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x with P x = rhs."""
        return self._lu.solve(np.asarray(rhs, dtype=float))


@dataclass(eq=False)
class Factor:
    """One stale preconditioner: the near-field LU at step length ``dt``, with the face
    conductivities it was built with, and its cost accounting. It always belongs to the
    current broken set (a factor is rebuilt when cells break), so its rows and faces are
    those of the current Jacobian."""

    lu: NearFieldLU
    dt: float
    conductivity: np.ndarray
    refresh_cost: float  # in GMRES iterations, see refresh_cost
    stale_cost: float = 0.0
    uses: int = 0
    last_used: int = 0
    _ones: np.ndarray | None = None

    def ones_solution(self) -> np.ndarray:
        """P^-1 1 (the mass-defect direction), cached for the factor's life."""
        if self._ones is None:
            self._ones = self.lu.solve(np.ones(self.lu.size))
        return self._ones


class NewtonSolver:
    """Backward-Euler steps of the coupled system for the current broken set.

    Residual (m^3) of cell i: ``A_i (w_i - w_i^old) + dt [L_k(w) C w]_i - dt Q0 s_i +
    V_leak,i`` (s_i the cell's share of the injection, ``injection``); Jacobian
    ``J = diag(A) + dt (L_k C + S)``.

    Linear algebra. J is dense (C couples every pair of broken cells), so a fresh LU per Newton
    iteration costs O(n^3) and would dominate. Instead each Newton system is solved by GMRES
    (right-preconditioned, :mod:`toughcal.elasticity.linalg`) with the matrix-free J (C x by
    the FFT on grids, exact; by a float32 copy of C[B, B] with a dense operator, to ~1e-7, see
    :meth:`BrokenSet.jacobian_tractions`; L_k and S sparse) and a *stale* preconditioner,
    improved by a fresh local block:

    1. the sparse LU (:class:`NearFieldLU`) of the *near-field* Jacobian ``P = diag(A) + dt
       (L_k C_near + S)``, C_near the entries of C between cells within :data:`NEAR_RADIUS`
       element sizes (on a grid the 8 neighbours), from an earlier iteration or step of the
       same broken set (it is rebuilt when cells break: a build costs O(n), about 7 ms at
       n = 1 600). Why the near field is enough: C = C_near + C_far, and the far part of the
       kernel is smooth over the cells, while L_k is a discrete Laplacian that differences
       neighbours' pressures: L_k C_far w is small against L_k C_near w for the rough error
       components, and the few smooth ones left are what GMRES removes in a few iterations.
       Measured on Jacobians of the toughness case (grid, n = 400 to 1 600, dt L_k C / A up to
       3e4): 6-12 GMRES iterations to 1e-6 with the 8 neighbours, 15-27 with the diagonal of C
       alone, against 1 for the exact J. The dense float32 LU of J it replaced took O(n^3) per
       build and O(n^2) per solve (BENCHMARKS.md, issue 19).
    2. with a dense operator (unstructured meshes), then a correction of the residual on the
       cells whose rows the factor gets most wrong, with the current J restricted to them
       (dense, small; on uniform grids it does not pay, see ``grid_stale_limit``, and
       holds only the dry cells under leak-off): the cells with a face whose
       conductivity (~ w^3) changed by more than
       ``stale_ratio`` relative to the median change (a uniform change, as when the whole
       fracture opens, is harmless). This is a two-stage multiplicative preconditioner
       ``x = P^-1 r; x_T += J_TT^-1 (r - J x)_T``; it removes most of the tip's staleness.

    The step length enters globally: with J = diag(A) + dt M and the factor built at dt_f, the
    preconditioned spectrum spreads over [dt/dt_f, 1] when diag(A) matters (viscous regime).
    So up to ``factor_slots`` factors at different step lengths are kept, the one nearest in
    log dt is used, and a new one is built (replacing the least recently used) when none is
    within a factor ``dt_window``. A factor is also rebuilt when it stops paying: once the GMRES
    iterations beyond the baseline accumulated since it was built cost more than building it
    (a deterministic cost model, :func:`refresh_cost`: the choices must not depend on the
    machine's load, or the results would not be reproducible; the baseline is a running mean
    of the iterations fresh factors need in their first three solves), or when GMRES fails.
    The rebuild is at the current step length: in place when that is within
    ``rebuild_window`` of the factor's, else in the other slot (both step lengths in use stay
    served).

    The GMRES tolerance follows Eisenstat and Walker (1996, choice 2): loose while Newton is far
    from the solution, tighter as the residual falls, within [1e-8, 1e-2].
    """

    #: Relative conductivity change beyond which a cell's rows count as stale, and the most
    #: cells corrected by the local block: ``stale_limit`` with a dense operator,
    #: ``grid_stale_limit`` on a uniform grid (FFT products), where the block holds the dry
    #: cells only. Measured on the grid cases at 25 across (in one process): without the
    #: stale cells' block the viscosity case took 9.5 s instead of 10.4 s and the calibrated
    #: toughness case 16.5 s instead of 18.1 s (2 % and 1 % more GMRES iterations, R_eq and
    #: w(0) the same to 9 digits): a GMRES iteration there is an FFT product and a sparse
    #: solve, cheaper than the block's assembly and dense LU. On the issue's Delaunay mesh
    #: (dense products, ~1 ms each) the block saves 6 % (BENCHMARKS.md, issue 19).
    stale_ratio = 1.5
    stale_limit = 300
    grid_stale_limit = 0
    #: Factors kept at different step lengths, and the step ratio each one serves.
    factor_slots = 2
    dt_window = math.inf
    rebuild_window = 1.5
    #: On uniform grids a factor is rebuilt once its waste exceeds this many times the model's
    #: cost of a build (:func:`refresh_cost`); 1 with a dense operator. The waste is counted
    #: against the iterations of a fresh factor's first solves, and later solves of the same
    #: step need more for their tighter Eisenstat-Walker tolerances alone, so the count runs
    #: ahead of the staleness. Measured in one process on the paper's grid cases at 25 across,
    #: 1 / 1.5 / 2 / 3: viscosity 9.38 / 9.22 / 8.98 / 9.07 s, calibrated toughness 15.99 /
    #: 15.14 / 15.41 / 15.58 s, R_eq and w(0) identical to 9 digits (BENCHMARKS.md, issue 19).
    grid_refresh_scale = 2.0
    #: Dimension of the Krylov space (no restarts: a solve that needs more rebuilds the factor).
    krylov_dimension = 40
    #: Eisenstat-Walker forcing (GMRES relative residual): first Newton iteration, smallest.
    initial_forcing = 1e-3
    forcing_floor = 1e-8

    def __init__(
        self,
        broken: BrokenSet,
        settings: HydraulicGrowthSettings,
        source: int,
        *,
        compiled: bool | None = None,
        injection: tuple[np.ndarray, np.ndarray] | None = None,
    ):
        self.broken = broken
        # Assemble the local block by the numba kernel (default: when numba imports; asked at
        # the first block, so that a run without one, as on grids, does not load numba).
        self._compiled = None if compiled is None else bool(compiled)
        self.settings = settings
        self.source = source
        # The broken cells (local indices) the injection enters and their shares (sum 1);
        # by default all of it into ``source`` (toughcal.growth.hydraulic.source_weights).
        if injection is None:
            injection = (np.array([source], dtype=np.int64), np.ones(1))
        self.injection_cells = np.asarray(injection[0], dtype=np.int64)
        self.injection_shares = np.asarray(injection[1], dtype=float)
        self.viscosity = settings.scaled_viscosity
        self.factors: list[Factor] = []
        self.last_factor: Factor | None = None
        self._clock = 0
        self._conductivity = np.zeros(0)
        self.baseline = 4.0  # GMRES iterations of fresh factors (running mean, see below)
        self.counters = {
            "attempts": 0,
            "newton_iterations": 0,
            "gmres_iterations": 0,
            "factorisations": 0,
            "step_failures": 0,
            "location_trials": 0,
        }

    @property
    def compiled(self) -> bool:
        """True if the local block is assembled by the numba kernel (decided on first use)."""
        if self._compiled is None:
            self._compiled = _compiled.available()
        return self._compiled

    def residual(self, openings, pressure, old, dt, source_volume, leak, dry=None) -> np.ndarray:
        """Mass residual (m^3) per cell; for dry cells the constraint ``A_i w_i`` instead."""
        b = self.broken
        face_opening = 0.5 * (openings[b.face_a] + openings[b.face_b])
        conductivity = b.face_factor * np.maximum(face_opening, 0.0) ** 3 / self.viscosity
        pressure = b.flow_pressure(pressure)
        flux = conductivity * (pressure[b.face_a] - pressure[b.face_b])  # a -> b
        outflow = np.bincount(b.face_a, flux, b.size) - np.bincount(b.face_b, flux, b.size)
        residual = b.areas * (openings - old) + dt * outflow + leak
        residual[self.injection_cells] -= source_volume * self.injection_shares
        if dry is not None and np.any(dry):
            residual[dry] = b.areas[dry] * openings[dry]
        return residual

    def _pattern(self):
        """The CSR pattern shared by L_k and S (entries (a, a), (c, c), (a, c), (c, a) of every
        face, duplicates summed) and where each face entry goes, cached per broken set."""
        b = self.broken
        key = b.face_a.size
        if getattr(self, "_pattern_key", None) != (key, b.size):
            n = b.size
            a, c = b.face_a, b.face_b
            rows = np.concatenate((a, c, a, c))
            cols = np.concatenate((a, c, c, a))
            linear = rows * n + cols
            unique, position = np.unique(linear, return_inverse=True)
            indptr = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(np.bincount(unique // n, minlength=n), out=indptr[1:])
            self._pattern_cache = (indptr, (unique % n).astype(np.int64), position, unique.size)
            self._pattern_key = (key, b.size)
        return self._pattern_cache

    def sparse_parts(self, openings, pressure):
        """(L_k, S) as CSR matrices: the weighted Laplacian and the conductivity derivative."""
        b = self.broken
        n = b.size
        a, c = b.face_a, b.face_b
        face_opening = np.maximum(0.5 * (openings[a] + openings[c]), 0.0)
        conductivity = b.face_factor * face_opening**3 / self.viscosity
        derivative = 1.5 * b.face_factor * face_opening**2 / self.viscosity  # dk/dw_a = dk/dw_c
        self._conductivity = conductivity
        indptr, indices, position, size = self._pattern()
        values = np.concatenate((conductivity, conductivity, -conductivity, -conductivity))
        laplacian = scipy.sparse.csr_matrix(
            (np.bincount(position, values, size), indices, indptr), shape=(n, n)
        )
        # outflow_a = k (p_a - p_c): d/dw_a = d/dw_c = dk (p_a - p_c); outflow_c = -outflow_a.
        pressure = b.flow_pressure(pressure)
        difference = derivative * (pressure[a] - pressure[c])
        values = np.concatenate((difference, -difference, difference, -difference))
        sensitivity = scipy.sparse.csr_matrix(
            (np.bincount(position, values, size), indices, indptr), shape=(n, n)
        )
        return laplacian, sensitivity

    def _local_block(self, laplacian, sensitivity, dt, cells, columns) -> np.ndarray:
        """J[T, T] of the cells T (``columns`` = C[:, T]), dense float64."""
        if self.compiled:
            return _compiled.jacobian_block(
                laplacian, sensitivity, columns, dt, self.broken.areas, cells, cells, float, "C"
            )
        block = laplacian[cells] @ columns
        block += sensitivity[cells][:, cells].toarray()
        block *= dt
        block[np.arange(cells.size), np.arange(cells.size)] += self.broken.areas[cells]
        return block

    def _stale_cells(self, factor: Factor) -> np.ndarray:
        """Cells whose Jacobian rows ``factor`` gets most wrong (see the class docstring)."""
        b = self.broken
        limit = self.stale_limit if b.convolution is None else self.grid_stale_limit
        if limit <= 0:
            return np.zeros(0, dtype=np.int64)
        with np.errstate(divide="ignore", invalid="ignore"):
            change = np.log(self._conductivity / factor.conductivity)
        finite = np.isfinite(change)
        if np.any(finite):
            change = np.abs(change - np.median(change[finite]))
        change = np.where(finite, change, np.inf)
        score = np.zeros(b.size)
        np.maximum.at(score, b.face_a, change)
        np.maximum.at(score, b.face_b, change)
        candidates = np.flatnonzero(score > math.log(self.stale_ratio))
        if candidates.size > limit:
            worst = np.argsort(-score[candidates], kind="stable")[:limit]
            candidates = np.sort(candidates[worst])
        return candidates

    def _build(self, laplacian, sensitivity, dt) -> Factor:
        """The near-field factor of the current J (class docstring, item 1)."""
        b = self.broken
        n = b.size
        near = laplacian @ b.near_matrix()
        lu = NearFieldLU(scipy.sparse.diags(b.areas) + dt * (near + sensitivity))
        self.counters["factorisations"] += 1
        scale = self.grid_refresh_scale if b.convolution is not None else 1.0
        return Factor(lu, dt, self._conductivity.copy(), scale * refresh_cost(n))

    def _replace(self, factor: Factor | None, laplacian, sensitivity, dt) -> Factor:
        """Build a factor at dt in place of ``factor`` (or of the least recently used one when
        all slots are taken, or in a free slot)."""
        fresh = self._build(laplacian, sensitivity, dt)
        if factor is None and len(self.factors) >= self.factor_slots:
            factor = min(self.factors, key=lambda item: item.last_used)
        if factor is not None:
            self.factors[self.factors.index(factor)] = fresh
        else:
            self.factors.append(fresh)
        return fresh

    def _linear_solve(self, laplacian, sensitivity, dt, rhs, rtol, dry) -> tuple[np.ndarray, int]:
        """Solve J x = rhs to relative residual ``rtol``; returns (x, GMRES iterations).

        Rows of dry cells are ``A_i e_i`` (the constraint w_i = 0); the factors never hold them
        (they are built from the wet Jacobian), the local block corrects them."""
        b = self.broken
        self._clock += 1
        factor = None
        if self.factors:
            factor = min(self.factors, key=lambda item: abs(math.log(dt / item.dt)))
        if factor is None or abs(math.log(dt / factor.dt)) > math.log(self.dt_window):
            fresh = self._replace(None, laplacian, sensitivity, dt)
            fresh.last_used = self._clock
            self.last_factor = fresh
            return fresh.lu.solve(rhs), 0
        factor.last_used = self._clock
        self.last_factor = factor
        if factor.lu.size < b.size:  # cells broke since it was built: a fresh one (cheap)
            factor = self._replace(factor, laplacian, sensitivity, dt)
            factor.last_used = self._clock
            self.last_factor = factor
        areas = b.areas

        any_dry = bool(np.any(dry))

        def product(vector):
            traction = b.jacobian_tractions(vector)
            result = areas * vector + dt * (laplacian @ traction + sensitivity @ vector)
            if any_dry:
                result[dry] = areas[dry] * vector[dry]
            return result

        apply = product
        precondition = factor.lu.solve
        stale = self._stale_cells(factor)
        if any_dry:
            stale = np.union1d(stale, np.flatnonzero(dry))
        if stale.size:
            columns = b.columns(stale)  # C[:, T]
            block = self._local_block(laplacian, sensitivity, dt, stale, columns)
            if any_dry:
                rows = dry[stale]
                block[rows] = 0.0
                block[np.flatnonzero(rows), np.flatnonzero(rows)] = areas[stale][rows]
            local = scipy.linalg.lu_factor(block, check_finite=False)
            # S[:, T] y as S (y scattered on T): the same sums, without slicing S by columns.
            scattered = np.zeros(b.size)
            cache: dict[str, np.ndarray] = {}

            def precondition(vector):
                x = factor.lu.solve(vector)
                jx = product(x)
                y = scipy.linalg.lu_solve(local, (vector - jx)[stale], check_finite=False)
                x[stale] += y
                # GMRES applies J to the result next: J x_new = J x + J[:, T] y with
                # J[:, T] = diag(A)[:, T] + dt (L_k C[:, T] + S[:, T]), no second FFT.
                scattered[stale] = y
                jx += dt * (laplacian @ (columns @ y) + sensitivity @ scattered)
                jx[stale] += areas[stale] * y
                if any_dry:
                    jx[dry] = areas[dry] * x[dry]
                cache["input"], cache["output"] = x, jx
                return x

            def apply(vector):
                if cache.get("input") is vector:
                    return cache["output"]
                return product(vector)

        solution, iterations, converged = right_preconditioned_gmres(
            apply, precondition, rhs, rtol=rtol, max_iterations=self.krylov_dimension
        )
        self.counters["gmres_iterations"] += iterations
        factor.uses += 1
        if factor.uses <= 3:  # what a fresh factor achieves: the running baseline
            self.baseline += 0.1 * (iterations - self.baseline)
        elif iterations > self.baseline:
            factor.stale_cost += iterations - self.baseline
        if not converged:
            fresh = self._replace(factor, laplacian, sensitivity, dt)
            fresh.last_used = self._clock
            return fresh.lu.solve(rhs), iterations
        if factor.stale_cost > factor.refresh_cost:
            # Rebuild in place near the factor's own step length; far from it, build the new
            # factor in the other slot so that both step lengths stay served.
            near = abs(math.log(dt / factor.dt)) <= math.log(self.rebuild_window)
            if not near:  # its waste came from serving a far step length: the new one will
                factor.stale_cost = 0.0
                factor.last_used = self._clock - 1
            target = factor if near else None
            self._replace(target, laplacian, sensitivity, dt).last_used = self._clock
        return solution, iterations

    def step(self, old, guess, time, dt, exposure) -> StepResult:
        """Solve one step of length dt from openings ``old`` at ``time``.

        With leak-off, cells that cannot hold fluid against it are *dry*: a cell whose opening
        would go negative is held at w = 0 and everything that reaches it leaks off (its
        leak-off is then the remainder, at most the Carter volume); a dry cell rejoins when what
        reaches it exceeds the Carter volume. The set is found by re-solving until it is stable
        (an active-set method for the constraint w >= 0 in the leak-off term).
        """
        settings = self.settings
        b = self.broken
        self.counters["attempts"] += 1
        schedule = settings.injection_schedule
        if schedule is None:
            source_volume = settings.injection_rate * dt
        else:
            source_volume = float(schedule.volume(time + dt)) - float(schedule.volume(time))
        leaking = settings.scaled_leak_off > 0.0 or (
            b.leak_off is not None and bool(np.any(b.leak_off > 0.0))
        )
        if b.leak_off is not None:
            elapsed = np.maximum(time - exposure, 0.0)
            carter = 2.0 * b.leak_off * b.areas * (np.sqrt(elapsed + dt) - np.sqrt(elapsed))
        elif settings.scaled_leak_off > 0.0:
            elapsed = np.maximum(time - exposure, 0.0)
            carter = (
                2.0
                * settings.scaled_leak_off
                * b.areas
                * (np.sqrt(elapsed + dt) - np.sqrt(elapsed))
            )
        else:
            carter = np.zeros(b.size)
        dry = np.zeros(b.size, dtype=bool)
        openings = np.maximum(np.asarray(guess, dtype=float).copy(), 0.0)
        iterations = linear = 0
        for _ in range(_ACTIVE_SET_PASSES):
            openings, pressure, residual, newton, gmres = self._newton(
                old, openings, dt, source_volume, carter, dry
            )
            iterations += newton
            linear += gmres
            if not leaking:
                break
            remainder = self._remainder(openings, pressure, old, dt, source_volume)
            wake = dry & (remainder > carter)
            scale = max(float(np.max(openings)), 1e-300)
            parch = ~dry & (openings < -NEGATIVE_OPENING * scale)
            if not (np.any(wake) or np.any(parch)):
                break
            dry = (dry & ~wake) | parch
            openings = np.where(dry, 0.0, np.maximum(openings, 0.0))
        else:
            raise StepFailure("the set of dry (leaking) cells does not settle")
        leak = carter.copy()
        if np.any(dry):
            leak[dry] = self._remainder(openings, pressure, old, dt, source_volume)[dry]
            if np.any(leak[dry] < -1e-12 * max(source_volume, float(np.max(carter)))):
                raise StepFailure("a dry cell would give fluid (negative opening)")
        # Mass conservation made exact: the fluxes sum to zero identically, so the residuals
        # of the wet cells sum to the step's mass defect m, which is linear in the openings.
        # Each step starts from the previous step's openings, so defects would accumulate;
        # remove m with delta = -m u/(A.u), u ~ J^-1 1 (the preconditioner's; zero on dry
        # cells), which leaves every residual near -m/n (tiny, uniform) instead of
        # correcting one place.
        defect = float(np.sum(residual[~dry]))
        if defect != 0.0 and self.last_factor is not None:
            direction = self.last_factor.ones_solution().copy()
            direction[dry] = 0.0
            weight = float(b.areas @ direction)
            if not weight > 0.0:
                # A stale factor's J^-1 1 can sum to <= 0 (measured -0.087 on a layered run,
                # where skipping the removal left a 4e-8 m^3 defect per step and stopped the
                # run on the ledger): remove m by a uniform shift of the wet cells instead.
                direction = np.where(dry, 0.0, 1.0)
                weight = float(b.areas @ direction)
            if weight > 0.0:
                openings = openings - (defect / weight) * direction
        scale = float(np.max(openings))
        if np.any(openings < -NEGATIVE_OPENING * scale):
            raise StepFailure("negative opening")
        pressure, ahead = b.tractions(openings, front=True)
        return StepResult(openings, pressure, ahead, iterations, linear, float(np.sum(leak)))

    def _remainder(self, openings, pressure, old, dt, source_volume) -> np.ndarray:
        """Per cell, the fluid a step leaves for leak-off: A (w_old - w) - dt outflow + source."""
        remainder = -self.residual(openings, pressure, old, dt, source_volume, 0.0)
        return remainder

    def _newton(self, old, guess, dt, source_volume, leak, dry):
        """Newton's method for one step; returns (w, p, residual, iterations, GMRES)."""
        settings = self.settings
        b = self.broken
        openings = guess.copy()
        pressure, _ = b.tractions(openings)
        residual = self.residual(openings, pressure, old, dt, source_volume, leak, dry)
        residual_norm = float(np.linalg.norm(residual))
        floor = 1e-14 * max(source_volume, float(b.areas @ old))
        linear = 0
        iteration = 0
        previous_size = None
        previous_norm = None
        forcing = self.initial_forcing
        while iteration < settings.max_newton_iterations:
            iteration += 1
            if previous_norm is not None:  # Eisenstat-Walker choice 2 (gamma 0.9, alpha 2)
                candidate = 0.9 * (residual_norm / previous_norm) ** 2
                if 0.9 * forcing**2 > 0.1:
                    candidate = max(candidate, 0.9 * forcing**2)
                forcing = min(max(candidate, self.forcing_floor), 1e-2)
            laplacian, sensitivity = self.sparse_parts(openings, pressure)
            try:
                update, iterations = self._linear_solve(
                    laplacian, sensitivity, dt, -residual, forcing, dry
                )
            except (SolverError, ValueError, np.linalg.LinAlgError) as error:
                raise StepFailure(str(error)) from None
            self.counters["newton_iterations"] += 1
            linear += iterations
            if not np.all(np.isfinite(update)):
                raise StepFailure("non-finite Newton update")
            # Backtracking line search on ||F||: halve the update until the residual decreases.
            fraction = 1.0
            for _ in range(_LINE_SEARCH_HALVINGS + 1):
                trial = openings + fraction * update
                trial_pressure, _ = b.tractions(trial)
                trial_residual = self.residual(
                    trial, trial_pressure, old, dt, source_volume, leak, dry
                )
                trial_norm = float(np.linalg.norm(trial_residual))
                if trial_norm < residual_norm or trial_norm <= floor:
                    break
                fraction *= 0.5
            else:
                raise StepFailure("the Newton update does not reduce the residual")
            openings, pressure = trial, trial_pressure
            previous_norm = residual_norm
            residual, residual_norm = trial_residual, trial_norm
            scale = max(float(np.max(np.abs(openings))), 1e-300)
            size = fraction * float(np.max(np.abs(update)))
            # Remaining error estimate: the update itself, or, once the iteration contracts
            # (rate r = |update|/|previous update| < 1/2, full steps), r/(1 - r) times it.
            estimate = size
            if fraction == 1.0 and previous_size is not None and size < 0.5 * previous_size:
                contraction = size / previous_size
                estimate = size * contraction / (1.0 - contraction)
            previous_size = size
            if estimate <= settings.newton_tolerance * scale:
                return openings, pressure, residual, iteration, linear
            if iteration >= _FAIL_FAST_ITERATIONS and size > 1e-2 * scale:
                raise StepFailure("Newton is not converging (step too long)")
        raise StepFailure(f"Newton did not converge in {settings.max_newton_iterations}")
