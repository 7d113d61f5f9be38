"""Planar fracture meshes: the :class:`Mesh` dataclass, its builders and the meshio reader."""

from toughcal.mesh.builders import grid_cell_count, perturbed_grid, rotated_grid, square_grid
from toughcal.mesh.core import GridInfo, Mesh, PlaneTransform
from toughcal.mesh.io import fit_plane, mesh_from_points_and_cells, read_mesh
from toughcal.mesh.unstructured import TRIANGLE_BACKENDS, triangle_mesh, voronoi_mesh

__all__ = [
    "Mesh",
    "GridInfo",
    "PlaneTransform",
    "TRIANGLE_BACKENDS",
    "square_grid",
    "rotated_grid",
    "perturbed_grid",
    "triangle_mesh",
    "voronoi_mesh",
    "grid_cell_count",
    "read_mesh",
    "fit_plane",
    "mesh_from_points_and_cells",
]
