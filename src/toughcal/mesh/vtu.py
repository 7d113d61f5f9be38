"""One VTU writer for cell data on a mesh (meshio's binary, zlib-compressed VTU).

Cells are the padded rows of :class:`~toughcal.mesh.core.Mesh` (``-1`` after the last corner);
they are grouped into meshio blocks by corner count (triangles, quads, polygons), and every cell
array follows its cells into their block.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["vtu_bytes"]

_BLOCK_TYPES = {3: "triangle", 4: "quad"}


def vtu_bytes(points: np.ndarray, cells: np.ndarray, cell_data: dict[str, np.ndarray]) -> bytes:
    """The VTU file of ``points`` ((n, 2) or (n, 3), m), padded ``cells`` and per-cell arrays."""
    # heavy: meshio loads every format it knows, 0.04 s that runs without a VTU output skip
    import meshio

    points = np.asarray(points, dtype=float)
    if points.shape[1] == 2:
        points = np.column_stack((points, np.zeros(len(points))))
    cells = np.asarray(cells)
    counts = np.count_nonzero(cells >= 0, axis=1)
    blocks = []
    data: dict[str, list[np.ndarray]] = {name: [] for name in cell_data}
    for count in np.unique(counts):
        members = np.flatnonzero(counts == count)
        blocks.append((_BLOCK_TYPES.get(int(count), "polygon"), cells[members, :count]))
        for name, values in cell_data.items():
            data[name].append(np.asarray(values)[members])
    mesh = meshio.Mesh(points, blocks, cell_data=data)
    # meshio writes to a path: a private temporary file, read back and removed.
    handle, temporary = tempfile.mkstemp(suffix=".vtu")
    os.close(handle)
    try:
        meshio.write(temporary, mesh, file_format="vtu", binary=True, compression="zlib")
        return Path(temporary).read_bytes()
    finally:
        os.unlink(temporary)
