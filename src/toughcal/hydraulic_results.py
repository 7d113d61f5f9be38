"""The history of a fluid-driven (hydraulic) growth run: a :class:`GrowthHistory` plus time series.

:class:`HydraulicHistory` extends :class:`~toughcal.results.GrowthHistory` (so every front
measure, the staircase levels, the radius errors and the figures work unchanged) with what the
fluid model adds:

- per accepted time step (arrays of length n_steps + 1; index 0 is the initial state):
  ``step_time`` (s), ``step_time_step`` (s, 0 for the initial state), ``step_equivalent_radius``
  (m), ``step_source_opening`` (m) and ``step_source_net_pressure`` (Pa) of the source cell
  (the cell containing the injection point), ``step_injected_volume``, ``step_stored_volume``,
  ``step_leaked_volume`` (m^3), ``step_newton_iterations``, ``step_linear_iterations``,
  ``step_broken_count``;
- ``snapshot_net_pressures`` (m, n_cells): net pressure p_f - sigma0 of broken cells at the
  snapshot times (0 for intact cells), beside the inherited ``snapshot_openings``;
- ``break_effective_stress`` (n_cells,): the effective tensile stress sigma + p_ahead (Pa) of
  each cell when it broke (0 for intact and initial cells), to be compared with its strength;
- scalars ``source_cell``, ``initial_time`` (s, the time of the initial state) and
  ``final_source_opening`` (m).

Inherited event arrays keep their meaning with two precisions for a non-uniform pressure:
``event_net_pressure`` and ``event_net_pressure_after`` are the source cell's net pressure at the
event, and ``break_net_pressure`` is the net fluid pressure acting in the breaking element ahead
(the area-weighted net pressure of its broken neighbours) when it broke.

Files: the same ``.npz`` discipline as :class:`GrowthHistory` (atomic write, no pickles, a
schema version), with ``history_kind = "hydraulic"``. A hydraulic file also loads as a plain
:class:`GrowthHistory` (the extra arrays are ignored), so every tool that reads growth histories
reads this one.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from toughcal.results import GrowthHistory
from toughcal.validation import InputError

__all__ = ["HYDRAULIC_SCHEMA_VERSION", "HydraulicHistory"]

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
    def load(cls, path: str | Path) -> HydraulicHistory:
        """Read a history written by :meth:`save` (checks both schema versions and the kind)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as archive:
                content = {name: archive[name] for name in archive.files}
        except (OSError, ValueError) as error:
            raise InputError(
                "history", str(path), "must be a toughcal history .npz file", str(error)
            ) from None
        kind = str(content.get("history_kind", ""))
        if kind != "hydraulic":
            raise InputError(
                "history", str(path), "must be a hydraulic growth history", f"kind {kind!r}"
            )
        base = GrowthHistory.load(path)  # checks the base schema version and arrays
        version = int(content.get("hydraulic_schema_version", -1))
        if version != HYDRAULIC_SCHEMA_VERSION:
            raise InputError(
                "history",
                str(path),
                f"hydraulic_schema_version must be {HYDRAULIC_SCHEMA_VERSION}",
                f"file has {version}",
            )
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
