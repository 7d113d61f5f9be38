"""Growth histories of both models: what a run produced, its front measures, save/load.

:class:`GrowthHistory` (toughness-dominated runs) and :class:`HydraulicHistory` (fluid-driven
runs: the same plus time series, below); :func:`load_history` reads either, once.

A :class:`GrowthHistory` stores the break sequence compactly: for every cell the index of the
event at which it broke (``-1``: intact, ``0``: the initial disc) and the net pressure at which
it broke; for every event its injected volume, time and net pressures. Everything else (the
broken set at any event, R_eq, sector radii, circularity, apparent toughness, radius errors
against a reference) is derived from those arrays (docs/physics.md section 4).

Files are ``.npz`` archives of plain arrays plus one JSON string (``metadata``), written
atomically (temporary file, then rename) and read with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from toughcal._io import atomic_savez
from toughcal.validation import InputError, SolverError

__all__ = [
    "HISTORY_STATUSES",
    "load_history",
    "read_history_archive",
    "SCHEMA_VERSION",
    "GrowthHistory",
    "RADIUS_WINDOWS",
    "equivalent_radius",
    "sector_radii",
    "circularity",
    "RunHooks",
    "run_hooks",
]

SCHEMA_VERSION = 1


class RunHooks(TypedDict, total=False):
    """The optional callbacks of a run, keyword arguments of both models' run functions and
    growth drivers: ``progress(fraction, info)`` after each event or accepted step, and
    ``checkpoint(history)`` with the partial history (status ``running``) every
    ``checkpoint_interval`` seconds of wall time (default 20)."""

    progress: Callable[[float, dict[str, float]], None] | None
    checkpoint: Callable[[Any], None] | None
    checkpoint_interval: float


def run_hooks(hooks: dict[str, Any]) -> RunHooks:
    """``hooks`` (a run's keyword arguments) with the defaults of :class:`RunHooks`; any other
    name is a TypeError, as for a missing keyword parameter."""
    unknown = sorted(set(hooks) - RunHooks.__optional_keys__)
    if unknown:
        raise TypeError(f"got an unexpected keyword argument {unknown[0]!r}")
    return RunHooks(
        progress=hooks.get("progress"),
        checkpoint=hooks.get("checkpoint"),
        checkpoint_interval=hooks.get("checkpoint_interval", 20.0),
    )


#: Windows of R/d over which calibration radius errors are averaged (docs/physics.md section 4).
RADIUS_WINDOWS: tuple[tuple[float, float], ...] = (
    (10.0, 15.0),
    (15.0, 20.0),
    (20.0, 30.0),
    (30.0, 40.0),
)
SECTOR_COUNT = 16
#: Why a run stopped (both models; "running": a checkpoint of a run not yet ended).
HISTORY_STATUSES = (
    "running",
    "final_time",
    "final_radius",
    "boundary",
    "no_front",
    "stalled",
    "max_events",
    "max_steps",
    "interrupted",
)


def equivalent_radius(broken_area: np.ndarray | float) -> np.ndarray:
    """R_eq = (sum of broken areas / pi)^(1/2)."""
    return np.sqrt(np.asarray(broken_area, dtype=float) / math.pi)


def sector_radii(
    centroids: np.ndarray,
    injection_point: np.ndarray,
    broken: np.ndarray,
    sectors: int = SECTOR_COUNT,
) -> np.ndarray:
    """Farthest broken centroid from the injection point in each of ``sectors`` equal sectors.

    Sectors are [2 pi k/n, 2 pi (k+1)/n) measured counter-clockwise from the x axis. A sector
    with no broken centroid has radius 0.
    """
    offsets = centroids[broken] - np.asarray(injection_point, dtype=float)
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    angle = np.mod(np.arctan2(offsets[:, 1], offsets[:, 0]), 2.0 * math.pi)
    index = np.minimum((angle / (2.0 * math.pi) * sectors).astype(np.int64), sectors - 1)
    radii = np.zeros(sectors)
    np.maximum.at(radii, index, distance)
    return radii


def circularity(radii: np.ndarray) -> float:
    """min/max of the sector radii (1 for a perfectly round front)."""
    largest = float(np.max(radii))
    return float(np.min(radii)) / largest if largest > 0 else 0.0


def _first_non_finite(value) -> str | None:
    """Where a float array or scalar is NaN or infinite ("[i, j]" or ""), None if finite."""
    array = np.asarray(value)
    if array.dtype.kind not in "fc" or np.all(np.isfinite(array)):
        return None
    if array.ndim == 0:
        return ""
    first = np.argwhere(~np.isfinite(array))[0]
    return "[" + ", ".join(str(int(i)) for i in first) + "]"


@dataclass(frozen=True, eq=False)
class GrowthHistory:
    """The record of one growth run.

    Cell arrays (length n_cells): ``centroids`` (n, 2), ``areas``, ``break_event`` (int: -1
    intact, 0 initial disc, k >= 1 the event at which the cell broke), ``break_net_pressure``
    (net pressure at which the cell broke; 0 for intact and initial cells).

    Event arrays (length n_events + 1, index 0 is the initial disc): ``event_volume`` (injected
    volume, m^3), ``event_time`` (s), ``event_net_pressure`` (net pressure at which the event's
    cells broke, Pa), ``event_net_pressure_after`` (net pressure of the new configuration at the
    same volume), ``event_broken_count`` (broken cells after the event), ``event_cascade`` (the
    event re-broke at the volume of the previous one).

    ``snapshot_times`` (m,) and ``snapshot_openings`` (m, n_cells): openings at chosen times.
    ``final_*``: the state at the end of the run. ``status``: why the run stopped.
    ``metadata``: JSON-compatible dictionary (case, mesh, strength rule, settings).
    ``vertices``/``cells``: the mesh, so that a history can be plotted and exported alone.
    """

    centroids: np.ndarray
    areas: np.ndarray
    injection_point: np.ndarray
    element_size: float
    break_event: np.ndarray
    break_net_pressure: np.ndarray
    event_volume: np.ndarray
    event_time: np.ndarray
    event_net_pressure: np.ndarray
    event_net_pressure_after: np.ndarray
    event_broken_count: np.ndarray
    event_cascade: np.ndarray
    final_time: float
    final_volume: float
    final_net_pressure: float
    status: str
    snapshot_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    snapshot_openings: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    tensile_strength: np.ndarray = field(default_factory=lambda: np.zeros(0))
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    metadata: dict[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    # ------------------------------------------------------------------ basic measures
    @property
    def n_cells(self) -> int:
        return int(self.areas.shape[0])

    @property
    def n_events(self) -> int:
        return int(self.event_volume.shape[0] - 1)

    def broken_mask(self, event: int | None = None) -> np.ndarray:
        """Cells broken after ``event`` (default: the last)."""
        last = self.n_events if event is None else int(event)
        return (self.break_event >= 0) & (self.break_event <= last)

    def event_broken_area(self) -> np.ndarray:
        """Broken area after each event (n_events + 1,)."""
        broken = self.break_event >= 0
        per_event = np.bincount(
            self.break_event[broken], weights=self.areas[broken], minlength=self.n_events + 1
        )
        return np.cumsum(per_event)

    def event_equivalent_radius(self) -> np.ndarray:
        """R_eq after each event (n_events + 1,)."""
        return equivalent_radius(self.event_broken_area())

    @property
    def final_equivalent_radius(self) -> float:
        return float(self.event_equivalent_radius()[-1])

    def sector_radii(self, event: int | None = None) -> np.ndarray:
        return sector_radii(self.centroids, self.injection_point, self.broken_mask(event))

    def circularity(self, event: int | None = None) -> float:
        return circularity(self.sector_radii(event))

    def fracture_centre(self, event: int | None = None) -> np.ndarray:
        """Area-weighted centroid of the broken cells (m)."""
        broken = self.broken_mask(event)
        weights = self.areas[broken]
        return (self.centroids[broken] * weights[:, None]).sum(axis=0) / weights.sum()

    def drift(self, event: int | None = None) -> float:
        """Distance of the fracture's centre from the injection point, in element sizes."""
        offset = self.fracture_centre(event) - self.injection_point
        return float(np.hypot(*offset)) / self.element_size

    def centroid_circularity(self, event: int | None = None) -> float:
        """Circularity about the fracture's own centre instead of the injection point: the shape
        alone, without the drift (a uniformly pressurised fracture has no preferred position)."""
        return circularity(
            sector_radii(self.centroids, self.fracture_centre(event), self.broken_mask(event))
        )

    # ------------------------------------------------------------------ staircase levels
    def volume_levels(self) -> dict[str, np.ndarray]:
        """Events grouped by injected volume (a cascade is one level).

        Returns arrays over levels: ``time``, ``volume``, ``radius_before`` (R_eq before the
        level's first break), ``radius_after`` (after its last), ``radius`` (the midpoint
        sqrt((A_before + A_after)/(2 pi)), the unbiased staircase sample), ``net_pressure``
        (at which the level's first cells broke), ``distance`` (mean distance of the level's
        breaking cells from the injection point) and ``last_event``.
        """
        area = self.event_broken_area()
        events = np.arange(1, self.n_events + 1)
        if events.size == 0:
            empty = np.zeros(0)
            return {
                key: empty
                for key in (
                    "time",
                    "volume",
                    "radius_before",
                    "radius_after",
                    "radius",
                    "net_pressure",
                    "last_event",
                )
            }
        first = events[~self.event_cascade[1:].astype(bool)]
        if first.size == 0 or first[0] != 1:
            first = np.concatenate(([1], first))
        last = np.concatenate((first[1:] - 1, [self.n_events]))
        before = area[first - 1]
        after = area[last]
        level_of_event = np.zeros(self.n_events + 1, dtype=np.int64)
        level_of_event[first] = 1
        level_of_event = np.cumsum(level_of_event) - 1  # event -> level index (event 0: -1)
        cells = np.flatnonzero(self.break_event >= 1)
        offsets = self.centroids[cells] - self.injection_point
        level = level_of_event[self.break_event[cells]]
        distance = np.bincount(
            level, weights=np.hypot(offsets[:, 0], offsets[:, 1]), minlength=first.size
        ) / np.maximum(np.bincount(level, minlength=first.size), 1)
        return {
            "time": self.event_time[first],
            "volume": self.event_volume[first],
            "radius_before": equivalent_radius(before),
            "radius_after": equivalent_radius(after),
            "radius": equivalent_radius(0.5 * (before + after)),
            "net_pressure": self.event_net_pressure[first],
            "distance": distance,
            "last_event": last,
        }

    def radius_errors(
        self,
        reference_radius: Callable[[np.ndarray], np.ndarray],
        windows: tuple[tuple[float, float], ...] = RADIUS_WINDOWS,
    ) -> list[dict[str, float]]:
        """Mean and band of R_eq/R_ref - 1 over the break levels in each window of R/d.

        ``reference_radius(time)`` is the reference R(t) (the K vertex for uniform-pressure
        growth). The mean uses the staircase midpoint; the band runs from the lowest
        before-break ratio to the highest after-break ratio in the window. Windows the run did
        not reach have ``count`` 0 and no mean.
        """
        levels = self.volume_levels()
        # A level at zero injected volume (pore convention, threshold <= 0) has no reference.
        positive = levels["time"] > 0.0
        levels = {name: values[positive] for name, values in levels.items()}
        rows = []
        if levels["time"].size:
            reference = np.asarray(reference_radius(levels["time"]), dtype=float)
            scaled = levels["radius"] / self.element_size
        for low, high in windows:
            row: dict[str, float] = {"window_low": low, "window_high": high, "count": 0}
            if levels["time"].size:
                inside = (scaled >= low) & (scaled < high)
                if np.any(inside):
                    ratio = levels["radius"][inside] / reference[inside] - 1.0
                    row.update(
                        count=int(np.count_nonzero(inside)),
                        mean=float(np.mean(ratio)),
                        band_low=float(
                            np.min(levels["radius_before"][inside] / reference[inside] - 1.0)
                        ),
                        band_high=float(
                            np.max(levels["radius_after"][inside] / reference[inside] - 1.0)
                        ),
                    )
            rows.append(row)
        return rows

    def apparent_toughness(self, sectors: int = SECTOR_COUNT) -> dict[str, np.ndarray]:
        """K_app = 2 p_net,c (R_eq/pi)^(1/2) at each break, binned by the breaking cell's sector.

        R_eq is that of the configuration loaded at p_net,c (before the break). Returns the
        per-cell arrays (``cell``, ``radius``, ``toughness``, ``sector``) for cells broken after
        the initial disc.
        """
        area = self.event_broken_area()
        cells = np.flatnonzero(self.break_event >= 1)
        event = self.break_event[cells]
        radius_before = equivalent_radius(area[event - 1])
        toughness = 2.0 * self.break_net_pressure[cells] * np.sqrt(radius_before / math.pi)
        offsets = self.centroids[cells] - self.injection_point
        angle = np.mod(np.arctan2(offsets[:, 1], offsets[:, 0]), 2.0 * math.pi)
        sector = np.minimum((angle / (2.0 * math.pi) * sectors).astype(np.int64), sectors - 1)
        return {"cell": cells, "radius": radius_before, "toughness": toughness, "sector": sector}

    def apparent_toughness_by_sector(
        self, minimum_radius: float, maximum_radius: float = math.inf, sectors: int = SECTOR_COUNT
    ) -> np.ndarray:
        """Mean apparent toughness per sector over breaks with R_eq in [min, max) (m)."""
        data = self.apparent_toughness(sectors)
        inside = (data["radius"] >= minimum_radius) & (data["radius"] < maximum_radius)
        sums = np.bincount(
            data["sector"][inside], weights=data["toughness"][inside], minlength=sectors
        )
        counts = np.bincount(data["sector"][inside], minlength=sectors)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = sums / counts
        return np.where(counts > 0, mean, 0.0)

    def radius_at(self, time: np.ndarray) -> np.ndarray:
        """The staircase R_eq(t) at the given times (the configuration standing at t)."""
        time = np.asarray(time, dtype=float)
        radius = self.event_equivalent_radius()
        index = np.searchsorted(self.event_time, time, side="right") - 1
        return radius[np.clip(index, 0, radius.size - 1)]

    # ------------------------------------------------------------------ persistence
    def non_finite_field(self) -> str | None:
        """The first field holding NaN or inf (e.g. ``"event_time[3]"``), None if all finite."""
        for item in fields(self):
            where = _first_non_finite(getattr(self, item.name))
            if where is not None:
                return f"{item.name}{where}"
        return None

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` archive atomically (no pickles).

        A history holding NaN or inf anywhere (arrays, final values, metadata) is refused with a
        :class:`~toughcal.validation.SolverError` naming the field: a result that is not a number
        is never written as if it were one.
        """
        bad = self.non_finite_field()
        if bad is not None:
            raise SolverError(f"growth history not saved: {bad} is not finite (NaN or inf)")
        try:
            metadata = json.dumps(self.metadata, sort_keys=True, allow_nan=False)
        except ValueError:
            raise SolverError("growth history not saved: its metadata holds NaN or inf") from None
        arrays: dict[str, np.ndarray] = {}
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name == "metadata":
                arrays["metadata"] = np.array(metadata)
            elif isinstance(value, str):
                arrays[item.name] = np.array(value)
            else:
                arrays[item.name] = np.asarray(value)
        return atomic_savez(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> GrowthHistory:
        """Read a history written by :meth:`save` (a hydraulic file loads as its base part)."""
        path = Path(path)
        return cls._from_content(read_history_archive(path), path)

    @classmethod
    def _from_content(cls, content: dict[str, np.ndarray], path: Path) -> GrowthHistory:
        try:
            return cls._from_arrays(content, path)
        except (TypeError, ValueError) as error:  # arrays of the wrong shape or kind
            raise not_a_history(path, error) from None

    @classmethod
    def _from_arrays(cls, content: dict[str, np.ndarray], path: Path) -> GrowthHistory:
        _check_schema_version(content, path, "schema_version", SCHEMA_VERSION)
        values: dict[str, Any] = {}
        for item in fields(cls):
            if item.name not in content:
                raise InputError("history", str(path), f"is missing the array '{item.name}'")
            raw = content[item.name]
            if item.name == "metadata":
                values[item.name] = json.loads(str(raw))
            elif item.name == "status":
                values[item.name] = str(raw)
            elif item.name in ("final_time", "final_volume", "final_net_pressure", "element_size"):
                values[item.name] = float(raw)
            elif item.name == "schema_version":
                values[item.name] = int(raw)
            else:
                values[item.name] = np.asarray(raw)
        history = cls(**values)
        bad = history.non_finite_field()
        if bad is not None:
            raise InputError("history", str(path), "must hold finite numbers", f"{bad} is not")
        problem = history.inconsistency()
        if problem is not None:
            raise InputError("history", str(path), "must be a consistent growth history", problem)
        return history

    def inconsistency(self) -> str | None:
        """What makes this history impossible (a damaged or hand-edited file), None if nothing:
        array lengths, break indices within the events, positive areas, volumes and times that
        never decrease, a known status."""
        n, events = self.n_cells, self.n_events + 1
        shapes = {
            "centroids": (np.shape(self.centroids), (n, 2)),
            "break_event": (np.shape(self.break_event), (n,)),
            "break_net_pressure": (np.shape(self.break_net_pressure), (n,)),
            "event_time": (np.shape(self.event_time), (events,)),
            "event_net_pressure": (np.shape(self.event_net_pressure), (events,)),
            "event_net_pressure_after": (np.shape(self.event_net_pressure_after), (events,)),
            "event_broken_count": (np.shape(self.event_broken_count), (events,)),
            "event_cascade": (np.shape(self.event_cascade), (events,)),
            "injection_point": (np.shape(self.injection_point), (2,)),
        }
        for name, (shape, expected) in shapes.items():
            if tuple(shape) != expected:
                return f"{name} has shape {tuple(shape)}, expected {expected}"
        snapshots = len(self.snapshot_times)
        if snapshots and np.shape(self.snapshot_openings) != (snapshots, n):
            shape = np.shape(self.snapshot_openings)
            return f"snapshot_openings has shape {shape}, expected {(snapshots, n)}"
        if np.size(self.tensile_strength) not in (0, n):
            return f"tensile_strength has {np.size(self.tensile_strength)} values, expected {n}"
        if np.any(self.areas <= 0):
            return "areas must be > 0"
        if not self.element_size > 0:
            return "element_size must be > 0"
        if np.any(self.break_event < -1) or np.any(self.break_event >= events):
            return f"break_event must lie in [-1, {events - 1}] (the events)"
        if np.any(self.event_volume < 0) or np.any(np.diff(self.event_volume) < 0):
            return "event_volume must be >= 0 and never decrease"
        if np.any(self.event_time < 0) or np.any(np.diff(self.event_time) < 0):
            return "event_time must be >= 0 and never decrease"
        if self.status not in HISTORY_STATUSES:
            return f"status {self.status!r} is not one of {', '.join(HISTORY_STATUSES)}"
        return None

    def summary(self) -> dict[str, Any]:
        """Final-state numbers for tables and JSON. ``circularity`` is measured about the
        injection point; ``centroid_circularity`` about the fracture's own centre, which lies
        ``drift`` element sizes from the injection point (the shape and the position apart)."""
        radii = self.sector_radii()
        return {
            "time": self.final_time,
            "injected_volume": self.final_volume,
            "equivalent_radius": self.final_equivalent_radius,
            "circularity": circularity(radii),
            "centroid_circularity": self.centroid_circularity(),
            "drift": self.drift(),
            "sector_radii": radii,
            "net_pressure": self.final_net_pressure,
            "broken_elements": int(np.count_nonzero(self.break_event >= 0)),
            "element_size": self.element_size,
            "events": self.n_events,
            "status": self.status,
        }


# -- HydraulicHistory ----------------------------------------------------------------------------
# The history of a fluid-driven (hydraulic) growth run: a :class:`GrowthHistory` plus time series.
#
# :class:`HydraulicHistory` extends :class:`~toughcal.growth.history.GrowthHistory` (so every front
# measure, the staircase levels, the radius errors and the figures work unchanged) with what the
# fluid model adds:
#
# - per accepted time step (arrays of length n_steps + 1; index 0 is the initial state):
#   ``step_time`` (s), ``step_time_step`` (s, 0 for the initial state), ``step_equivalent_radius``
#   (m), ``step_source_opening`` (m) and ``step_source_net_pressure`` (Pa) of the source cell
#   (the cell containing the injection point), ``step_injected_volume``, ``step_stored_volume``,
#   ``step_leaked_volume`` (m^3), ``step_newton_iterations``, ``step_linear_iterations``,
#   ``step_broken_count``;
# - ``snapshot_net_pressures`` (m, n_cells): net pressure p_f - sigma0 of broken cells at the
#   snapshot times (0 for intact cells), beside the inherited ``snapshot_openings``;
# - ``break_effective_stress`` (n_cells,): the effective tensile stress sigma + p_ahead (Pa) of
#   each cell when it broke (0 for intact and initial cells), to be compared with its strength;
# - scalars ``source_cell``, ``initial_time`` (s, the time of the initial state) and
#   ``final_source_opening`` (m).
#
# Inherited event arrays keep their meaning with two precisions for a non-uniform pressure:
# ``event_net_pressure`` and ``event_net_pressure_after`` are the source cell's net pressure at the
# event, and ``break_net_pressure`` is the net fluid pressure acting in the breaking element ahead
# (the area-weighted net pressure of its broken neighbours) when it broke.
#
# Files: the same ``.npz`` discipline as :class:`GrowthHistory` (atomic write, no pickles, a
# schema version), with ``history_kind = "hydraulic"``. A hydraulic file also loads as a plain
# :class:`GrowthHistory` (the extra arrays are ignored), so every tool that reads growth histories
# reads this one.

#: Version of the hydraulic extension of the history format.
HYDRAULIC_SCHEMA_VERSION = 1

_SCALAR_FLOATS = (
    "final_time",
    "final_volume",
    "final_net_pressure",
    "element_size",
    "initial_time",
    "final_source_opening",
)
_SCALAR_INTS = ("schema_version", "hydraulic_schema_version", "source_cell")
_STRINGS = ("status", "history_kind")


def _empty() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True, eq=False)
class HydraulicHistory(GrowthHistory):
    """The record of one fluid-driven growth run (see the module docstring)."""

    step_time: np.ndarray = field(default_factory=_empty)
    step_time_step: np.ndarray = field(default_factory=_empty)
    step_equivalent_radius: np.ndarray = field(default_factory=_empty)
    step_source_opening: np.ndarray = field(default_factory=_empty)
    step_source_net_pressure: np.ndarray = field(default_factory=_empty)
    step_injected_volume: np.ndarray = field(default_factory=_empty)
    step_stored_volume: np.ndarray = field(default_factory=_empty)
    step_leaked_volume: np.ndarray = field(default_factory=_empty)
    step_newton_iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    step_linear_iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    step_broken_count: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    snapshot_net_pressures: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    break_effective_stress: np.ndarray = field(default_factory=_empty)
    source_cell: int = -1
    initial_time: float = 0.0
    final_source_opening: float = 0.0
    history_kind: str = "hydraulic"
    hydraulic_schema_version: int = HYDRAULIC_SCHEMA_VERSION

    @property
    def n_steps(self) -> int:
        return int(max(self.step_time.shape[0] - 1, 0))

    def mass_balance_error(self) -> np.ndarray:
        """(injected - stored - leaked)/injected at every step (n_steps + 1,)."""
        injected = self.step_injected_volume
        with np.errstate(invalid="ignore", divide="ignore"):
            return (injected - self.step_stored_volume - self.step_leaked_volume) / injected

    @classmethod
    def _from_content(cls, content: dict[str, np.ndarray], path: Path) -> HydraulicHistory:
        """:meth:`load` (inherited) lands here: checks the kind and both schema versions."""
        kind = str(content.get("history_kind", ""))
        if kind != "hydraulic":
            raise InputError(
                "history", str(path), "must be a hydraulic growth history", f"kind {kind!r}"
            )
        # The base schema version and arrays first.
        base = GrowthHistory._from_content(content, path)
        _check_schema_version(content, path, "hydraulic_schema_version", HYDRAULIC_SCHEMA_VERSION)
        values: dict[str, Any] = {item.name: getattr(base, item.name) for item in fields(base)}
        for item in fields(cls):
            if item.name in values:
                continue
            if item.name not in content:
                raise InputError("history", str(path), f"is missing the array '{item.name}'")
            raw = content[item.name]
            if item.name in _SCALAR_FLOATS:
                values[item.name] = float(raw)
            elif item.name in _SCALAR_INTS:
                values[item.name] = int(raw)
            elif item.name in _STRINGS:
                values[item.name] = str(raw)
            elif item.name == "metadata":
                values[item.name] = json.loads(str(raw))
            else:
                values[item.name] = np.asarray(raw)
        return cls(**values)

    def summary(self) -> dict[str, Any]:
        """Final-state numbers (those of :meth:`GrowthHistory.summary` plus the source cell's)."""
        summary = super().summary()
        summary.update(
            opening_at_injection=self.final_source_opening,
            net_pressure_at_injection=self.final_net_pressure,
            steps=self.n_steps,
            newton_iterations=int(np.sum(self.step_newton_iterations)),
            linear_iterations=int(np.sum(self.step_linear_iterations)),
            injected_volume=float(self.step_injected_volume[-1])
            if self.step_injected_volume.size
            else self.final_volume,
            stored_volume=float(self.step_stored_volume[-1])
            if self.step_stored_volume.size
            else 0.0,
            leaked_volume=float(self.step_leaked_volume[-1])
            if self.step_leaked_volume.size
            else 0.0,
            max_mass_balance_error=float(np.max(np.abs(self.mass_balance_error())))
            if self.step_time.size
            else 0.0,
        )
        return summary


def read_history_archive(path: Path) -> dict[str, np.ndarray]:
    """Every array of a history ``.npz`` file, read once (no pickles); a file that is not an
    archive raises :class:`~toughcal.validation.InputError`."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            if not hasattr(archive, "files"):  # a bare .npy array, not an archive
                raise ValueError("not an .npz archive")
            return {name: archive[name] for name in archive.files}
    except Exception as error:  # a damaged archive raises many kinds of error
        # (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError
        # for a flipped version byte, ...): all are a file that is not a history.
        raise not_a_history(path, error) from None


def load_history(path: str | Path) -> GrowthHistory:
    """A saved history of either model, read once: fluid-driven files (``history_kind``
    ``hydraulic``) as :class:`HydraulicHistory`, everything else as :class:`GrowthHistory`."""
    path = Path(path)
    content = read_history_archive(path)
    if str(content.get("history_kind", "")) == "hydraulic":
        return HydraulicHistory._from_content(content, path)
    return GrowthHistory._from_content(content, path)


def not_a_history(path: Path, error: BaseException) -> InputError:
    """The error for a file that cannot be read as a history (names the file and the cause)."""
    return InputError(
        "history",
        str(path),
        "must be a toughcal history .npz file",
        f"{type(error).__name__}: {error}",
    )


def _check_schema_version(content: dict[str, np.ndarray], path: Path, key: str, expected: int):
    """Refuse a history file whose ``key`` (a schema version) is not ``expected``."""
    version = int(content.get(key, -1))
    if version != expected:
        raise InputError("history", str(path), f"{key} must be {expected}", f"file has {version}")
