"""The planar fracture mesh: arrays of vertices, cells, centroids, areas and edge adjacency.

All coordinates are local in-plane coordinates of the fracture plane (metres). A mesh imported
from 3-D keeps the :class:`PlaneTransform` that maps them back. Cells are convex polygons given by
counter-clockwise vertex indices, padded with ``-1`` to a common number of corners, so that
triangles, squares and Voronoi polygons share one array layout.

Everything derived (centroids, areas, faces, adjacency) is computed once in ``__post_init__``;
the mesh is frozen. A mesh that a displacement-discontinuity model cannot use (empty, indices out
of range, repeated or coincident vertices, zero-area, inverted or non-convex cells, an edge shared
by more than two cells) is refused with an :class:`~toughcal.validation.InputError` naming the
first bad cell.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from toughcal.validation import (
    InputError,
    check_finite,
    check_float_array,
    check_integer,
    check_positive,
)

__all__ = ["Mesh", "GridInfo", "PlaneTransform", "LENGTH_RANGE", "check_length"]

#: The builders that can have made a mesh (``Mesh.kind``).

# Relative tolerances of the geometric checks. A cell is degenerate when its area is below
# _AREA_TOLERANCE times the square of its longest edge (a sliver whose centroid sits on an edge)
# and non-convex when a corner turns clockwise by more than _TURN_TOLERANCE of the edge lengths.
_AREA_TOLERANCE = 1e-10
_TURN_TOLERANCE = 1e-10
# Two used vertices closer than this fraction of the mesh extent are duplicates.
_DUPLICATE_TOLERANCE = 1e-9
#: Lengths a mesh may have (m): vertex coordinates up to 1e50 in magnitude and an element size of
#: at least 1e-50. Within it every kernel term (up to the fifth power of a length) and every area
#: stays a normal double; the growth model is checked over the whole range (its dimensionless
#: result does not change) by tests/test_properties.py. Meshing and the kernels fail beyond
#: about 1e75.
LENGTH_RANGE = (1e-50, 1e50)


def check_length(parameter: str, value, unit: str = "m") -> float:
    """A length in :data:`LENGTH_RANGE` (finite, > 0)."""
    number = check_positive(parameter, value, unit)
    low, high = LENGTH_RANGE
    if not low <= number <= high:
        raise InputError(
            parameter, value, f"must be in [{low:g}, {high:g}] {unit} (the range meshes support)"
        )
    return number


@dataclass(frozen=True)
class GridInfo:
    """A uniform square grid, possibly rotated, of ``shape = (nx, ny)`` cells of side ``spacing``.

    Cell (i, j) (i along the grid's first axis) is centred at
    ``origin + i * spacing * e1 + j * spacing * e2`` with ``e1 = (cos r, sin r)`` and
    ``e2 = (-sin r, cos r)``, r = ``rotation`` (radians, counter-clockwise). Its index in the mesh
    is ``i * ny + j``: a per-cell array ``values`` is the grid ``values.reshape(shape)``.
    """

    shape: tuple[int, int]
    spacing: float
    origin: tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0

    def __post_init__(self):
        shape = self.shape
        if not isinstance(shape, tuple | list) or len(shape) != 2:
            if not (isinstance(shape, np.ndarray) and shape.shape == (2,)):
                raise InputError("grid.shape", shape, "must be two integers >= 1")
        nx, ny = (check_integer("grid.shape", value, 1) for value in shape)
        spacing = check_positive("grid.spacing", self.spacing, "m")
        rotation = check_finite("grid.rotation", self.rotation)
        origin = check_float_array("grid.origin", self.origin, (2,))
        object.__setattr__(self, "shape", (nx, ny))
        object.__setattr__(self, "origin", (float(origin[0]), float(origin[1])))
        object.__setattr__(self, "spacing", spacing)
        object.__setattr__(self, "rotation", rotation)

    @property
    def axes(self) -> np.ndarray:
        """(2, 2) array whose rows are the unit grid axes e1, e2 in local coordinates."""
        cosine, sine = math.cos(self.rotation), math.sin(self.rotation)
        return np.array([[cosine, sine], [-sine, cosine]])

    def cell_centres(self) -> np.ndarray:
        """(nx * ny, 2) centres of the cells in mesh order (index i * ny + j)."""
        nx, ny = self.shape
        i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        steps = np.stack([i.ravel(), j.ravel()], axis=1) * self.spacing
        return np.asarray(self.origin) + steps @ self.axes

    def cell_index(self, i, j):
        """Mesh index of grid cell (i, j) (arrays broadcast)."""
        return np.asarray(i) * self.shape[1] + np.asarray(j)

    def cell_ij(self, index) -> tuple[np.ndarray, np.ndarray]:
        """Grid indices (i, j) of mesh cell(s) ``index``."""
        return np.divmod(np.asarray(index), self.shape[1])


@dataclass(frozen=True, eq=False)
class PlaneTransform:
    """Map between a plane in 3-D and its local 2-D coordinates.

    ``origin`` (3,) is the point of the plane at local (0, 0); ``basis`` (3, 2) has orthonormal
    columns, the local x and y axes in global coordinates. Local = (global - origin) @ basis.
    """

    origin: np.ndarray
    basis: np.ndarray

    def __post_init__(self):
        origin = check_float_array("transform.origin", self.origin, (None,))
        basis = check_float_array("transform.basis", self.basis, (None, None))
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise InputError("transform.origin", self.origin, "must be 3 finite coordinates (m)")
        if basis.shape != (3, 2) or not np.all(np.isfinite(basis)):
            raise InputError("transform.basis", basis.shape, "must be a finite (3, 2) array")
        if not np.allclose(basis.T @ basis, np.eye(2), atol=1e-9):
            raise InputError(
                "transform.basis", basis.tolist(), "must have orthonormal columns (to 1e-9)"
            )
        origin.setflags(write=False)
        basis.setflags(write=False)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "basis", basis)

    @property
    def normal(self) -> np.ndarray:
        """(3,) unit normal of the plane, basis[:, 0] x basis[:, 1]."""
        return np.cross(self.basis[:, 0], self.basis[:, 1])

    def to_local(self, points) -> np.ndarray:
        """(n, 3) global points -> (n, 2) local coordinates (the out-of-plane part is dropped)."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.basis

    def to_global(self, points) -> np.ndarray:
        """(n, 2) local coordinates -> (n, 3) global points on the plane."""
        return self.origin + np.asarray(points, dtype=np.float64) @ self.basis.T


def _readonly(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Mesh:
    """A planar mesh of convex cells (see the module docstring).

    Parameters
    ----------
    vertices : (n_vertices, 2) float64, local in-plane coordinates (m).
    cells : (n_cells, max_corners) int64, counter-clockwise vertex indices padded with -1.
    kind : the mesh family's name (:data:`toughcal.mesh.registry.MESH_FAMILIES`), or
        ``"imported"`` for a mesh read from a file.
    grid : :class:`GridInfo` for uniform square grids ("square" and "rotated"), else None.
    transform : :class:`PlaneTransform` for meshes imported from 3-D, else None.

    Derived (read-only arrays)
    --------------------------
    centroids (n_cells, 2); areas (n_cells,); corner_counts (n_cells,);
    faces (n_faces, 2) int64 pairs (a, b), a < b, of cells sharing an edge, sorted;
    face_lengths (n_faces,); face_vertices (n_faces, 2) the shared edge's vertex indices;
    neighbour_offsets (n_cells + 1,), neighbour_indices: the neighbours of cell c by shared edge
    are ``neighbour_indices[neighbour_offsets[c]:neighbour_offsets[c + 1]]`` (sorted).
    """

    vertices: np.ndarray
    cells: np.ndarray
    kind: str = "imported"
    grid: GridInfo | None = None
    transform: PlaneTransform | None = None
    centroids: np.ndarray = field(init=False, repr=False)
    areas: np.ndarray = field(init=False, repr=False)
    corner_counts: np.ndarray = field(init=False, repr=False)
    faces: np.ndarray = field(init=False, repr=False)
    face_lengths: np.ndarray = field(init=False, repr=False)
    face_vertices: np.ndarray = field(init=False, repr=False)
    neighbour_offsets: np.ndarray = field(init=False, repr=False)
    neighbour_indices: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        vertices, cells = _check_arrays(self.vertices, self.cells)
        if not isinstance(self.kind, str) or not self.kind:
            raise InputError("mesh.kind", self.kind, "must be a family name (a non-empty string)")
        if self.grid is not None and not isinstance(self.grid, GridInfo):
            raise InputError("mesh.grid", type(self.grid).__name__, "must be a GridInfo or None")
        if self.transform is not None and not isinstance(self.transform, PlaneTransform):
            raise InputError(
                "mesh.transform", type(self.transform).__name__, "must be a PlaneTransform or None"
            )
        corner_counts = _check_padding(cells, len(vertices))
        _check_duplicate_vertices(vertices, cells, corner_counts)
        areas, centroids = _check_geometry(vertices, cells, corner_counts)
        size = math.sqrt(float(areas.mean()))
        if size < LENGTH_RANGE[0]:
            raise InputError(
                "mesh element size",
                size,
                f"must be >= {LENGTH_RANGE[0]:g} m (the range meshes support)",
                "d = sqrt(mean cell area)",
            )
        faces, face_vertices = _faces(cells, corner_counts)
        if self.grid is None:  # a grid's cells are checked against GridInfo instead
            _check_overlaps(vertices, cells, corner_counts, centroids)
        face_lengths = np.linalg.norm(
            vertices[face_vertices[:, 1]] - vertices[face_vertices[:, 0]], axis=1
        )
        offsets, indices = _adjacency(faces, len(cells))
        for name, value in (
            ("vertices", vertices),
            ("cells", cells),
            ("centroids", centroids),
            ("areas", areas),
            ("corner_counts", corner_counts),
            ("faces", faces),
            ("face_lengths", face_lengths),
            ("face_vertices", face_vertices),
            ("neighbour_offsets", offsets),
            ("neighbour_indices", indices),
        ):
            object.__setattr__(self, name, _readonly(value))
        if self.grid is not None:
            self._check_grid()

    # -- derived scalars ----------------------------------------------------------------------
    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def element_size(self) -> float:
        """d = sqrt(mean cell area) (docs/physics.md section 4; the side for squares)."""
        return float(math.sqrt(self.areas.mean()))

    @property
    def total_area(self) -> float:
        return float(self.areas.sum())

    def neighbours(self, cell: int) -> np.ndarray:
        """Sorted indices of the cells sharing an edge with ``cell``."""
        start, stop = self.neighbour_offsets[cell], self.neighbour_offsets[cell + 1]
        return self.neighbour_indices[start:stop]

    def cell_polygon(self, cell: int) -> np.ndarray:
        """(corners, 2) vertex coordinates of ``cell``, counter-clockwise."""
        return self.vertices[self.cells[cell, : self.corner_counts[cell]]]

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-cell edges as (n_cells, max_corners, 2) start and end points and a validity mask.

        Padding corners have ``mask = False`` and zero-length edges (start = end = first corner).
        Computed on first use and kept (read-only).
        """
        return self._edge_arrays

    @functools.cached_property
    def _edge_arrays(self):
        arrays = _cell_edges(self.vertices, self.cells, self.corner_counts)
        return tuple(_readonly(array) for array in arrays)

    def _check_grid(self):
        grid = self.grid
        nx, ny = grid.shape
        if nx * ny != self.n_cells:
            raise InputError(
                "mesh.grid.shape", grid.shape, f"must have nx * ny = n_cells = {self.n_cells}"
            )
        error = np.abs(grid.cell_centres() - self.centroids).max(axis=1)
        bad = np.flatnonzero(error > 1e-9 * grid.spacing)
        if bad.size:
            raise InputError(
                "mesh.grid",
                f"cell {bad[0]}",
                "must describe the cells (cell centres off the grid by more than 1e-9 spacing)",
            )
        relative_area = np.abs(self.areas / grid.spacing**2 - 1.0)
        bad = np.flatnonzero(relative_area > 1e-9)
        if bad.size:
            raise InputError(
                "mesh.grid", f"cell {bad[0]}", "cells of a grid must be squares of side spacing"
            )


# -- validation and derived arrays -------------------------------------------------------------
def _check_arrays(vertices, cells) -> tuple[np.ndarray, np.ndarray]:
    try:
        vertices = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("mesh.vertices", type(vertices).__name__, "must be numbers") from None
    if vertices.ndim != 2 or vertices.shape[1] != 2:
        raise InputError("mesh.vertices", vertices.shape, "must be an (n_vertices, 2) array")
    if len(vertices) == 0:
        raise InputError("mesh.vertices", 0, "the mesh is empty: need at least 3 vertices")
    bad = np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))
    if bad.size:
        raise InputError("mesh.vertices", f"vertex {bad[0]}", "coordinates must be finite")
    largest = float(np.abs(vertices).max())
    if largest > LENGTH_RANGE[1]:
        bad = int(np.flatnonzero(np.abs(vertices).max(axis=1) > LENGTH_RANGE[1])[0])
        raise InputError(
            "mesh.vertices",
            f"vertex {bad} at {vertices[bad].tolist()}",
            f"coordinates must be within +-{LENGTH_RANGE[1]:g} m (the range meshes support)",
        )
    cells_in = np.asarray(cells)
    if cells_in.ndim != 2 or cells_in.shape[1] < 3:
        raise InputError(
            "mesh.cells", cells_in.shape, "must be an (n_cells, max_corners >= 3) array"
        )
    if cells_in.shape[0] == 0:
        raise InputError("mesh.cells", 0, "the mesh is empty: need at least one cell")
    if not np.issubdtype(cells_in.dtype, np.integer):
        if not np.all(np.isfinite(cells_in)) or not np.all(cells_in == np.round(cells_in)):
            raise InputError("mesh.cells", cells_in.dtype, "must be integer vertex indices")
    return vertices, cells_in.astype(np.int64)


def _check_padding(cells: np.ndarray, n_vertices: int) -> np.ndarray:
    padding = cells == -1
    out_of_range = (cells < -1) | (cells >= n_vertices)
    # Padding only at the end of a row: once -1, always -1.
    misplaced = padding[:, :-1] & ~padding[:, 1:]
    bad_rows = out_of_range.any(axis=1) | misplaced.any(axis=1)
    corner_counts = (~padding).sum(axis=1)
    bad_rows |= corner_counts < 3
    bad = np.flatnonzero(bad_rows)
    if bad.size:
        cell = bad[0]
        row = cells[cell].tolist()
        if out_of_range[cell].any():
            accepted = f"vertex indices must be in [0, {n_vertices - 1}] (padding -1)"
        elif corner_counts[cell] < 3:
            accepted = "a cell needs at least 3 corners"
        else:
            accepted = "padding -1 may only follow the corners"
        raise InputError(f"mesh.cells[{cell}]", row, accepted)
    # A vertex used twice in one cell.
    ordered = np.sort(np.where(padding, -1 - np.arange(cells.shape[1]), cells), axis=1)
    repeated = np.flatnonzero((ordered[:, 1:] == ordered[:, :-1]).any(axis=1))
    if repeated.size:
        cell = repeated[0]
        raise InputError(
            f"mesh.cells[{cell}]", cells[cell].tolist(), "a cell may not repeat a vertex"
        )
    return corner_counts.astype(np.int64)


def _check_duplicate_vertices(vertices, cells, corner_counts):
    """Refuse distinct vertex indices at the same position used by cells."""
    is_used = np.zeros(len(vertices), dtype=bool)
    is_used[cells[cells >= 0]] = True
    used = np.flatnonzero(is_used)
    points = vertices[used]
    extent = float(np.ptp(points, axis=0).max()) if len(points) > 1 else 0.0
    if len(points) < 2 or extent == 0.0:
        return
    tolerance = _DUPLICATE_TOLERANCE * extent

    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    if len(pairs) == 0:
        return
    # The later index of each coincident pair is the duplicate; name the first cell using one.
    duplicate = np.zeros(len(vertices), dtype=bool)
    duplicate[used[pairs].max(axis=1)] = True
    uses = duplicate[np.where(cells >= 0, cells, 0)] & (cells >= 0)
    cell = int(np.flatnonzero(uses.any(axis=1))[0])
    vertex = int(cells[cell][uses[cell]][0])
    partner = pairs[np.flatnonzero(used[pairs].max(axis=1) == vertex)[0]]
    first = np.sort(used[partner])
    raise InputError(
        f"mesh.cells[{cell}]",
        cells[cell, : corner_counts[cell]].tolist(),
        "uses a duplicate vertex: vertices must be distinct points",
        f"vertices {int(first[0])} and {int(first[1])} coincide",
    )


def _cell_edges(vertices, cells, corner_counts):
    n_cells, max_corners = cells.shape
    corner = np.arange(max_corners)
    valid = corner[None, :] < corner_counts[:, None]
    first = cells[:, :1]
    start_index = np.where(valid, cells, first)
    next_position = np.where(corner[None, :] + 1 < corner_counts[:, None], corner[None, :] + 1, 0)
    end_index = np.take_along_axis(cells, next_position, axis=1)
    end_index = np.where(valid, end_index, first)
    return vertices[start_index], vertices[end_index], valid


def _check_geometry(vertices, cells, corner_counts):
    starts, ends, valid = _cell_edges(vertices, cells, corner_counts)
    # Shoelace area and centroid relative to the first corner (keeps round-off relative).
    anchor = starts[:, :1, :]
    a = starts - anchor
    b = ends - anchor
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    doubled_area = cross.sum(axis=1)
    areas = 0.5 * doubled_area
    lengths = np.linalg.norm(ends - starts, axis=2)
    longest = lengths.max(axis=1)
    degenerate = (np.abs(areas) <= _AREA_TOLERANCE * longest**2) | (longest == 0.0)
    inverted = (areas < 0.0) & ~degenerate
    # Convexity: consecutive edges must turn counter-clockwise (cross >= -tol |e1| |e2|).
    edge = ends - starts
    following = np.roll(edge, -1, axis=1)
    following_valid = np.roll(valid, -1, axis=1)
    # The last valid edge of each row is followed by the first edge.
    last = corner_counts - 1
    following[np.arange(len(cells)), last] = edge[:, 0]
    following_valid[np.arange(len(cells)), last] = True
    turn = edge[..., 0] * following[..., 1] - edge[..., 1] * following[..., 0]
    scale = lengths * np.linalg.norm(following, axis=2)
    concave = (valid & following_valid & (turn < -_TURN_TOLERANCE * scale)).any(axis=1)
    zero_edge = (valid & (lengths <= _AREA_TOLERANCE * longest[:, None])).any(axis=1)
    problems = (
        (degenerate | zero_edge, "is degenerate (zero area or a zero-length edge)"),
        (inverted, "is inverted (corners must be counter-clockwise)"),
        (concave & ~inverted & ~degenerate, "is not convex"),
    )
    first_bad = None
    for mask, text in problems:
        bad = np.flatnonzero(mask)
        if bad.size and (first_bad is None or bad[0] < first_bad[0]):
            first_bad = (int(bad[0]), text)
    if first_bad is not None:
        cell, text = first_bad
        raise InputError(
            f"mesh.cells[{cell}]",
            cells[cell, : corner_counts[cell]].tolist(),
            f"cell {cell} {text}",
            f"area {areas[cell]:.6g} m^2",
        )
    # Polygon centroid by the shoelace formula.
    centroid = ((a + b) * cross[..., None]).sum(axis=1) / (3.0 * doubled_area[:, None])
    return areas, centroid + anchor[:, 0, :]


def _check_overlaps(vertices, cells, corner_counts, centroids):
    """Refuse cells that overlap: no cell's centroid may lie inside or on another cell.

    (Cells sharing an edge are not enough to catch this: a cell drawn over its neighbours with
    its own vertices passes every other check, and a centroid on another cell's edge makes the
    hypersingular influence infinite.) Candidates are the centroids within each cell's
    circumradius about its centroid (a k-d tree); each is tested against the cell's edges.
    """
    starts, ends, valid = _cell_edges(vertices, cells, corner_counts)
    radii = np.where(valid, np.linalg.norm(starts - centroids[:, None, :], axis=2), 0.0).max(1)
    if len(cells) < 2:
        return
    pairs = cKDTree(centroids).query_pairs(float(radii.max()) * (1.0 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return
    owner = np.concatenate([pairs[:, 0], pairs[:, 1]])
    point = np.concatenate([pairs[:, 1], pairs[:, 0]])
    distance = np.linalg.norm(centroids[point] - centroids[owner], axis=1)
    near = distance <= radii[owner] * (1.0 + 1e-9)
    owner, point = owner[near], point[near]
    # Point inside (or on) convex cell `owner`: on the left of (or on) every edge, within a
    # relative tolerance of the edge length times the cell size.
    edge = ends[owner] - starts[owner]
    offset = centroids[point][:, None, :] - starts[owner]
    cross = edge[..., 0] * offset[..., 1] - edge[..., 1] * offset[..., 0]
    tolerance = 1e-9 * np.linalg.norm(edge, axis=2) * radii[owner][:, None]
    inside = np.all(~valid[owner] | (cross >= -tolerance), axis=1)
    if np.any(inside):
        first = int(np.flatnonzero(inside)[0])
        cell, other = int(owner[first]), int(point[first])
        raise InputError(
            f"mesh.cells[{cell}]",
            cells[cell, : corner_counts[cell]].tolist(),
            f"is overlapping cell {other} (whose centroid lies inside or on it): cells must "
            "not overlap",
        )


def _faces(cells, corner_counts):
    """Pairs of cells sharing an edge, and the edge's vertex pair; refuse non-manifold edges."""
    n_cells, max_corners = cells.shape
    corner = np.arange(max_corners)
    valid = corner[None, :] < corner_counts[:, None]
    next_position = np.where(corner[None, :] + 1 < corner_counts[:, None], corner[None, :] + 1, 0)
    start = cells[valid]
    end = np.take_along_axis(cells, next_position, axis=1)[valid]
    owner = np.broadcast_to(np.arange(n_cells)[:, None], cells.shape)[valid]
    low, high = np.minimum(start, end), np.maximum(start, end)
    order = np.lexsort((owner, high, low))
    low, high, owner, start = low[order], high[order], owner[order], start[order]
    same_as_next = (low[1:] == low[:-1]) & (high[1:] == high[:-1])
    # An edge used three or more times, or twice in the same direction (overlap / flipped cell).
    triple = same_as_next[1:] & same_as_next[:-1]
    same_direction = same_as_next & (start[1:] == start[:-1])
    if triple.any() or same_direction.any():
        candidates = []
        if triple.any():
            k = np.flatnonzero(triple)[0]
            candidates.append(int(owner[k : k + 3].max()))
        if same_direction.any():
            k = np.flatnonzero(same_direction)[0]
            candidates.append(int(owner[k : k + 2].max()))
        cell = min(candidates)
        raise InputError(
            f"mesh.cells[{cell}]",
            cells[cell, : corner_counts[cell]].tolist(),
            "shares an edge with more than one cell on the same side (overlapping cells)",
        )
    pair = np.flatnonzero(same_as_next)
    faces = np.stack([owner[pair], owner[pair + 1]], axis=1)
    faces.sort(axis=1)
    face_vertices = np.stack([low[pair], high[pair]], axis=1)
    order = np.lexsort((faces[:, 1], faces[:, 0]))
    return faces[order].astype(np.int64), face_vertices[order].astype(np.int64)


def _adjacency(faces, n_cells):
    both = np.concatenate([faces, faces[:, ::-1]])
    order = np.lexsort((both[:, 1], both[:, 0]))
    both = both[order]
    counts = np.bincount(both[:, 0], minlength=n_cells)
    offsets = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets, both[:, 1].astype(np.int64)
