"""VTU files of growth histories for ParaView (meshio).

One file per history: the fracture-plane mesh (z = 0 in the plane's local frame) with cell data
``element_id`` (mesh order), ``break_event`` (-1 intact, 0 initial disc, k the event at which the
cell broke), ``broken`` (0/1), ``opening`` (m, the last snapshot: the final state),
``tensile_strength`` (Pa), ``break_net_pressure`` (Pa, net pressure at which the cell broke)
and, for fluid-driven histories, ``net_pressure`` (Pa, last snapshot). Cells are grouped into
meshio blocks by corner count (``triangle``, ``quad``, ``polygon``), so ``element_id`` maps them
back to mesh order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toughcal._io import atomic_write_bytes
from toughcal.mesh.vtu import vtu_bytes

__all__ = ["history_cell_data", "write_history_vtu"]


def history_cell_data(history) -> dict[str, np.ndarray]:
    """The per-cell arrays written to the VTU file, in mesh order (see the module docstring)."""
    n = history.n_cells
    openings = history.snapshot_openings
    data = {
        "element_id": np.arange(n, dtype=np.int64),
        "break_event": np.asarray(history.break_event, dtype=np.int64),
        "broken": (np.asarray(history.break_event) >= 0).astype(np.int64),
        "opening": (
            np.asarray(openings[-1], dtype=float) if openings.size else np.zeros(n, dtype=float)
        ),
        "tensile_strength": (
            np.asarray(history.tensile_strength, dtype=float)
            if history.tensile_strength.size == n
            else np.full(n, np.nan)
        ),
        "break_net_pressure": np.asarray(history.break_net_pressure, dtype=float),
    }
    pressures = getattr(history, "snapshot_net_pressures", None)
    if pressures is not None and np.asarray(pressures).size:
        data["net_pressure"] = np.asarray(pressures[-1], dtype=float)
    return data


def write_history_vtu(history, path: str | Path) -> Path:
    """Write the history's mesh and final state as a VTU file, atomically; returns the path."""
    data = history_cell_data(history)
    return atomic_write_bytes(path, vtu_bytes(history.vertices, history.cells, data))
