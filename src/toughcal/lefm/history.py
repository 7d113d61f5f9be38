"""The footprint history of a planar LEFM run, and its ``.npz`` file (no pickles).

One state a volume (volumes strictly increasing). Per state, arrays of shape (n_states,):

- ``volume`` (m^3): the injected volume V; ``volume_error``: |stored - V|/V of the solution;
- ``fluid_pressure`` (Pa): the uniform fluid pressure p_f; ``net_pressure`` (Pa):
  p_f - sigma0 at the injection point;
- ``area`` (m^2): channel cells plus the part of each tip cell behind its straight front;
  ``equivalent_radius`` = (area/pi)^(1/2) (m);
- ``x_min``, ``x_max``, ``y_min``, ``y_max`` (m): extents of the front outline; ``length`` =
  x_max - x_min, ``height`` = y_max - y_min (m);
- ``iterations``: front iterations to reach that volume from the previous one (all the
  internal sub-steps); ``front_change``: the last iteration's largest move of the level set
  near the front, over d;
- the front outline of state k: ``outline_points[outline_offsets[k]:outline_offsets[k + 1]]``
  ((m, 2), m; a closed polyline, counter-clockwise, the first point not repeated).

And for the last state only: ``level_set`` and ``opening`` (n_cells,) in mesh order (m; the
opening of tip cells is their volume over their area), with the grid: ``grid_shape`` (2,),
``grid_spacing``, ``grid_origin`` (2,). Scalars: ``plane_strain_modulus`` (Pa),
``injection_point`` (2,) (m), ``kind`` = "footprint", ``format_version``.

These are the arrays that ``toughcal grow --reference-footprint FILE`` reads (``volume``,
``area``, the extents and the outline).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from toughcal._io import atomic_savez
from toughcal.validation import InputError, SolverError

__all__ = ["FootprintHistory", "FOOTPRINT_SERIES", "FOOTPRINT_FORMAT_VERSION"]

#: The per-state series of a footprint history, in file order.
FOOTPRINT_SERIES = (
    "volume",
    "volume_error",
    "fluid_pressure",
    "net_pressure",
    "area",
    "equivalent_radius",
    "x_min",
    "x_max",
    "y_min",
    "y_max",
    "length",
    "height",
    "iterations",
    "front_change",
)
FOOTPRINT_FORMAT_VERSION = 1


@dataclass(frozen=True, eq=False)
class FootprintHistory:
    """Per-volume measures of a planar LEFM run (see the module docstring for every field)."""

    volume: np.ndarray
    volume_error: np.ndarray
    fluid_pressure: np.ndarray
    net_pressure: np.ndarray
    area: np.ndarray
    equivalent_radius: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    y_min: np.ndarray
    y_max: np.ndarray
    length: np.ndarray
    height: np.ndarray
    iterations: np.ndarray
    front_change: np.ndarray
    outline_points: np.ndarray
    outline_offsets: np.ndarray
    level_set: np.ndarray
    opening: np.ndarray
    grid_shape: np.ndarray
    grid_spacing: float
    grid_origin: np.ndarray
    plane_strain_modulus: float
    injection_point: np.ndarray

    def __post_init__(self):
        volume = np.asarray(self.volume, dtype=np.float64)
        if volume.ndim != 1 or volume.size == 0 or np.any(np.diff(volume) <= 0.0):
            raise InputError("footprint.volume", volume.shape, "must be increasing volumes")
        for name in FOOTPRINT_SERIES:
            values = np.asarray(getattr(self, name), dtype=np.float64)
            if values.shape != volume.shape:
                raise InputError(f"footprint.{name}", values.shape, f"must be ({volume.size},)")
            object.__setattr__(self, name, values)
        offsets = np.asarray(self.outline_offsets, dtype=np.int64)
        points = np.asarray(self.outline_points, dtype=np.float64).reshape(-1, 2)
        if offsets.shape != (volume.size + 1,) or offsets[0] != 0 or offsets[-1] != len(points):
            raise InputError(
                "footprint.outline_offsets", offsets.shape, "must index outline_points per state"
            )
        object.__setattr__(self, "outline_offsets", offsets)
        object.__setattr__(self, "outline_points", points)
        for name in ("level_set", "opening", "grid_origin", "injection_point"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        object.__setattr__(self, "grid_shape", np.asarray(self.grid_shape, dtype=np.int64))
        object.__setattr__(self, "grid_spacing", float(self.grid_spacing))
        object.__setattr__(self, "plane_strain_modulus", float(self.plane_strain_modulus))

    @property
    def n_states(self) -> int:
        return int(self.volume.size)

    def outline(self, state: int = -1) -> np.ndarray:
        """(m, 2) front outline of ``state`` (default: the last)."""
        index = range(self.n_states)[state]
        return self.outline_points[self.outline_offsets[index] : self.outline_offsets[index + 1]]

    def state(self, index: int = -1) -> dict[str, float]:
        """The per-state series at ``index`` as plain floats (JSON-ready)."""
        position = range(self.n_states)[index]
        return {name: float(getattr(self, name)[position]) for name in FOOTPRINT_SERIES}

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` archive atomically (plain arrays, no pickles). A non-finite value
        anywhere is refused with a SolverError naming the field."""
        arrays: dict[str, np.ndarray] = {
            "kind": np.asarray("footprint"),
            "format_version": np.asarray(FOOTPRINT_FORMAT_VERSION),
        }
        for item in fields(self):
            value = np.asarray(getattr(self, item.name))
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise SolverError(f"footprint history not saved: {item.name} is not finite")
            arrays[item.name] = value
        return atomic_savez(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> FootprintHistory:
        """Read a file written by :meth:`save` (InputError for anything else)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as archive:
                if not hasattr(archive, "files"):
                    raise ValueError("not an .npz archive")
                content = {name: archive[name] for name in archive.files}
        except Exception as error:  # a damaged archive raises many kinds of error
            raise InputError(
                "footprint",
                str(path),
                "must be a footprint .npz written by toughcal planar",
                f"{type(error).__name__}: {error}",
            ) from None
        if str(content.get("kind", "")) != "footprint":
            raise InputError("footprint", str(path), "must be a footprint history (kind)")
        names = [item.name for item in fields(cls)]
        missing = [name for name in names if name not in content]
        if missing:
            raise InputError("footprint", str(path), f"misses {', '.join(missing)}")
        values = {name: content[name] for name in names}
        for name in ("grid_spacing", "plane_strain_modulus"):
            values[name] = float(values[name])
        return cls(**values)
