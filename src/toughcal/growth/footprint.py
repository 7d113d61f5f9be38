"""Front measures for a fracture of any shape, and its comparison with a reference footprint.

A broken set is a union of whole cells, so its measures come from the cells' vertices, not
their centroids (a centroid sits d/2 inside the front: extents from centroids are short by
about d): broken ``area``, ``equivalent_radius`` sqrt(area/pi), the extents ``x_min``, ``x_max``,
``y_min``, ``y_max`` over the vertices of the broken cells, ``length`` = x_max - x_min and
``height`` = y_max - y_min, and the ``outline`` (the closed polylines of cell edges between
broken and intact cells). All in the mesh's plane coordinates (m).

A reference footprint history (:class:`ReferenceFootprint`, the file ``toughcal planar``
writes) gives the same measures and the front outline at a sequence of volumes. A model state
is compared at its own injected volume, the reference interpolated linearly in volume between
the two bracketing states: ``area_error``, ``length_error``, ``height_error`` (relative) and
``footprint_mismatch``, the area of the symmetric difference of the two footprints over the
reference area (the reference shape is the volume-weighted blend of the bracketing outlines'
indicators at the cell centroids). A long, contained fracture has a neutral lateral mode
(either tip may lead), so the comparison is of total length and height, not of each side.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toughcal._io import atomic_savez
from toughcal.growth.history import GrowthHistory, not_a_history, read_history_archive
from toughcal.validation import InputError

__all__ = [
    "FOOTPRINT_FIELDS",
    "ReferenceFootprint",
    "event_extents",
    "footprint_measures",
    "footprint_outline",
    "footprint_summary",
    "compare_footprint",
    "footprint_errors_by_window",
    "read_reference_footprint",
    "reference_from_history",
    "ASPECT_WINDOWS",
]

#: The JSON fields of the front measures (``toughcal grow --json``).
FOOTPRINT_FIELDS = ("area", "length", "height", "x_min", "x_max", "y_min", "y_max")
#: Windows of length/height over which errors against a reference are averaged.
ASPECT_WINDOWS: tuple[tuple[float, float], ...] = ((1.0, 2.0), (2.0, 3.0), (3.0, 4.0))


def _cell_bounds(history: GrowthHistory) -> np.ndarray:
    """(n_cells, 4) x_min, x_max, y_min, y_max of each cell's vertices (padding ignored)."""
    cells = np.asarray(history.cells)
    vertices = np.asarray(history.vertices, dtype=float)
    if cells.size == 0 or vertices.size == 0:
        raise InputError("history", "mesh", "has no vertices and cells: extents need them")
    valid = cells >= 0
    corners = vertices[np.where(valid, cells, 0)]  # (n, c, 2)
    x = np.where(valid, corners[..., 0], np.nan)
    y = np.where(valid, corners[..., 1], np.nan)
    return np.column_stack(
        (np.nanmin(x, axis=1), np.nanmax(x, axis=1), np.nanmin(y, axis=1), np.nanmax(y, axis=1))
    )


def event_extents(history: GrowthHistory) -> dict[str, np.ndarray]:
    """x_min, x_max, y_min, y_max, length, height and area after every event (n_events + 1,)."""
    bounds = _cell_bounds(history)
    events = history.n_events + 1
    broken = np.flatnonzero(history.break_event >= 0)
    event = history.break_event[broken]
    out = {}
    for column, (name, reduce, start) in enumerate(
        (
            ("x_min", np.minimum, np.inf),
            ("x_max", np.maximum, -np.inf),
            ("y_min", np.minimum, np.inf),
            ("y_max", np.maximum, -np.inf),
        )
    ):
        per_event = np.full(events, start)
        reduce.at(per_event, event, bounds[broken, column])
        out[name] = reduce.accumulate(per_event)
    out["length"] = out["x_max"] - out["x_min"]
    out["height"] = out["y_max"] - out["y_min"]
    out["area"] = history.event_broken_area()
    return out


def footprint_measures(history: GrowthHistory, event: int | None = None) -> dict[str, float]:
    """The front measures after ``event`` (default: the last), plain floats."""
    index = history.n_events if event is None else int(event)
    extents = event_extents(history)
    measures = {name: float(extents[name][index]) for name in FOOTPRINT_FIELDS}
    measures["equivalent_radius"] = float(np.sqrt(measures["area"] / np.pi))
    return measures


def footprint_outline(history: GrowthHistory, event: int | None = None) -> list[np.ndarray]:
    """Closed polylines ((k, 2) arrays, first point repeated last) of the broken set's boundary:
    the cell edges with a broken cell on one side only (or on the mesh boundary)."""
    broken = history.broken_mask(event)
    cells = np.asarray(history.cells)
    counts = np.count_nonzero(cells >= 0, axis=1)
    starts, ends = [], []
    for cell in np.flatnonzero(broken):
        corners = cells[cell, : counts[cell]]
        starts.append(corners)
        ends.append(np.roll(corners, -1))
    if not starts:
        return []
    starts = np.concatenate(starts)
    ends = np.concatenate(ends)
    # An interior edge appears twice with opposite directions: keep the edges seen once.
    keys = np.sort(np.column_stack((starts, ends)), axis=1)
    _, inverse, multiplicity = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    single = multiplicity[inverse.ravel()] == 1
    # A vertex where two loops touch has two outgoing boundary edges: keep a list per vertex.
    successors: dict[int, list[int]] = {}
    for start, end in zip(starts[single].tolist(), ends[single].tolist(), strict=True):
        successors.setdefault(start, []).append(end)
    vertices = np.asarray(history.vertices, dtype=float)
    loops = []
    while successors:
        first = next(iter(successors))
        loop, current = [first], first
        while True:
            following = successors[current].pop()
            if not successors[current]:
                del successors[current]
            if following == first or following not in successors:
                break
            loop.append(following)
            current = following
        loop.append(first)
        loops.append(vertices[loop])
    return loops


def footprint_summary(
    history: GrowthHistory, reference: ReferenceFootprint | None = None
) -> dict[str, object]:
    """The JSON fields of the front measures (:data:`FOOTPRINT_FIELDS`) and, with a reference,
    ``area_error``, ``length_error``, ``height_error``, ``footprint_mismatch`` at the final
    volume and ``footprint_windows`` (:func:`footprint_errors_by_window`)."""
    measures = footprint_measures(history)
    summary: dict[str, object] = {name: measures[name] for name in FOOTPRINT_FIELDS}
    if reference is not None:
        summary.update(compare_footprint(history, reference))
        summary["footprint_windows"] = footprint_errors_by_window(history, reference)
    return summary


@dataclass(frozen=True, eq=False)
class ReferenceFootprint:
    """A reference footprint history: per state k (volumes increasing) the ``volume`` (m^3),
    ``area`` (m^2), extents ``x_min``, ``x_max``, ``y_min``, ``y_max`` (m) and the front outline
    as concatenated points ``outline_points`` (m, 2) with ``outline_offsets`` (n + 1,): the
    outline of state k is ``outline_points[outline_offsets[k]:outline_offsets[k + 1]]``."""

    volume: np.ndarray
    area: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    y_min: np.ndarray
    y_max: np.ndarray
    outline_points: np.ndarray
    outline_offsets: np.ndarray

    def __post_init__(self) -> None:
        volume = np.asarray(self.volume, dtype=float)
        if volume.ndim != 1 or volume.size < 1 or np.any(np.diff(volume) <= 0):
            raise InputError("reference_footprint", "volume", "must be increasing volumes")
        for name in ("area", "x_min", "x_max", "y_min", "y_max"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != volume.shape or not np.all(np.isfinite(values)):
                raise InputError(
                    "reference_footprint", name, f"must be {volume.size} finite values"
                )
        offsets = np.asarray(self.outline_offsets, dtype=np.int64)
        points = np.asarray(self.outline_points, dtype=float).reshape(-1, 2)
        if (
            offsets.shape != (volume.size + 1,)
            or offsets[0] != 0
            or offsets[-1] != len(points)
            or np.any(np.diff(offsets) < 0)
        ):
            raise InputError(
                "reference_footprint", "outline_offsets", "must index outline_points per state"
            )

    def at(self, volume: float) -> tuple[dict[str, float], tuple[int, int, float]]:
        """The measures at ``volume`` (linear in volume between bracketing states) and the
        bracket (k0, k1, weight of k1). Outside the reference's volumes: InputError."""
        volumes = np.asarray(self.volume, dtype=float)
        if not volumes[0] * (1 - 1e-9) <= volume <= volumes[-1] * (1 + 1e-9):
            raise InputError(
                "reference_footprint",
                f"volume {volume:.6g} m^3",
                f"must lie within the reference's volumes [{volumes[0]:.6g}, {volumes[-1]:.6g}]",
            )
        upper = int(np.clip(np.searchsorted(volumes, volume), 1, max(volumes.size - 1, 1)))
        lower = upper - 1 if volumes.size > 1 else 0
        span = volumes[upper] - volumes[lower]
        weight = float(np.clip((volume - volumes[lower]) / span, 0.0, 1.0)) if span > 0 else 0.0
        values = {
            name: float(
                (1 - weight) * getattr(self, name)[lower] + weight * getattr(self, name)[upper]
            )
            for name in ("area", "x_min", "x_max", "y_min", "y_max")
        }
        values["length"] = values["x_max"] - values["x_min"]
        values["height"] = values["y_max"] - values["y_min"]
        return values, (lower, upper, weight)

    def save(self, path: str | Path) -> Path:
        """Write the arrays as an ``.npz`` archive (atomic, no pickles)."""
        return atomic_savez(
            path,
            kind=np.asarray("footprint"),
            **{name: np.asarray(getattr(self, name)) for name in _REFERENCE_ARRAYS},
        )

    def inside(self, state: int, points: np.ndarray) -> np.ndarray:
        """Which ``points`` lie inside the outline of ``state`` (bool)."""
        start, stop = self.outline_offsets[state], self.outline_offsets[state + 1]
        outline = np.asarray(self.outline_points, dtype=float)[start:stop]
        if len(outline) < 3:
            return np.zeros(len(points), dtype=bool)
        # Imported here, for reference comparisons only: matplotlib costs 0.2 s of every
        # growth run's start-up otherwise.
        from matplotlib.path import Path as PolygonPath

        return PolygonPath(outline).contains_points(points)


_REFERENCE_ARRAYS = (
    "volume",
    "area",
    "x_min",
    "x_max",
    "y_min",
    "y_max",
    "outline_points",
    "outline_offsets",
)


def reference_from_history(history: GrowthHistory) -> ReferenceFootprint:
    """The footprint history of a growth run (its state after the last event at each injected
    volume), e.g. to compare two models' runs with each other."""
    volumes = np.asarray(history.event_volume, dtype=float)
    last = np.flatnonzero(np.r_[np.diff(volumes) > 0, True])
    last = last[volumes[last] > 0]
    state_volumes = volumes[last]
    if history.final_volume > state_volumes[-1]:  # the final state, after the last event
        last = np.r_[last, last[-1]]
        state_volumes = np.r_[state_volumes, history.final_volume]
    extents = event_extents(history)
    outlines = [max(footprint_outline(history, int(event)), key=len) for event in last]
    offsets = np.r_[0, np.cumsum([len(outline) for outline in outlines])]
    return ReferenceFootprint(
        volume=state_volumes,
        area=extents["area"][last],
        x_min=extents["x_min"][last],
        x_max=extents["x_max"][last],
        y_min=extents["y_min"][last],
        y_max=extents["y_max"][last],
        outline_points=np.concatenate(outlines) if outlines else np.zeros((0, 2)),
        outline_offsets=offsets,
    )


def read_reference_footprint(path: str | Path) -> ReferenceFootprint:
    """Read a reference footprint history (.npz of the arrays of :class:`ReferenceFootprint`)."""
    path = Path(path)
    content = read_history_archive(path)
    names = ("volume", "area", "x_min", "x_max", "y_min", "y_max")
    missing = [
        name for name in (*names, "outline_points", "outline_offsets") if name not in content
    ]
    if missing:
        raise InputError(
            "reference_footprint",
            str(path),
            "must be a footprint history written by toughcal planar",
            f"missing {', '.join(missing)}",
        )
    try:
        return ReferenceFootprint(
            **{name: content[name] for name in (*names, "outline_points", "outline_offsets")}
        )
    except (TypeError, ValueError) as error:
        raise not_a_history(path, error) from None


def compare_footprint(
    history: GrowthHistory, reference: ReferenceFootprint, event: int | None = None
) -> dict[str, float]:
    """Relative errors of area, length and height and the footprint mismatch after ``event``
    (default: the last), against the reference at the same injected volume."""
    index = history.n_events if event is None else int(event)
    measures = footprint_measures(history, index)
    volume = float(history.event_volume[index]) if event is not None else history.final_volume
    expected, (lower, upper, weight) = reference.at(volume)
    inside = (1 - weight) * reference.inside(lower, history.centroids) + weight * reference.inside(
        upper, history.centroids
    )
    broken = history.broken_mask(index).astype(float)
    mismatch = float(np.sum(history.areas * np.abs(broken - inside)) / expected["area"])
    return {
        "area_error": measures["area"] / expected["area"] - 1.0,
        "length_error": measures["length"] / expected["length"] - 1.0,
        "height_error": measures["height"] / expected["height"] - 1.0,
        "footprint_mismatch": mismatch,
    }


def footprint_errors_by_window(
    history: GrowthHistory,
    reference: ReferenceFootprint,
    windows: tuple[tuple[float, float], ...] = ASPECT_WINDOWS,
) -> list[dict[str, float]]:
    """The errors of :func:`compare_footprint` averaged over the break events whose
    length/height (the reference's) falls in each window, with their band (min, max)."""
    rows = []
    volumes = np.asarray(reference.volume, dtype=float)
    samples = []
    for event in range(1, history.n_events + 1):
        volume = float(history.event_volume[event])
        if not volumes[0] <= volume <= volumes[-1]:
            continue
        expected, _ = reference.at(volume)
        aspect = expected["length"] / expected["height"]
        samples.append((aspect, compare_footprint(history, reference, event)))
    for low, high in windows:
        members = [errors for aspect, errors in samples if low <= aspect < high]
        row: dict[str, float] = {"window_low": low, "window_high": high, "count": len(members)}
        for name in ("area_error", "length_error", "height_error", "footprint_mismatch"):
            values = np.asarray([errors[name] for errors in members])
            row[name] = float(values.mean()) if values.size else None
            row[f"{name}_band"] = (
                [float(values.min()), float(values.max())] if values.size else None
            )
        rows.append(row)
    return rows
