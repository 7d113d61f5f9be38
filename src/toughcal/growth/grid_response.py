"""Unit-pressure response on large uniform grids: preconditioned global solves, local updates.

:class:`GridResponse` implements the :class:`~toughcal.growth.response.ElasticResponse` protocol
for square (or rotated) grids of any size:

- **Global solves** of C[B, B] w = 1 by conjugate gradients preconditioned with the restricted
  single layer (:class:`~toughcal.elasticity.calderon.CalderonGridSolver`), warm-started, on the
  bounding box of B grown by ``margin`` cells. The true-residual check of each solve gives the
  tractions C w on that whole box, so the stress at every front cell comes without another FFT.
- **Local updates** (:class:`GridResponseSettings` ``local_updates=True``, for batched
  growth): when cells K break, the opening correction is solved exactly on a patch, the broken
  cells within ``patch_radius`` cells (Chebyshev) of each cluster of K, against the current
  tractions; its tractions are added on a box ``stress_radius`` cells wider (a small FFT).
  What this neglects is the far field of the correction: its 1/r^3 traction tail beyond the
  stress box and the slow global opening change it drives (the fracture grows by |K| cells out
  of |B|): a single update leaves errors of 1e-4 to 3e-3 in the critical pressures near K and
  misses about half of the volume increase. The driver asks for a global solve (``refine``)
  before it raises the volume to the next critical value; the response performs it once the
  cells added by local updates exceed ``level_budget`` times the broken cells (0: before every
  level), so cascades (at fixed volume) and nearby levels are decided on local updates. The
  error this leaves is measured against exact growth in ``benchmarks/results/scale.md``.

It registers itself as the ``iterative`` response of uniform grids
(:func:`~toughcal.growth.response.register_response`): exact, or batched with
:data:`BATCHED_SETTINGS` when the run has a batch window.

Costs: a global solve is (iterations + 1) FFT pairs of the padded box in double precision plus
``iterations`` pairs in single precision (about 6 to 15 iterations from a warm start, nearly
independent of the fracture size); a local update is a dense solve of a few hundred unknowns and
one small FFT per cluster. Memory: a few arrays of the grid's size and the FFT work arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.spatial

from toughcal.elasticity.calderon import CalderonGridSolver
from toughcal.elasticity.operators import GridOperator
from toughcal.elasticity.toeplitz import ToeplitzConvolver
from toughcal.growth.response import ResponseRequest, register_response
from toughcal.validation import (
    InputError,
    SolverError,
    check_choice,
    check_finite,
    check_integer,
    check_nonnegative,
    check_positive,
)

__all__ = [
    "BATCHED_LEVEL_BUDGET",
    "BATCHED_SETTINGS",
    "BATCHED_SOLVE_TOLERANCE",
    "GridResponse",
    "GridResponseSettings",
]

#: Patches up to this many cells, spanning at most _DENSE_REACH cells, are solved by Cholesky.
_DENSE_LIMIT = 1200
_DENSE_REACH = 48


#: Relative residual of the global solves of batched growth (``batch_tolerance > 0``): critical
#: pressures to about 1.5e-6 (measured at R = 60 d: BENCHMARKS.md, "Solve tolerance against
#: accuracy"), 600 times inside the batch window of 1e-3. It was 1e-6 (3e-7) until the FFT
#: products lost their dispatch overhead (18 December 2026); 1e-5 saves 15 % of the CG
#: iterations of growth to R = 40 d (3 095 against 3 632) with the same events and final R_eq.
BATCHED_SOLVE_TOLERANCE = 1e-5
#: Batched growth: cells added by local updates (fraction of the broken cells) before a volume
#: level needs a global solve (:attr:`GridResponseSettings.level_budget`).
BATCHED_LEVEL_BUDGET = 1e-2


@dataclass(frozen=True)
class GridResponseSettings:
    """The tuning knobs of :class:`GridResponse` (defaults: exact growth, global solves only).

    preconditioner, preconditioner_precision : see :class:`CalderonGridSolver`.
    local_updates : decide cascades on local patch updates (approximate; for batched growth),
        once the fracture has ``local_threshold`` broken cells (below, a global solve costs less
        than the patch solves). Measured growth time with local updates from 4 000 / 6 000 /
        8 000 cells / never: R = 40 d (5 053 cells) 1.80 / 1.64 / 1.64 / 1.64 s, R = 60 d
        5.26 / 5.00 / 5.19 s, R = 80 d 9.73 / 9.79 / 9.87 / 16.2 s (solves to 1e-6; batched
        growth's default is 6 000, 4 000 before the FFT products got cheaper).
    level_budget : with local updates, volume levels are decided on them too until the cells
        they added since the last global solve exceed this fraction of the broken cells (0:
        a global solve before every level). The neglected far field makes the volume too small
        by about 0.8/n per such cell, so this bounds the error of the levels' critical volumes
        at about 0.8 level_budget (batched growth uses 1e-2; measured radius differences from
        exact growth <= 0.05 % at R = 80 d, 0.10 % with 3e-2).
    patch_radius, stress_radius : the local update's patch and traction-box radii (cells).
    margin : cells by which the global box exceeds the broken set's bounding box (at least
        1, so that the front's tractions come with the solve; batched growth uses 2: R = 40 d
        2-4 % faster than with 3, the same events, R = 80 d the same time).
    tip_fraction : warm start of a new cell's opening, times its broken neighbours' mean.
    """

    preconditioner: str = "calderon"
    preconditioner_precision: str = "single"
    local_updates: bool = False
    patch_radius: int = 8
    stress_radius: int = 16
    margin: int = 3
    tip_fraction: float = 0.6
    local_threshold: int = 4000
    level_budget: float = 0.0

    def __post_init__(self) -> None:
        def put(name, value):
            object.__setattr__(self, name, value)

        check_choice("preconditioner", self.preconditioner, CalderonGridSolver.PRECONDITIONERS)
        check_choice(
            "preconditioner_precision", self.preconditioner_precision, ("single", "double")
        )
        if not isinstance(self.local_updates, bool | np.bool_):
            raise InputError("local_updates", self.local_updates, "must be True or False")
        put("local_updates", bool(self.local_updates))
        for name in ("patch_radius", "stress_radius", "margin"):
            value = getattr(self, name)
            number = check_finite(name, value)
            if int(number) != number or number < 1:
                raise InputError(name, value, "must be an integer >= 1 (cells)")
            put(name, int(number))
        put("tip_fraction", check_nonnegative("tip_fraction", self.tip_fraction))
        put("local_threshold", check_integer("local_threshold", self.local_threshold, 0))
        put("level_budget", check_nonnegative("level_budget", self.level_budget))


#: The settings of batched growth: local updates from 6 000 broken cells, levels within
#: :data:`BATCHED_LEVEL_BUDGET`, a global box 2 cells wider than the fracture.
BATCHED_SETTINGS = GridResponseSettings(
    local_updates=True, level_budget=BATCHED_LEVEL_BUDGET, local_threshold=6000, margin=2
)


class GridResponse:
    """Unit-pressure response on a uniform grid (module docstring).

    Parameters
    ----------
    operator : the grid's :class:`~toughcal.elasticity.operators.GridOperator`.
    tolerance : relative residual of every global solve (1e-12 reproduces exact growth's break
        sequence; batched growth uses :data:`BATCHED_SOLVE_TOLERANCE`, 1e-5: critical pressures
        to ~1.5e-6).
    settings : the tuning knobs, a :class:`GridResponseSettings` (default: exact growth).
    """

    def __init__(
        self,
        operator,
        tolerance: float = 1e-12,
        *,
        settings: GridResponseSettings | None = None,
    ):
        settings = GridResponseSettings() if settings is None else settings
        if not isinstance(settings, GridResponseSettings):
            raise InputError("settings", settings, "must be a GridResponseSettings")
        self.settings = settings
        self.solver = CalderonGridSolver(
            operator,
            preconditioner=settings.preconditioner,
            preconditioner_precision=settings.preconditioner_precision,
        )
        self.operator = operator
        self.mesh = operator.mesh
        self.grid = operator.grid
        self.n_cells = int(self.mesh.n_cells)
        self.tolerance = check_positive("tolerance", tolerance)
        capacity = 1024
        self._cells = np.zeros(capacity, dtype=np.int64)  # broken cells in order (a buffer)
        self._openings = np.zeros(capacity)  # their current openings: solved + local + guesses
        self._size = 0
        self._position = np.full(self.n_cells, -1, dtype=np.int64)
        self._broken = np.zeros(self.grid.shape, dtype=bool)
        self._solution = None  # RestrictedGridSolution of the last global solve
        self._stale = False  # cells were added without any update: a global solve is due
        self._pending = False  # local updates since the last global solve
        self._local_cells = 0  # cells added by them
        self._local_tractions = np.zeros(self.n_cells)
        self._local_convolver = ToeplitzConvolver(operator.table, operator.workers, even=True)
        self._small_table: np.ndarray | None = None
        self._local_solver = self.solver.sibling()
        #: iterations of every global solve, and the number of local updates (for benchmarks)
        self.iterations: list[int] = []
        self.local_update_count = 0

    @property
    def broken_order(self) -> np.ndarray:
        """Broken cells in the order they were added (a view: valid until the next change)."""
        return self._cells[: self._size]

    @property
    def local_updates(self) -> bool:
        """True if cascades may be decided on local patch updates (``settings.local_updates``)."""
        return self.settings.local_updates

    @property
    def approximate(self) -> bool:
        """True while local updates stand in for a global solve."""
        return self._pending

    # -- protocol ---------------------------------------------------------------------------------
    def add_broken(self, cells: np.ndarray) -> None:
        cells = np.asarray(cells, dtype=np.int64)
        if cells.size == 0:
            return
        if np.any(self._position[cells] >= 0):
            raise InputError("cells", "already broken", "each cell breaks once")
        start, stop = self._size, self._size + cells.size
        if stop > self._cells.size:
            capacity = max(2 * self._cells.size, stop)
            self._cells = np.concatenate(
                (self._cells, np.zeros(capacity - self._cells.size, dtype=np.int64))
            )
            self._openings = np.concatenate(
                (self._openings, np.zeros(capacity - self._openings.size))
            )
        self._cells[start:stop] = cells
        self._openings[start:stop] = 0.0
        self._position[cells] = np.arange(start, stop)
        self._size = stop
        i, j = self.grid.cell_ij(cells)
        self._broken[i, j] = True
        if (
            self.settings.local_updates
            and self._solution is not None
            and not self._stale
            and stop >= self.settings.local_threshold
            and self._local_update(cells)
        ):
            self._pending = True
            self._local_cells += cells.size
            return
        # No local update: a global solve is due; warm-start the new cells near their neighbours.
        if start:
            self._openings[start:stop] = self.settings.tip_fraction * self._neighbour_mean(
                cells, start
            )
        self._stale = True

    def unit_openings(self) -> np.ndarray:
        """Openings of the broken cells (a view: valid until the next change)."""
        if self._size == 0:
            return np.zeros(0)
        if self._stale or self._solution is None:
            self._global_solve()
        return self._openings[: self._size]

    def unit_stress(self, cells: np.ndarray) -> np.ndarray:
        cells = np.asarray(cells, dtype=np.int64)
        if self._stale or self._solution is None:
            self._global_solve()
        tractions = self._solution.tractions_at(self.grid, cells)
        if tractions is None and self._pending:
            self._global_solve()
            tractions = self._solution.tractions_at(self.grid, cells)
        if tractions is None:  # cells outside the box: one full product
            full = np.zeros(self.n_cells)
            full[self.broken_order] = self.unit_openings()
            return -self.operator.matvec(full)[cells]
        if self._pending:
            tractions = tractions + self._local_tractions[cells]
        return -tractions

    def load_openings(self, load: np.ndarray) -> np.ndarray:
        """Openings under the tractions ``load`` on the broken cells (a varying sigma0)."""
        solution = self.solver.solve(
            self.broken_order,
            np.asarray(load, dtype=float),
            tolerance=self.tolerance,
            margin=self.settings.margin,
        )
        return solution.openings

    def load_stress(self, openings: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Tensile stress at ``cells`` induced by ``openings`` of the broken cells."""
        full = np.zeros(self.n_cells)
        full[self.broken_order] = openings
        return -self.operator.matvec(full)[np.asarray(cells, dtype=np.int64)]

    def refine(self, force: bool = False) -> bool:
        """Replace local updates by a global solve; True if it did (the answer changed).

        The driver calls this before each volume level (and with ``force`` at the end). Unless
        forced, the solve is skipped while the cells added by local updates since the last one
        are fewer than ``level_budget`` times the broken cells (default 0: always solve).
        """
        if not self._pending:
            return False
        if not force and self._local_cells < self.settings.level_budget * self._size:
            return False
        self._global_solve()
        return True

    # -- internals --------------------------------------------------------------------------------
    def _neighbour_mean(self, cells, known_count):
        """Mean opening of each cell's broken edge neighbours among the first ``known_count``."""
        offsets, indices = self.mesh.neighbour_offsets, self.mesh.neighbour_indices
        counts = np.diff(offsets)[cells]
        owner = np.repeat(np.arange(cells.size), counts)
        index = np.repeat(offsets[cells] - np.cumsum(np.concatenate(([0], counts[:-1]))), counts)
        neighbours = indices[index + np.arange(counts.sum())]
        position = self._position[neighbours]
        known = (position >= 0) & (position < known_count)
        values = np.zeros(neighbours.size)
        values[known] = self._openings[position[known]]
        total = np.bincount(owner, weights=values, minlength=cells.size)
        number = np.bincount(owner, weights=known.astype(float), minlength=cells.size)
        return np.where(number > 0, total / np.maximum(number, 1.0), 0.0)

    def _global_solve(self) -> None:
        current = self._openings[: self._size]
        initial = current.copy() if np.any(current) else None
        self._solution = self.solver.solve(
            self.broken_order,
            np.ones(self._size),
            initial=initial,
            tolerance=self.tolerance,
            margin=self.settings.margin,
        )
        self.iterations.append(self._solution.iterations)
        self._openings[: self._size] = self._solution.openings
        if self._pending:
            self._local_tractions.fill(0.0)
        self._stale = self._pending = False
        self._local_cells = 0

    def _patch_matrix(self, pi: np.ndarray, pj: np.ndarray) -> np.ndarray | None:
        """C[P, P] for patch cells (pi, pj) from the table of small offsets (one flat gather),
        or None if the patch spans more than ``_DENSE_REACH`` cells (then CG is used)."""
        reach = _DENSE_REACH
        if pi.max() - pi.min() > reach or pj.max() - pj.min() > reach:
            return None
        if self._small_table is None:
            nx, ny = self.grid.shape
            kx, ky = min(reach, nx - 1), min(reach, ny - 1)
            self._small_table = np.ascontiguousarray(
                self.operator.table[nx - 1 - kx : nx + kx, ny - 1 - ky : ny + ky]
            ).ravel()
            self._small_shape = (kx, ky)
        kx, ky = self._small_shape
        width = 2 * ky + 1
        code = pi * width + pj
        return self._small_table.take(code[:, None] - code[None, :] + (kx * width + ky))

    def _clusters(self, i, j) -> list[np.ndarray]:
        """Groups of new cells whose patches would overlap (Chebyshev distance <= 2 radius)."""
        if i.size == 1:
            return [np.zeros(1, dtype=np.int64)]
        points = np.stack([i, j], axis=1).astype(np.float64)
        pairs = scipy.spatial.cKDTree(points).query_pairs(
            2 * self.settings.patch_radius + 1, p=np.inf, output_type="ndarray"
        )
        graph = scipy.sparse.coo_matrix(
            (np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(i.size, i.size)
        )
        count, labels = scipy.sparse.csgraph.connected_components(graph, directed=False)
        order = np.argsort(labels, kind="stable")
        return np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)

    def _local_update(self, cells) -> bool:
        """Patch solves for the new ``cells``; False (nothing changed) if a patch leaves the box."""
        nx, ny = self.grid.shape
        i, j = self.grid.cell_ij(cells)
        (bi, bj), (bx, by) = self._solution.box_origin, self._solution.box_tractions.shape
        radius, reach = self.settings.patch_radius, self.settings.stress_radius
        patches = []
        for group in self._clusters(i, j):
            lo_i, hi_i = (
                max(int(i[group].min()) - radius, 0),
                min(int(i[group].max()) + radius, nx - 1),
            )
            lo_j, hi_j = (
                max(int(j[group].min()) - radius, 0),
                min(int(j[group].max()) + radius, ny - 1),
            )
            pi, pj = np.nonzero(self._broken[lo_i : hi_i + 1, lo_j : hi_j + 1])
            pi, pj = pi + lo_i, pj + lo_j
            if pi.min() < bi or pj.min() < bj or pi.max() >= bi + bx or pj.max() >= bj + by:
                return False
            patches.append(((lo_i, lo_j), (hi_i - lo_i + 1, hi_j - lo_j + 1), pi, pj))
        for (lo_i, lo_j), shape, pi, pj in patches:
            patch = self.grid.cell_index(pi, pj)
            tractions = (
                self._solution.box_tractions[pi - bi, pj - bj] + self._local_tractions[patch]
            )
            matrix = self._patch_matrix(pi, pj) if patch.size <= _DENSE_LIMIT else None
            if matrix is not None:
                try:
                    factor = scipy.linalg.cho_factor(matrix, lower=True, check_finite=False)
                except np.linalg.LinAlgError as error:
                    raise SolverError(
                        f"local update: patch matrix not positive definite ({error})"
                    ) from None
                correction = scipy.linalg.cho_solve(factor, 1.0 - tractions, check_finite=False)
            else:  # large clusters: preconditioned CG on the patch's box
                correction = self._local_solver.solve(
                    patch, 1.0 - tractions, tolerance=1e-8, margin=0
                ).openings
            self._openings[self._position[patch]] += correction
            # Its tractions on a box `reach` cells wider than the patch (one small FFT).
            oi, oj = max(lo_i - reach, 0), max(lo_j - reach, 0)
            ei = min(lo_i + shape[0] - 1 + reach, nx - 1)
            ej = min(lo_j + shape[1] - 1 + reach, ny - 1)
            box = np.zeros((ei - oi + 1, ej - oj + 1))
            box[pi - oi, pj - oj] = correction
            product = self._local_convolver(box)
            rows = (np.arange(oi, ei + 1) * ny)[:, None] + np.arange(oj, ej + 1)[None, :]
            self._local_tractions[rows.ravel()] += product.ravel()
        self.local_update_count += 1
        return True


def _grid_response(operator: GridOperator, request: ResponseRequest) -> GridResponse:
    """``--response iterative`` on uniform grids: every event solved to 1e-12 (exact growth), or
    with a batch window (``batch_tolerance > 0``) cascades and levels within
    :data:`BATCHED_LEVEL_BUDGET` decided on local updates, global solves to 1e-5."""
    if request.batch_tolerance > 0.0:
        return GridResponse(operator, tolerance=BATCHED_SOLVE_TOLERANCE, settings=BATCHED_SETTINGS)
    return GridResponse(operator, tolerance=1e-12)


def _is_grid_operator(operator) -> bool:
    return isinstance(operator, GridOperator)


register_response("iterative", _grid_response, accepts=_is_grid_operator)
