"""Planar fracture meshes: the :class:`Mesh` dataclass and its builders."""

from .builders import grid_cell_count, rotated_grid, square_grid
from .core import MESH_KINDS, GridInfo, Mesh, PlaneTransform

__all__ = [
    "Mesh",
    "GridInfo",
    "PlaneTransform",
    "MESH_KINDS",
    "square_grid",
    "rotated_grid",
    "grid_cell_count",
]
