"""Event-driven, volume-controlled growth of a uniformly pressurised fracture (tensile rule).

The distinct-element-like model of docs/physics.md section 4 in the toughness-dominated limit: the
fluid pressure is uniform in the fracture, the injected volume Q0 t equals the fracture volume,
and an intact cell sharing an edge with the fracture breaks when its effective tensile stress
reaches its tensile strength.

For a broken set B the openings are linear in the net pressure p: w = p w1, with w1 the
unit-pressure solution (``ElasticResponse``), so the volume is p V1 and the tensile stress at an
intact cell j is ``sigma_j = -sigma0 + p s_j`` with s_j its unit stress. The effective stress is

- ``fracture`` convention (default; the element ahead carries the fracture's fluid pressure
  p + sigma0): ``sigma_j + p + sigma0 = p (s_j + 1)``;
- ``pore`` convention (the element ahead carries the pore pressure):
  ``sigma_j + p_pore = p s_j - (sigma0 - p_pore)``.

Both are ``p * slope_j + intercept_j``, so each candidate has a critical net pressure and the
configuration a critical volume. Growth is exact event by event: raise the volume to the next
critical value, break every cell at or above strength (relative tolerance 1e-9, so symmetric ties
break together), re-solve at the same volume and repeat until stable (a cascade). No time step.
"""

from __future__ import annotations

import math
import time as clock
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from toughcal._runtime import single_threaded
from toughcal.growth.history import GrowthHistory, equivalent_radius
from toughcal.growth.response import ElasticResponse
from toughcal.validation import (
    InputError,
    SolverError,
    check_choice,
    check_float_array,
    check_in_range,
    check_integer,
    check_nonnegative,
    check_positive,
)

__all__ = [
    "AHEAD_PRESSURE_CONVENTIONS",
    "ToughnessGrowthSettings",
    "initial_broken_disc",
    "boundary_cells",
    "grow_toughness_dominated",
]

AHEAD_PRESSURE_CONVENTIONS = ("fracture", "pore")


def check_strength_field(tensile_strength, n_cells: int) -> np.ndarray:
    """The per-cell tensile strength as a float array: one finite value per cell."""
    strength = np.asarray(tensile_strength, dtype=float)
    if strength.shape != (n_cells,):
        raise InputError(
            "tensile_strength", strength.shape, f"must have one value per cell ({n_cells})"
        )
    if not np.all(np.isfinite(strength)):
        bad = int(np.flatnonzero(~np.isfinite(strength))[0])
        raise InputError("tensile_strength", f"cell {bad}", "must be finite for every cell")
    return strength


def check_loading_and_stop(settings) -> None:
    """Validation shared by the growth settings of both models (frozen dataclasses, fields set
    in place): the injection rate, the stop (final time and/or radius), the pressure convention
    ahead of the front, confining stress and pore pressure, the injection point and the
    snapshot times (sorted)."""

    def put(name, value):
        object.__setattr__(settings, name, value)

    put("injection_rate", check_positive("injection_rate", settings.injection_rate, "m^3/s"))
    if settings.final_time is None and settings.final_radius is None:
        raise InputError("final_time", None, "give a final time or a final radius (or both)")
    if settings.final_time is not None:
        put("final_time", check_positive("final_time", settings.final_time, "s"))
    if settings.final_radius is not None:
        put("final_radius", check_positive("final_radius", settings.final_radius, "m"))
    check_choice("ahead_pressure", settings.ahead_pressure, AHEAD_PRESSURE_CONVENTIONS)
    check_nonnegative("confining_stress", settings.confining_stress, "Pa")
    check_nonnegative("pore_pressure", settings.pore_pressure, "Pa")
    point = check_float_array("injection_point", settings.injection_point, (2,))
    put("injection_point", (float(point[0]), float(point[1])))
    times = settings.snapshot_times
    if isinstance(times, str | bytes) or not np.iterable(times):
        raise InputError("snapshot_times", times, "must be a sequence of times")
    put("snapshot_times", tuple(sorted(check_positive("snapshot_times", t, "s") for t in times)))


@dataclass(frozen=True)
class ToughnessGrowthSettings:
    """Settings of a uniform-pressure growth run.

    injection_rate Q0 (m^3/s); final_time and/or final_radius (the run stops at the first reached);
    confining_stress and pore_pressure (Pa, positive magnitudes; only the ``pore`` convention
    uses them); initial_radius of the broken disc (default 3 d); snapshot_times at which to keep
    the openings; tie_tolerance (relative) of "at or above strength"; max_events as a guard.
    """

    injection_rate: float
    final_time: float | None = None
    final_radius: float | None = None
    ahead_pressure: str = "fracture"
    confining_stress: float = 0.0
    pore_pressure: float = 0.0
    injection_point: tuple[float, float] = (0.0, 0.0)
    initial_radius: float | None = None
    snapshot_times: tuple[float, ...] = field(default_factory=tuple)
    tie_tolerance: float = 1e-9
    max_events: int = 10_000_000
    batch_tolerance: float = 0.0

    def __post_init__(self) -> None:
        check_loading_and_stop(self)
        if self.initial_radius is not None:
            check_positive("initial_radius", self.initial_radius, "m")
        check_in_range("tie_tolerance", self.tie_tolerance, 0.0, 1e-3, high_open=True)
        check_in_range("batch_tolerance", self.batch_tolerance, 0.0, 0.05)
        check_integer("max_events", self.max_events, 1)


def initial_broken_disc(mesh, injection_point, radius: float) -> np.ndarray:
    """Cells whose centroid lies within ``radius`` of the injection point (docs/physics.md section
    4).

    A relative allowance of 1e-9 keeps cells exactly on the circle (grid symmetry) inside.
    """
    offsets = mesh.centroids - np.asarray(injection_point, dtype=float)
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    cells = np.flatnonzero(distance <= radius * (1.0 + 1e-9))
    if cells.size == 0:
        raise InputError(
            "injection_point", tuple(injection_point), "must lie inside the mesh (no cell near it)"
        )
    return cells


def boundary_cells(mesh) -> np.ndarray:
    """Boolean mask of cells with at least one edge on the mesh boundary."""
    corners = np.count_nonzero(mesh.cells >= 0, axis=1)
    neighbours = np.diff(mesh.neighbour_offsets)
    return neighbours < corners


def _neighbours(mesh, cells: np.ndarray) -> np.ndarray:
    offsets, indices = mesh.neighbour_offsets, mesh.neighbour_indices
    if cells.size == 0:
        return np.zeros(0, dtype=np.int64)
    starts, stops = offsets[cells], offsets[cells + 1]
    lengths = stops - starts
    index = np.repeat(starts - np.cumsum(np.concatenate(([0], lengths[:-1]))), lengths) + np.arange(
        lengths.sum()
    )
    return np.unique(indices[index])


class _Recorder:
    """Collects events; each event is appended in one step so that an interrupt leaves it whole."""

    def __init__(self, n_cells: int):
        self.break_event = np.full(n_cells, -1, dtype=np.int64)
        self.break_net_pressure = np.zeros(n_cells)
        # (volume, time, net pressure at break, net pressure after, broken count, cascade)
        self.events: list[list] = [[0.0, 0.0, 0.0, 0.0, 0, False]]

    def event(self, cells, volume, time, net_pressure, count, cascade) -> None:
        index = len(self.events)
        self.break_net_pressure[cells] = net_pressure
        self.break_event[cells] = index
        self.events.append([volume, time, net_pressure, net_pressure, count, cascade])

    def set_pressure_after(self, net_pressure: float) -> None:
        self.events[-1][3] = net_pressure

    def drop_unrecorded(self) -> None:
        """Undo cells marked for an event that was not appended (interrupt in between)."""
        undone = self.break_event >= len(self.events)
        self.break_event[undone] = -1
        self.break_net_pressure[undone] = 0.0

    def drop_last(self) -> None:
        last = len(self.events) - 1
        undone = self.break_event == last
        self.break_event[undone] = -1
        self.break_net_pressure[undone] = 0.0
        self.events.pop()

    def column(self, index: int, dtype=float) -> np.ndarray:
        return np.asarray([row[index] for row in self.events], dtype=dtype)


def grow_toughness_dominated(
    mesh,
    response: ElasticResponse,
    tensile_strength: np.ndarray,
    settings: ToughnessGrowthSettings,
    *,
    metadata: dict[str, Any] | None = None,
    progress: Callable[[float, dict[str, float]], None] | None = None,
    checkpoint: Callable[[GrowthHistory], None] | None = None,
    checkpoint_interval: float = 20.0,
) -> GrowthHistory:
    """Grow a uniformly pressurised fracture event by event; return its history.

    ``tensile_strength`` is the per-cell strength (Pa, shape (n_cells,)). ``progress(fraction,
    info)`` is called after each event with the fraction of the final time or radius reached.
    A KeyboardInterrupt ends the run cleanly: the history so far is returned with status
    ``interrupted``. ``checkpoint(history)`` receives the partial history (status ``running``)
    every ``checkpoint_interval`` seconds of wall time, so that a killed run leaves its finished
    events on disk.

    BLAS and numba run on one thread here (``toughcal._runtime.single_threaded``): the work is a
    sequence of small memory-bound operations, for which threads only add contention, and one
    thread makes the result bit-for-bit reproducible whatever the machine's core count.
    """
    with single_threaded():
        return _grow(
            mesh,
            response,
            tensile_strength,
            settings,
            metadata,
            progress,
            checkpoint,
            checkpoint_interval,
        )


def _grow(
    mesh, response, tensile_strength, settings, metadata, progress, checkpoint, interval
) -> GrowthHistory:
    n_cells = mesh.n_cells
    strength = check_strength_field(tensile_strength, n_cells)
    if settings.ahead_pressure == "fracture" and np.any(strength <= 0.0):
        # The element ahead carries the fracture's pressure: its effective stress p (s + 1) is
        # never negative, and a strength <= 0 would break it at zero injected volume.
        bad = int(np.flatnonzero(strength <= 0.0)[0])
        raise InputError(
            "tensile_strength",
            f"cell {bad}: {strength[bad]!r}",
            "must be > 0 Pa in the fracture convention",
        )
    element_size = float(mesh.element_size)
    injection_point = np.asarray(settings.injection_point, dtype=float)
    initial_radius = settings.initial_radius or 3.0 * element_size
    areas = np.asarray(mesh.areas, dtype=float)
    on_boundary = boundary_cells(mesh)
    rate = settings.injection_rate
    tolerance = settings.tie_tolerance
    batch = settings.batch_tolerance
    # Back ends that may answer from approximate (local) updates offer ``refine()``.
    refine = getattr(response, "refine", None)
    if settings.ahead_pressure == "fracture":
        slope_offset, intercept = 1.0, 0.0
    else:
        slope_offset, intercept = 0.0, -(settings.confining_stress - settings.pore_pressure)

    recorder = _Recorder(n_cells)
    broken = np.zeros(n_cells, dtype=bool)
    initial = initial_broken_disc(mesh, injection_point, initial_radius)
    if np.any(on_boundary[initial]):
        raise InputError("domain_size", "mesh", "must be larger than the initial broken disc")
    broken[initial] = True
    recorder.break_event[initial] = 0
    recorder.events[0][4] = int(initial.size)  # event 0 is the initial disc
    response.add_broken(initial)
    broken_area = float(areas[initial].sum())
    front = _neighbours(mesh, initial)
    front = front[~broken[front]]

    snapshots = list(settings.snapshot_times)
    snapshot_times: list[float] = []
    snapshot_openings: list[np.ndarray] = []
    volume = 0.0
    status = "running"
    final_time = settings.final_time if settings.final_time is not None else math.inf
    final_radius = settings.final_radius if settings.final_radius is not None else math.inf
    net_pressure = 0.0
    unit_volume = float("nan")

    def openings_at(pressure: float) -> np.ndarray:
        full = np.zeros(n_cells)
        full[response.broken_order] = pressure * response.unit_openings()
        return full

    last_checkpoint = clock.monotonic()
    try:
        while True:
            openings = response.unit_openings()
            unit_volume = float(areas[response.broken_order] @ openings)
            if not (unit_volume > 0.0 and np.all(np.isfinite(openings))):
                raise SolverError(
                    f"unit-pressure volume {unit_volume!r} is not positive and finite"
                )
            net_pressure = volume / unit_volume
            recorder.set_pressure_after(net_pressure)
            if front.size == 0:
                status = "no_front"
                break
            slope = response.unit_stress(front) + slope_offset
            threshold = strength[front] - intercept
            with np.errstate(divide="ignore", invalid="ignore"):
                critical = np.where(slope > 0.0, threshold / slope, math.inf)
            critical = np.where(threshold <= 0.0, -math.inf, critical)

            effective = net_pressure * slope + intercept
            scale = np.maximum.reduce(
                [np.abs(strength[front]), np.abs(effective), np.full(front.size, abs(intercept))]
            )
            at_strength = effective >= strength[front] - tolerance * scale
            cascade = bool(np.any(at_strength))
            if not cascade and refine is not None and refine():
                continue  # local updates stood in for a solve: decide the next level on a solve
            if cascade and batch > 0.0:
                at_strength |= critical <= net_pressure * (1.0 + batch)
            if not cascade:
                next_pressure = float(np.min(critical))
                if not math.isfinite(next_pressure):
                    status = "stalled"
                    break
                next_volume = next_pressure * unit_volume
                next_time = next_volume / rate
                # Keep openings at the snapshot times that pass before the next event.
                while snapshots and snapshots[0] < min(next_time, final_time):
                    time = snapshots.pop(0)
                    snapshot_times.append(time)
                    snapshot_openings.append(openings_at(rate * time / unit_volume))
                if next_time > final_time:
                    status = "final_time"
                    volume = rate * final_time
                    net_pressure = volume / unit_volume
                    break
                volume = next_volume
                net_pressure = volume / unit_volume
                effective = net_pressure * slope + intercept
                at_strength = effective >= strength[front] - tolerance * scale
                at_strength |= critical <= next_pressure * (1.0 + tolerance)
                if batch > 0.0:
                    at_strength |= critical <= next_pressure * (1.0 + batch)
            breaking = front[at_strength]
            event_pressure = net_pressure
            broken[breaking] = True
            broken_area += float(areas[breaking].sum())
            recorder.event(
                breaking,
                volume,
                volume / rate,
                event_pressure,
                int(np.count_nonzero(broken)),
                cascade,
            )
            response.add_broken(breaking)
            front = np.union1d(front[~at_strength], _neighbours(mesh, breaking))
            front = front[~broken[front]]
            radius = float(equivalent_radius(broken_area))
            if progress is not None:
                fraction = max(
                    (volume / rate) / final_time if math.isfinite(final_time) else 0.0,
                    radius / final_radius if math.isfinite(final_radius) else 0.0,
                )
                progress(
                    min(fraction, 1.0),
                    {
                        "time": volume / rate,
                        "radius": radius,
                        "broken": float(np.count_nonzero(broken)),
                    },
                )
            if checkpoint is not None and clock.monotonic() - last_checkpoint > interval:
                checkpoint(
                    _history(
                        recorder,
                        mesh,
                        strength,
                        injection_point,
                        metadata,
                        "running",
                        volume / rate,
                        volume,
                        event_pressure,
                        [],
                        [],
                    )
                )
                last_checkpoint = clock.monotonic()
            if np.any(on_boundary[breaking]):
                status = "boundary"
                break
            if radius >= final_radius:
                status = "final_radius"
                break
            if len(recorder.events) > settings.max_events:
                status = "max_events"
                break
        if status in ("boundary", "final_radius", "max_events"):
            if refine is not None:
                refine(force=True)
            openings = response.unit_openings()
            unit_volume = float(areas[response.broken_order] @ openings)
            net_pressure = volume / unit_volume
            recorder.set_pressure_after(net_pressure)
    except KeyboardInterrupt:
        status = "interrupted"
        recorder.drop_unrecorded()
        if response.broken_order.size != np.count_nonzero(recorder.break_event >= 0):
            # The interrupt fell between recording an event and solving it: drop that event.
            recorder.drop_last()
        volume = recorder.events[-1][0]
        net_pressure = recorder.events[-1][3]

    final_state_time = volume / rate
    if status == "final_time":
        final_state_time = final_time
        snapshot_times.append(final_time)
        snapshot_openings.append(openings_at(net_pressure))
    elif status != "interrupted":
        snapshot_times.append(final_state_time)
        snapshot_openings.append(openings_at(net_pressure))
    return _history(
        recorder,
        mesh,
        strength,
        injection_point,
        metadata,
        status,
        final_state_time,
        volume,
        net_pressure,
        snapshot_times,
        snapshot_openings,
    )


def _history(
    recorder,
    mesh,
    strength,
    injection_point,
    metadata,
    status,
    time,
    volume,
    net_pressure,
    snapshot_times,
    snapshot_openings,
) -> GrowthHistory:
    """A GrowthHistory of the recorder's events (copies, so the run can go on)."""
    return GrowthHistory(
        centroids=np.asarray(mesh.centroids, dtype=float),
        areas=np.asarray(mesh.areas, dtype=float),
        injection_point=injection_point,
        element_size=float(mesh.element_size),
        break_event=recorder.break_event.copy(),
        break_net_pressure=recorder.break_net_pressure.copy(),
        event_volume=recorder.column(0),
        event_time=recorder.column(1),
        event_net_pressure=recorder.column(2),
        event_net_pressure_after=recorder.column(3),
        event_broken_count=recorder.column(4, np.int64),
        event_cascade=recorder.column(5, bool),
        final_time=float(time),
        final_volume=float(volume),
        final_net_pressure=float(net_pressure),
        status=status,
        snapshot_times=np.asarray(snapshot_times, dtype=float),
        snapshot_openings=(
            np.vstack(snapshot_openings) if snapshot_openings else np.zeros((0, mesh.n_cells))
        ),
        tensile_strength=strength,
        vertices=np.asarray(mesh.vertices, dtype=float),
        cells=np.asarray(mesh.cells, dtype=np.int64),
        metadata=dict(metadata or {}),
    )
