"""Fluid-driven growth by the tensile-strength rule: lubrication flow + displacement discontinuity.

The distinct-element-like model of docs/physics.md section 4 with a viscous fluid. Broken cells B
carry
a uniform opening w_i >= 0 and a fluid pressure p_i; elasticity ties them through the collocation
matrix, ``p_i - sigma0 = (C[B, B] w)_i``, so the openings are the unknowns and the net pressure
``p_net = C[B, B] w`` follows. Fluid flows between broken cells that share an edge.

Discretisation (finite volume on the mesh)
------------------------------------------
Mass balance of broken cell i over a time step [t, t + dt] (backward Euler)::

    A_i (w_i - w_i^old) + dt * sum_faces k_f (p_i - p_j) = dt Q0 s_i - V_leak,i

with the two-point flux ``k_f (p_i - p_j)`` through face f between i and j: the cubic law
``q = -(w^3/mu') grad p`` integrated over the face, ``k_f = (w_f^3/mu') L_f / l_f`` with L_f the
face length and l_f the centroid-to-centroid distance (exact for the square grids' orthogonal
faces; on other meshes the usual two-point approximation). The face opening is the arithmetic
mean ``w_f = (w_i + w_j)/2``: it is the linear interpolation of the cell openings at the face
(second order for a smooth profile), and, unlike a harmonic mean or the minimum, it lets fluid
enter a cell that has just broken with zero opening, which is how the fracture advances.
The pressure differences do not depend on sigma0, so the flux uses the net pressure.

The injection ``Q0`` enters the source cell (the cell containing the injection point: s_i = 1)
when the point is its centroid, as on every built-in family; otherwise it is shared among the
cells near the point so that the source's centre of mass is the point (:func:`source_weights`,
s_i the shares). Carter
leak-off (optional) removes ``V_leak,i = 2 C' A_i (sqrt(t + dt - t0_i) - sqrt(t - t0_i))`` over a
step from a cell exposed at t0_i (its break time; the reference solution's arrival time for the
initial disc), the exact integral of the leak-off rate ``C'/sqrt(t - t0_i)`` (C' = 2 C_L).

Summed over the cells the fluxes cancel face by face, so the discrete system conserves mass
exactly; the driver checks ``injected = stored + leaked`` to 1e-6 relative after every step and
raises :class:`~toughcal.validation.SolverError` otherwise.

Nonlinear and linear solves
---------------------------
Each step is solved by Newton's method on the openings, with a backtracking line search on the
residual norm, Eisenstat-Walker forcing of the inner tolerance, and a stopping test on the
estimated remaining error of the openings (``newton_tolerance``). The Jacobian
``J = diag(A) + dt (L_k C[B, B] + S)`` (L_k the weighted graph Laplacian of the faces, S the
sparse derivative of the conductivities) is dense; see :class:`NewtonSolver` for how its systems
are solved without a factorisation per iteration (GMRES, stale sparse LU factors of the
near-field Jacobian, a fresh local block at the tip).

Time stepping and break timing
------------------------------
A front cell j (intact, sharing an edge with B) breaks when its effective tensile stress reaches
its strength, ``sigma_eff_j = sigma_j + p_ahead_j >= sigma_t_j``, with ``sigma_j = -sigma0 -
(C[j, B] w)`` and p_ahead the area-weighted fluid pressure of its broken neighbours
(``fracture``, default) or the pore pressure (``pore``). The criterion is tracked as the
normalised excess ``g_j = (sigma_eff_j - sigma_t_j)/|sigma_t_j|``.

Steps never end with a front cell above its strength by more than ``break_tolerance``: a step
that would is rejected and retried shorter (secant on the step length), so that no crossing is
skipped. The next crossing is predicted from the last three accepted values of every front cell
(the quadratic through them: after a break the excess first dips, as the new cell's suction
draws fluid, then rises concavely, and a linear prediction would fall short again and again),
and a step is cut to land on it. When the most loaded cell ends a step within the tolerance of
its strength it breaks with its symmetric ties (within ``tie_tolerance``, 1e-6 relative: above
the ~1e-7 accuracy of the solution, so that inexact solves cannot split a symmetric orbit), and
so does every cell at or above its strength; a cell merely within the tolerance below its
strength waits for its own crossing, so that which cells break does not depend on where a step
landed. A step shorter than ``time_tolerance`` times the time is accepted even above strength (a
crossing inside a very fast transient). New cells start with zero opening; their net pressure
``C[j, B] w`` is then negative (the suction that draws the fluid in), and Newton starts them
from a one-cell fill estimate.

Otherwise steps grow by up to ``max_step_growth`` when Newton converges quickly and the openings
of open cells change by less than ``max_opening_change`` (relative to the largest opening); the
first step after a break is at most the interval between the last two breaks; steps are cut to
land on snapshot times and the final time.

Openings stay >= 0: a step whose solution has a negative opening (beyond round-off, 1e-9 of the
largest opening) is rejected and repeated with half the step. The net pressure is free to be
negative (near a viscous tip it is). Every choice of the solver is deterministic (no timing
enters), so runs are reproducible bit for bit.
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import dataclass
from typing import Any, Unpack

import numpy as np

from toughcal._runtime import single_threaded
from toughcal.growth.history import HydraulicHistory, RunHooks, equivalent_radius, run_hooks
from toughcal.growth.hydraulic_settings import (
    MASS_BALANCE_TOLERANCE,
    HydraulicGrowthSettings,
    HydraulicInitialState,
)
from toughcal.growth.hydraulic_solver import BrokenSet, NewtonSolver, StepFailure
from toughcal.growth.toughness import boundary_cells, check_strength_field
from toughcal.validation import InputError, SolverError, check_float_array

__all__ = [
    "grow_hydraulic",
    "source_cell",
    "source_weights",
    "SOURCE_SHARE_RADIUS",
    "face_transmissibility",
]


def source_cell(mesh, point) -> int:
    """Index of the cell containing ``point`` (the nearest centroid's cell if on an edge).

    Raises InputError if the point lies outside every cell.
    """
    point = np.asarray(point, dtype=float)
    distance = np.hypot(*(mesh.centroids - point).T)
    for cell in np.argsort(distance)[:8]:
        polygon = mesh.cell_polygon(int(cell))
        edges = np.roll(polygon, -1, axis=0) - polygon
        relative = point - polygon
        cross = edges[:, 0] * relative[:, 1] - edges[:, 1] * relative[:, 0]
        scale = np.linalg.norm(edges, axis=1) * mesh.element_size
        if np.all(cross >= -1e-12 * scale):
            return int(cell)
    raise InputError("injection_point", tuple(point.tolist()), "must lie inside the mesh")


#: Cells whose centroids lie within this many element sizes of the injection point share the
#: injection when the point is not the centroid of the cell containing it (:func:`source_weights`).
SOURCE_SHARE_RADIUS = 1.5


def source_weights(mesh, point, candidates=None) -> tuple[np.ndarray, np.ndarray]:
    """The cells the injection enters and the share of each, (cells, weights) with weights >= 0
    summing to 1.

    A point at the centroid of the cell containing it (every built-in mesh family puts a
    centroid on the injection point) feeds that cell alone. Elsewhere, as on a user's mesh, a
    single cell would put the source up to an element size off the point, and the fracture
    centres on its source: on the issue's jittered Delaunay mesh the containing triangles'
    centroids are 0.62 d and 0.93 d from the injection point (seeds 1 and 2). So the injection
    is shared among the cells whose centroids are within :data:`SOURCE_SHARE_RADIUS` element
    sizes, with the shares' centre of mass on the point: of all weights w with sum(w) = 1 and
    sum(w_i (c_i - x0)) = 0, those that minimise sum(w_i^2 |c_i - x0|^2) (a near cell takes
    more; four squares around a shared vertex take a quarter each), cells with a negative
    weight dropped one at a time (the most negative first) until all are >= 0. If no such
    weights exist, the containing cell alone. ``candidates`` (optional, boolean (n_cells,)):
    the cells allowed to share (the initial broken set).
    """
    cell = source_cell(mesh, point)
    point = np.asarray(point, dtype=float)
    d = float(mesh.element_size)
    offsets = (np.asarray(mesh.centroids, dtype=float) - point) / d
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    if distance[cell] <= 1e-9:
        return np.array([cell], dtype=np.int64), np.ones(1)
    near = distance <= SOURCE_SHARE_RADIUS
    if candidates is not None:
        near &= np.asarray(candidates, dtype=bool)
    near[cell] = True
    cells = np.flatnonzero(near)
    while cells.size >= 3:
        offset = offsets[cells]
        inverse = 1.0 / distance[cells] ** 2  # D^-1
        constraints = np.vstack((np.ones(cells.size), offset.T))  # A (3, k)
        gram = (constraints * inverse) @ constraints.T
        try:
            multipliers = np.linalg.solve(gram, np.array([1.0, 0.0, 0.0]))
        except np.linalg.LinAlgError:
            break  # the centroids are collinear: no centre of mass off their line
        weights = inverse * (constraints.T @ multipliers)
        if np.all(weights >= 0.0):
            keep = weights > 0.0
            return cells[keep], weights[keep] / weights[keep].sum()
        cells = np.delete(cells, int(np.argmin(weights)))
    return np.array([cell], dtype=np.int64), np.ones(1)


def face_transmissibility(mesh) -> np.ndarray:
    """Geometric factor L_f / l_f of every face (n_faces,): face length over the distance between
    the centroids of its two cells (dimensionless)."""
    a, b = mesh.faces[:, 0], mesh.faces[:, 1]
    distance = np.linalg.norm(mesh.centroids[a] - mesh.centroids[b], axis=1)
    return np.asarray(mesh.face_lengths, dtype=float) / distance


# ============================================================================ the driver


@dataclass(frozen=True, eq=False)
class _State:
    """The committed state of a run; replaced whole (one assignment), so that an interrupt
    always finds a consistent one. Counts say how much of the append-only records it owns."""

    time: float
    openings: np.ndarray  # (broken_count,) in break order
    net_pressure: np.ndarray
    leaked: float
    broken_count: int
    n_events: int
    n_steps: int
    n_snapshots: int


class _Recorder:
    """Append-only records of events, steps and snapshots."""

    def __init__(self, n_cells: int):
        self.break_event = np.full(n_cells, -1, dtype=np.int64)
        self.break_net_pressure = np.zeros(n_cells)
        self.break_effective_stress = np.zeros(n_cells)
        # (volume, time, source net pressure, broken count, cascade)
        self.events: list[tuple] = []
        # (time, dt, R_eq, w_src, p_src, injected, stored, leaked, newton, linear, broken)
        self.steps: list[tuple] = []
        # (time, full openings, full net pressures)
        self.snapshots: list[tuple] = []

    def event(self, cells, ahead_net_pressure, effective_stress, row) -> None:
        index = len(self.events)
        self.break_event[cells] = index
        self.break_net_pressure[cells] = ahead_net_pressure
        self.break_effective_stress[cells] = effective_stress
        self.events.append(row)

    def truncate(self, state: _State) -> None:
        """Forget what the committed state does not own (after an interrupt)."""
        undone = self.break_event >= state.n_events
        self.break_event[undone] = -1
        self.break_net_pressure[undone] = 0.0
        self.break_effective_stress[undone] = 0.0
        del self.events[state.n_events :]
        del self.steps[state.n_steps :]
        del self.snapshots[state.n_snapshots :]


def _column(rows, index, dtype=float) -> np.ndarray:
    return np.asarray([row[index] for row in rows], dtype=dtype)


def grow_hydraulic(
    mesh,
    operator,
    tensile_strength: np.ndarray,
    settings: HydraulicGrowthSettings,
    initial: HydraulicInitialState,
    *,
    metadata: dict[str, Any] | None = None,
    confining_stress: np.ndarray | None = None,
    leak_off: np.ndarray | None = None,
    **hooks: Unpack[RunHooks],
) -> HydraulicHistory:
    """Grow a fluid-driven fracture by the tensile-strength rule; return its history.

    ``operator`` is the elasticity operator of ``mesh`` (:func:`toughcal.elasticity.make_operator`
    with E'); ``tensile_strength`` the per-cell strength (Pa, (n_cells,)); ``initial`` the broken
    disc and its fluid (see :func:`toughcal.growth.hydraulic_runner.reference_initial_state`).
    ``hooks`` (:class:`~toughcal.growth.history.RunHooks`): ``progress(fraction, info)`` is
    called after every accepted step; ``checkpoint(history)`` receives the partial history
    (status ``running``) every ``checkpoint_interval`` seconds of wall time. A KeyboardInterrupt
    ends the run cleanly at the last accepted step: the history so far is returned with status
    ``interrupted``.

    A rock that varies over the plane: ``confining_stress`` (Pa) and ``leak_off`` (C_L, m/s^1/2)
    per cell (n_cells,). The net loading of broken cell i is then ``p_i - sigma0_i = (C w)_i``
    (the history's net pressures are per cell), the flux is driven by the fluid pressure
    ``C w + sigma0_i``, the effective stress of a front cell uses its own sigma0_j and each cell
    leaks off with its own C_L (docs/layers.md).

    BLAS runs on one thread (as in the toughness driver): reproducible bit for bit, and the
    machine's other cores stay free for other runs.
    """
    with single_threaded():
        run = _Run(
            mesh,
            operator,
            tensile_strength,
            settings,
            initial,
            metadata,
            confining_stress,
            leak_off,
        )
        hooks = run_hooks(hooks)
        return run.run(hooks["progress"], hooks["checkpoint"], hooks["checkpoint_interval"])


def _rock_arrays(mesh, settings, confining_stress, leak_off):
    """(sigma0_i - sigma0, C'_i) per cell of a varying rock, each None where it is uniform at
    the settings' value."""
    offset = coefficients = None
    if confining_stress is not None:
        field = check_float_array("confining_stress", confining_stress, (mesh.n_cells,))
        if np.any(field < 0.0):
            raise InputError("confining_stress", float(field.min()), "must be >= 0 Pa everywhere")
        offset = field - settings.confining_stress
        if not np.any(offset):
            offset = None
    if leak_off is not None:
        field = check_float_array("leak_off", leak_off, (mesh.n_cells,))
        if np.any(field < 0.0):
            raise InputError("leak_off", float(field.min()), "must be >= 0 m/s^1/2 everywhere")
        coefficients = 2.0 * field
        if np.all(coefficients == settings.scaled_leak_off):
            coefficients = None
    return offset, coefficients


class _Run:
    def __init__(
        self, mesh, operator, strength, settings, initial, metadata, confining_stress, leak_off
    ):
        n_cells = mesh.n_cells
        strength = check_strength_field(strength, n_cells)
        if getattr(operator, "mesh", None) is not mesh:
            raise InputError("operator", type(operator).__name__, "must be the operator of mesh")
        if np.any(initial.cells >= n_cells) or np.any(initial.cells < 0):
            raise InputError("initial.cells", "indices", f"must be in [0, {n_cells})")
        self.mesh = mesh
        self.strength = strength
        self.settings = settings
        self.initial = initial
        self.metadata = dict(metadata or {})
        self.on_boundary = boundary_cells(mesh)
        if np.any(self.on_boundary[initial.cells]):
            raise InputError("domain_size", "mesh", "must be larger than the initial broken disc")
        self.source_cell = source_cell(mesh, settings.injection_point)
        if not np.any(initial.cells == self.source_cell):
            raise InputError(
                "initial.cells", "source cell", "the initial broken set must contain the source"
            )
        if settings.final_time is not None and settings.final_time <= initial.time:
            raise InputError(
                "final_time",
                settings.final_time,
                f"must be later than the initial time {initial.time:.6g} s",
            )
        self.stress_offset, leak_coefficients = _rock_arrays(
            mesh, settings, confining_stress, leak_off
        )
        self.broken = BrokenSet(
            mesh,
            operator,
            face_transmissibility(mesh),
            stress_offset=self.stress_offset,
            leak_off=leak_coefficients,
        )
        self.broken.add(initial.cells)
        self.source = int(self.broken.local[self.source_cell])
        in_initial = np.zeros(n_cells, dtype=bool)
        in_initial[initial.cells] = True
        self.source_cells, self.source_shares = source_weights(
            mesh, settings.injection_point, in_initial
        )
        self.metadata["source_cells"] = [int(item) for item in self.source_cells]
        self.metadata["source_weights"] = [float(item) for item in self.source_shares]
        self.solver = NewtonSolver(
            self.broken,
            settings,
            self.source,
            injection=(self.broken.local[self.source_cells], self.source_shares),
        )
        self.recorder = _Recorder(n_cells)
        if settings.ahead_pressure == "fracture":
            self.intercept = 0.0
        else:
            self.intercept = -(settings.confining_stress - settings.pore_pressure)
        self.exposure = initial.exposure_times.copy()
        self._longest_recent = 0.0
        self._update_front()
        time = initial.time
        openings = initial.openings.copy()
        net_pressure, _ = self.broken.tractions(openings)
        self.recorder.event(
            initial.cells,
            0.0,
            0.0,
            (
                self._injected(time),
                time,
                float(net_pressure[self.source]),
                self.broken.size,
                False,
            ),
        )
        self.state = _State(
            time, openings, net_pressure, float(initial.leaked_volume), self.broken.size, 1, 0, 0
        )
        self._commit_step(self.state, 0.0, 0, 0)

    def _next_rate_change(self, time: float) -> float | None:
        """The schedule's next rate change after ``time`` (None: none, or a constant rate)."""
        schedule = self.settings.injection_schedule
        if schedule is None:
            return None
        later = [start for start in schedule.times if start > time * (1.0 + 1e-12)]
        return later[0] if later else None

    def _injected(self, time: float) -> float:
        """The injected volume at ``time``: Q0 t, or V(t) of the schedule."""
        schedule = self.settings.injection_schedule
        if schedule is None:
            return self.settings.injection_rate * time
        return float(schedule.volume(time))

    # ---------------------------------------------------------------- front and criterion
    def _update_front(self) -> None:
        b = self.broken
        owner, other, _ = b.incident(b.order)
        intact = b.local[other] < 0
        front = np.unique(other[intact])
        position = np.searchsorted(front, other[intact])
        neighbour = b.local[owner[intact]]
        self.front_pairs = (position, neighbour)
        self.front_weights = np.bincount(position, b.areas[neighbour], front.size)
        self.front = front
        b.set_front(front)

    def _criterion(self, net_pressure: np.ndarray, front_traction: np.ndarray):
        """(normalised excess g_j, ahead net pressure, effective stress) at the front cells.

        ``g_j = (sigma_eff_j - sigma_t_j)/scale_j`` with ``scale_j = |sigma_t_j - intercept|``,
        the tension the fracture must induce at the element for it to break (intercept 0 in
        the fracture convention, -(sigma0 - p_pore) in the pore convention, where a calibrated
        strength may be negative), so that ``break_tolerance`` is relative to that.
        """
        position, neighbour = self.front_pairs
        intercept = self.intercept
        if self.stress_offset is not None:
            # The fluid pressure (less sigma0) of the neighbours, less the cell's own offset.
            net_pressure = self.broken.flow_pressure(net_pressure)
            own = self.stress_offset[self.front]
            intercept = intercept - own
        ahead = (
            np.bincount(
                position, self.broken.areas[neighbour] * net_pressure[neighbour], self.front.size
            )
            / self.front_weights
        )
        if self.stress_offset is not None:
            ahead = ahead - own
        if self.settings.ahead_pressure == "fracture":
            effective = ahead - front_traction
            intercept = self.intercept
        else:
            effective = intercept - front_traction
        strength = self.strength[self.front]
        scale = np.abs(strength - intercept)
        scale = np.where(scale > 0.0, scale, np.maximum(np.abs(effective), 1.0))
        return (effective - strength) / scale, ahead, effective

    def _excess_at(self, openings):
        net, front_traction = self.broken.tractions(openings, front=True)
        return self._criterion(net, front_traction)

    # ---------------------------------------------------------------- commits
    def _commit_step(self, state: _State, dt: float, newton: int, linear: int) -> None:
        b = self.broken
        count = state.broken_count
        source = self.source
        row = (
            state.time,
            dt,
            float(equivalent_radius(float(b.areas[:count].sum()))),
            float(state.openings[source]),
            float(state.net_pressure[source]),
            self._injected(state.time),
            float(b.areas[:count] @ state.openings),
            state.leaked,
            int(newton),
            int(linear),
            count,
        )
        self.recorder.steps.append(row)
        self.state = _replace(state, n_steps=len(self.recorder.steps))
        injected, stored, leaked = row[5], row[6], row[7]
        error = abs(injected - stored - leaked) / injected
        if not error <= MASS_BALANCE_TOLERANCE:
            raise SolverError(
                f"mass balance violated at t = {row[0]:.6g} s: relative error {error:.3e} "
                f"(injected {injected:.6g}, stored {stored:.6g}, leaked {leaked:.6g} m^3)"
            )

    def _commit_snapshot(self) -> None:
        state = self.state
        order = self.broken.order[: state.broken_count]
        openings = np.zeros(self.mesh.n_cells)
        pressures = np.zeros(self.mesh.n_cells)
        openings[order] = state.openings
        pressures[order] = state.net_pressure
        self.recorder.snapshots.append((state.time, openings, pressures))
        self.state = _replace(state, n_snapshots=len(self.recorder.snapshots))

    # ---------------------------------------------------------------- run
    def run(self, progress, checkpoint, interval) -> HydraulicHistory:
        settings = self.settings
        b = self.broken
        final_time = settings.final_time if settings.final_time is not None else math.inf
        final_radius = settings.final_radius if settings.final_radius is not None else math.inf
        snapshots = [t for t in settings.snapshot_times if t > self.state.time]
        dt = settings.initial_time_step or 1e-4 * self.state.time
        n_cells = self.mesh.n_cells
        # The normalised excess of every front cell at the last two accepted states (since the
        # last break) and the lengths of the steps between them: they predict the next crossing.
        # Slope dw/dt of the last step, for the Newton guess (new cells start with slope 0).
        excess_history = [np.full(n_cells, np.nan), np.full(n_cells, np.nan)]
        history_steps = [np.nan, np.nan]
        slope = None
        status = "running"
        last_checkpoint = clock.monotonic()
        try:
            # Cells already at strength in the initial state break at once.
            self._break_at_state(cascade=True)
            excess = self._excess_at(self.state.openings)[0]
            while True:
                state = self.state
                time = state.time
                if time >= final_time * (1.0 - 1e-14):
                    status = "final_time"
                    break
                if state.n_steps > settings.max_steps:
                    status = "max_steps"
                    break
                if self.front.size == 0:
                    status = "no_front"
                    break
                step = min(dt, final_time - time)
                if snapshots:
                    step = min(step, snapshots[0] - time)
                change = self._next_rate_change(time)
                if change is not None:
                    step = min(step, change - time)  # land on it: the rate is a step there
                predicted = _predicted_crossing(
                    excess,
                    excess_history[1][self.front],
                    excess_history[0][self.front],
                    history_steps[1],
                    history_steps[0],
                )
                if predicted > 0.0:
                    step = min(step, predicted)
                if slope is not None and slope.size < state.openings.size:
                    slope = np.concatenate((slope, np.zeros(state.openings.size - slope.size)))
                result, step = self._advance(state, step, slope)
                new_time = time + step
                if abs(final_time - new_time) <= 1e-12 * final_time:
                    new_time = final_time
                if snapshots and abs(new_time - snapshots[0]) <= 1e-12 * snapshots[0]:
                    new_time = snapshots[0]
                if change is not None and abs(new_time - change) <= 1e-12 * change:
                    new_time = change
                new_state = _replace(
                    state,
                    time=new_time,
                    openings=result.openings,
                    net_pressure=result.net_pressure,
                    leaked=state.leaked + result.leaked,
                )
                self._commit_step(
                    new_state, step, result.newton_iterations, result.linear_iterations
                )
                slope = (result.openings - state.openings) / step
                new_excess = self._criterion(result.net_pressure, result.front_traction)[0]
                excess_history[0] = excess_history[1]
                excess_history[1] = np.full(n_cells, np.nan)
                excess_history[1][self.front] = excess
                history_steps = [history_steps[1], step]
                excess = new_excess
                dt = self._next_step(step if self.shortened else dt, step, state.openings, result)
                if snapshots and new_time == snapshots[0]:
                    snapshots.pop(0)
                    self._commit_snapshot()
                if self._break_at_state(cascade=False):
                    times = [row[1] for row in self.recorder.events[-2:]]
                    if len(times) == 2 and times[1] > times[0]:
                        # The next crossing is likely about one break interval away.
                        dt = min(dt, times[1] - times[0])
                    excess = self._excess_at(self.state.openings)[0]
                    excess_history = [np.full(n_cells, np.nan), np.full(n_cells, np.nan)]
                    history_steps = [np.nan, np.nan]
                    count = self.state.broken_count
                    if np.any(self.on_boundary[b.order[:count]]):
                        status = "boundary"
                        break
                    if equivalent_radius(float(b.areas[:count].sum())) >= final_radius:
                        status = "final_radius"
                        break
                if progress is not None:
                    radius = float(equivalent_radius(float(b.areas.sum())))
                    fraction = max(
                        new_time / final_time if math.isfinite(final_time) else 0.0,
                        radius / final_radius if math.isfinite(final_radius) else 0.0,
                    )
                    progress(
                        min(fraction, 1.0),
                        {"time": new_time, "radius": radius, "broken": float(b.size)},
                    )
                if checkpoint is not None and clock.monotonic() - last_checkpoint > interval:
                    checkpoint(self._history("running"))
                    last_checkpoint = clock.monotonic()
        except KeyboardInterrupt:
            status = "interrupted"
            self.recorder.truncate(self.state)
        if status != "interrupted":
            snapshots_taken = self.recorder.snapshots
            if not snapshots_taken or snapshots_taken[-1][0] != self.state.time:
                self._commit_snapshot()
        return self._history(status)

    # ---------------------------------------------------------------- pieces
    def _next_step(self, natural: float, taken: float, old: np.ndarray, result) -> float:
        """The natural step length after a step of length ``taken``.

        The natural length is kept when a step was cut (to land on a break, a snapshot or the
        final time), so a break does not restart the step sequence from a tiny step. It grows by
        ``max_step_growth`` after an easy Newton solve, stays after a harder one, halves after a
        hard one, and is capped so that the openings of cells already open change by about
        ``max_opening_change`` (relative to the largest opening) per step; cells that were
        empty at the start of the step (just broken) are filling and do not count.
        """
        settings = self.settings
        self._longest_recent = max(0.5 * self._longest_recent, taken)
        iterations = result.newton_iterations
        growth = settings.max_step_growth if iterations <= 4 else (1.0 if iterations <= 8 else 0.5)
        length = max(natural, taken) * growth
        # A natural length not taken for a while (steps cut by breaks) may not grow further.
        length = min(length, self._longest_recent * settings.max_step_growth**2)
        open_cells = old > 0.0
        if np.any(open_cells):
            change = float(np.max(np.abs(result.openings[open_cells] - old[open_cells])))
            change /= max(float(np.max(result.openings)), 1e-300)
            if change > 0.0:
                length = min(length, taken * max(settings.max_opening_change / change, 0.2))
        return length

    def _advance(self, state: _State, step: float, guess_slope):
        """Take one step of at most ``step`` from ``state``, never ending a step with a front
        cell above its strength by more than the break tolerance.

        Returns (result, step length). A step whose solve fails is halved (``self.shortened``
        then tells the step controller). A step that ends above strength is rejected and
        retried shorter, at the root of the line through the criterion at its start and end
        (kept within [0.05, 0.9] of the rejected length); a retried step that ends below is
        accepted, and the crossing is approached from there by the predictor of the run loop.
        Every accepted state therefore has all front cells at most ``break_tolerance`` above
        strength. A step shorter than ``time_tolerance`` times the time is accepted even above
        (a crossing inside a fast transient, the fluid model's cascade).
        """
        settings = self.settings
        tolerance = settings.break_tolerance
        time = state.time
        openings = state.openings
        start_value = None
        empty = openings <= 0.0

        def attempt(length):
            guess = openings.copy() if guess_slope is None else openings + length * guess_slope
            if np.any(empty):
                guess[empty] = self._fill_guess(state, length, empty)
            return self.solver.step(openings, guess, time, length, self.exposure)

        minimum = 1e-14 * time
        length = step
        self.shortened = False
        while True:
            try:
                result = attempt(length)
            except StepFailure as failure:
                self.solver.counters["step_failures"] += 1
                self.shortened = True
                length *= 0.5
                if length < minimum:
                    raise SolverError(
                        f"time step fell below {minimum:.3g} s at t = {time:.6g} s: {failure}"
                    ) from None
                continue
            value = float(np.max(self._criterion(result.net_pressure, result.front_traction)[0]))
            if value <= tolerance or length <= settings.time_tolerance * time:
                return result, length
            self.solver.counters["location_trials"] += 1
            if start_value is None:
                start_value = float(np.max(self._excess_at(openings)[0]))
                points = [(0.0, start_value)]
            points.append((length, value))
            # The secant through the last two attempts (the first time: the start and this one).
            (x0, y0), (x1, y1) = points[-2], points[-1]
            root = x1 - y1 * (x1 - x0) / (y1 - y0) if y1 != y0 else 0.5 * x1
            length = min(max(root, 0.05 * length), 0.9 * length)

    def _fill_guess(self, state: _State, length: float, empty: np.ndarray) -> np.ndarray:
        """Openings of empty (just broken) cells after a step of ``length``, for the Newton
        guess: one backward-Euler step of each cell alone, with the face conductivities and
        the neighbours' pressures frozen, ``A_j w / dt = k_j (pbar_j - p_j - C_jj w)`` (k_j the
        sum of its face conductivities, pbar_j their weighted neighbour pressure, p_j its
        current net pressure, C_jj its self-influence)."""
        b = self.broken
        openings, pressure = state.openings, b.flow_pressure(state.net_pressure)
        a, c = b.face_a, b.face_b
        face_opening = 0.5 * (openings[a] + openings[c])
        conductivity = b.face_factor * face_opening**3 / self.settings.scaled_viscosity
        total = np.bincount(a, conductivity, b.size) + np.bincount(c, conductivity, b.size)
        driving = np.bincount(a, conductivity * pressure[c], b.size) + np.bincount(
            c, conductivity * pressure[a], b.size
        )
        index = np.flatnonzero(empty)
        k = total[index]
        self_influence = b.matrix[index, index]
        with np.errstate(divide="ignore", invalid="ignore"):
            fill = (driving[index] - k * pressure[index]) / (
                b.areas[index] / length + k * self_influence
            )
        return np.where(np.isfinite(fill) & (fill > 0.0), fill, 0.0)

    def _break_at_state(self, cascade: bool) -> bool:
        """Break every front cell within the tolerance of its strength at the committed state;
        repeat while cells of the new front are at strength (same state). Returns whether
        anything broke."""
        settings = self.settings
        b = self.broken
        broke_any = False
        while self.front.size:
            state = self.state
            excess, ahead, effective = self._excess_at(state.openings)
            most = float(np.max(excess))
            if most < -settings.break_tolerance:
                break
            # The most loaded cell (located within the tolerance of its strength) and its
            # symmetric ties break, and every cell at or above its strength; cells merely
            # within the tolerance below their strength wait for their own crossing.
            breaking = excess >= min(most - settings.tie_tolerance, 0.0)
            cells = self.front[breaking]
            b.add(cells)
            openings = np.concatenate((state.openings, np.zeros(cells.size)))
            net_pressure, _ = b.tractions(openings)
            self.exposure = np.concatenate((self.exposure, np.full(cells.size, state.time)))
            self.recorder.event(
                cells,
                ahead[breaking],
                effective[breaking],
                (
                    self._injected(state.time),
                    state.time,
                    float(net_pressure[self.source]),
                    b.size,
                    bool(cascade or broke_any),
                ),
            )
            self.state = _replace(
                state,
                openings=openings,
                net_pressure=net_pressure,
                broken_count=b.size,
                n_events=len(self.recorder.events),
            )
            broke_any = True
            self._update_front()
            if np.any(self.on_boundary[cells]):
                break
        return broke_any

    def _history(self, status: str) -> HydraulicHistory:
        recorder = self.recorder
        state = self.state
        events = recorder.events[: state.n_events]
        steps = recorder.steps[: state.n_steps]
        snapshots = recorder.snapshots[: state.n_snapshots]
        n_cells = self.mesh.n_cells
        break_event = recorder.break_event.copy()
        break_pressure = recorder.break_net_pressure.copy()
        undone = break_event >= state.n_events
        break_event[undone] = -1
        break_pressure[undone] = 0.0
        break_effective = recorder.break_effective_stress.copy()
        break_effective[undone] = 0.0
        event_pressure = _column(events, 2)
        return HydraulicHistory(
            centroids=np.asarray(self.mesh.centroids, dtype=float),
            areas=np.asarray(self.mesh.areas, dtype=float),
            injection_point=np.asarray(self.settings.injection_point, dtype=float),
            element_size=float(self.mesh.element_size),
            break_event=break_event,
            break_net_pressure=break_pressure,
            event_volume=_column(events, 0),
            event_time=_column(events, 1),
            event_net_pressure=event_pressure,
            event_net_pressure_after=event_pressure.copy(),
            event_broken_count=_column(events, 3, np.int64),
            event_cascade=_column(events, 4, bool),
            final_time=float(state.time),
            final_volume=float(self._injected(state.time)),
            final_net_pressure=float(state.net_pressure[self.source]),
            status=status,
            snapshot_times=np.asarray([row[0] for row in snapshots], dtype=float),
            snapshot_openings=(
                np.vstack([row[1] for row in snapshots]) if snapshots else np.zeros((0, n_cells))
            ),
            tensile_strength=self.strength,
            vertices=np.asarray(self.mesh.vertices, dtype=float),
            cells=np.asarray(self.mesh.cells, dtype=np.int64),
            metadata={**self.metadata, "solver": dict(self.solver.counters)},
            step_time=_column(steps, 0),
            step_time_step=_column(steps, 1),
            step_equivalent_radius=_column(steps, 2),
            step_source_opening=_column(steps, 3),
            step_source_net_pressure=_column(steps, 4),
            step_injected_volume=_column(steps, 5),
            step_stored_volume=_column(steps, 6),
            step_leaked_volume=_column(steps, 7),
            step_newton_iterations=_column(steps, 8, np.int64),
            step_linear_iterations=_column(steps, 9, np.int64),
            step_broken_count=_column(steps, 10, np.int64),
            snapshot_net_pressures=(
                np.vstack([row[2] for row in snapshots]) if snapshots else np.zeros((0, n_cells))
            ),
            source_cell=int(self.source_cell),
            initial_time=float(self.initial.time),
            final_source_opening=float(state.openings[self.source]),
            break_effective_stress=break_effective,
        )


def _predicted_crossing(now, before, earlier, last_step, step_before) -> float:
    """Time until the first front cell's normalised excess reaches 0 (inf if none).

    ``now``, ``before``, ``earlier``: excess per front cell at the current state and the two
    accepted states before it (NaN where unknown), ``last_step`` and ``step_before`` the step
    lengths between them. With three values the quadratic through them is extrapolated (the
    excess is concave in time while new cells fill, and a chord then overestimates the rate,
    so a linear prediction falls short again and again); with two, the line. The stable root
    form ``tau = -2 g/(s + sqrt(s^2 - 4 q g))`` of ``g + s tau + q tau^2 = 0`` is used.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        first = (now - before) / last_step
        if np.isfinite(step_before):
            curvature = (first - (before - earlier) / step_before) / (last_step + step_before)
            curvature = np.where(np.isfinite(curvature), curvature, 0.0)
        else:
            curvature = np.zeros_like(now)
        rate = first + curvature * last_step
        discriminant = rate * rate - 4.0 * curvature * now
        denominator = rate + np.sqrt(np.maximum(discriminant, 0.0))
        crossing = np.where(
            np.isfinite(first) & (discriminant >= 0.0) & (denominator > 0.0) & (now < 0.0),
            -2.0 * now / denominator,
            np.inf,
        )
    return float(np.min(crossing)) if crossing.size else math.inf


def _replace(state: _State, **changes) -> _State:
    values = {name: getattr(state, name) for name in state.__dataclass_fields__}
    values.update(changes)
    return _State(**values)
