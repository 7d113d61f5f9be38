"""Import of planar fracture meshes with meshio (.msh, .vtu, .vtk, .obj, .stl, ...).

A mesh in 3-D is accepted when all the vertices its surface cells use lie on one plane: the plane
is fitted by SVD (least squares through the centroid of the used vertices), the vertices are
mapped to local 2-D coordinates and the :class:`~toughcal.mesh.core.PlaneTransform` is kept on the
mesh for the way back (exports). The local frame is deterministic: the normal is oriented with a
non-negative global z component (for a vertical plane, non-negative y, then x); the local x axis is
the global x axis projected on the plane (global y if x is normal to it); the local origin is the
point of the plane closest to the global origin. So a mesh lying in z = 0 keeps its own x, y.

Refused, by name of the first bad cell: vertices off the plane by more than ``planarity_tolerance``
times the mesh extent (the message gives the largest distance); no surface cells; and everything
:class:`~toughcal.mesh.core.Mesh` refuses. Cells are re-ordered counter-clockwise in the local
frame (meshes written with either winding are accepted). Only linear surface cells are read
(triangle, quad, polygon); line and point cells (boundaries, markers) are ignored; quadratic cells
are refused.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path

import numpy as np

from toughcal.mesh.core import LENGTH_RANGE, Mesh, PlaneTransform
from toughcal.validation import InputError, check_positive

__all__ = ["read_mesh", "fit_plane", "mesh_from_points_and_cells"]

_SURFACE_TYPES = {"triangle": 3, "quad": 4}
_IGNORED_TYPES = {"vertex", "line", "line3"}


def fit_plane(points: np.ndarray) -> tuple[PlaneTransform, np.ndarray]:
    """Least-squares plane through (n, 3) points: (transform, signed distances (n,) from it)."""
    points = np.asarray(points, dtype=np.float64)
    centroid = points.mean(axis=0)
    _, _, rows = np.linalg.svd(points - centroid, full_matrices=False)
    normal = rows[2]
    # Deterministic orientation: first non-negligible of (z, y, x) positive.
    for axis in (2, 1, 0):
        if abs(normal[axis]) > 1e-12:
            if normal[axis] < 0:
                normal = -normal
            break
    normal /= np.linalg.norm(normal)
    first = np.array([1.0, 0.0, 0.0])
    if np.linalg.norm(np.cross(first, normal)) < 1e-8:
        first = np.array([0.0, 1.0, 0.0])
    axis_x = first - (first @ normal) * normal
    axis_x /= np.linalg.norm(axis_x)
    axis_y = np.cross(normal, axis_x)
    origin = (centroid @ normal) * normal
    transform = PlaneTransform(origin=origin, basis=np.stack([axis_x, axis_y], axis=1))
    return transform, (points - centroid) @ normal


def _surface_cells(mesh_in, path) -> list[np.ndarray]:
    rows = []
    for block in mesh_in.cells:
        kind = block.type
        if kind in _IGNORED_TYPES:
            continue
        data = np.asarray(block.data)
        if kind in _SURFACE_TYPES or kind.startswith("polygon"):
            rows.extend(list(data) if data.ndim == 2 else [np.asarray(c) for c in data])
        else:
            raise InputError(
                "mesh file",
                str(path),
                "must hold linear surface cells (triangle, quad, polygon)",
                f"found cells of type {kind!r}",
            )
    if not rows:
        raise InputError("mesh file", str(path), "holds no surface cells: the mesh is empty")
    return rows


def mesh_from_points_and_cells(
    points, cells, *, planarity_tolerance: float = 1e-6, kind: str = "imported"
) -> Mesh:
    """A :class:`Mesh` from (n, 2) or (n, 3) points and a list of cells (vertex index sequences).

    3-D points are fitted to a plane (module docstring); every cell is re-ordered
    counter-clockwise in the local frame.
    """
    points = np.asarray(points, dtype=np.float64)
    tolerance = check_positive("planarity_tolerance", planarity_tolerance)
    if points.ndim != 2 or points.shape[1] not in (2, 3) or len(points) == 0:
        raise InputError("mesh points", points.shape, "must be a non-empty (n, 2) or (n, 3) array")
    if len(cells) == 0:
        raise InputError("mesh cells", 0, "the mesh is empty: need at least one cell")
    max_corners = max(len(cell) for cell in cells)
    padded = np.full((len(cells), max_corners), -1, dtype=np.int64)
    for row, cell in enumerate(cells):
        padded[row, : len(cell)] = cell
    used_mask = padded >= 0
    if padded.max() >= len(points):
        bad = int(np.flatnonzero((padded >= len(points)).any(axis=1))[0])
        raise InputError(
            f"mesh.cells[{bad}]",
            padded[bad][used_mask[bad]].tolist(),
            f"vertex indices must be in [0, {len(points) - 1}]",
        )
    used = np.unique(padded[used_mask])
    with np.errstate(invalid="ignore"):
        bad_points = ~(np.abs(points[used]) <= LENGTH_RANGE[1]).all(axis=1)  # NaN is bad too
    if np.any(bad_points):
        vertex = int(used[np.flatnonzero(bad_points)[0]])
        raise InputError(
            f"mesh points[{vertex}]",
            points[vertex].tolist(),
            f"coordinates must be finite and within +-{LENGTH_RANGE[1]:g} m "
            "(the range meshes support)",
        )
    transform = None
    if points.shape[1] == 3:
        transform, distance = fit_plane(points[used])
        extent = float(np.ptp(points[used], axis=0).max())
        off = np.zeros(len(points))
        off[used] = np.abs(distance)
        limit = tolerance * extent
        if off.max() > limit:
            bad_vertex = off > limit
            bad = int(
                np.flatnonzero(
                    (bad_vertex[np.where(used_mask, padded, 0)] & used_mask).any(axis=1)
                )[0]
            )
            raise InputError(
                f"mesh.cells[{bad}]",
                padded[bad][used_mask[bad]].tolist(),
                f"lies outside the fitted plane: vertices must be within {tolerance:g} of the "
                f"mesh extent ({limit:.3g} m) of one plane",
                f"largest out-of-plane distance {off.max():.6g} m",
            )
        local = np.zeros((len(points), 2))
        local[used] = transform.to_local(points[used])  # unused vertices may be anything
    else:
        local = points.copy()
    # Drop unused vertices and re-index.
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    padded = np.where(used_mask, remap[np.where(used_mask, padded, 0)], -1)
    local = local[used]
    # Counter-clockwise in the local frame: reverse the corners of clockwise cells.
    corners = used_mask.sum(axis=1)
    xy = local[np.where(used_mask, padded, padded[:, :1])]
    shifted = np.roll(xy, -1, axis=1)
    last = corners - 1
    shifted[np.arange(len(padded)), last] = xy[:, 0]
    cross = (xy[..., 0] * shifted[..., 1] - xy[..., 1] * shifted[..., 0]) * used_mask
    clockwise = cross.sum(axis=1) < 0
    for row in np.flatnonzero(clockwise):
        padded[row, : corners[row]] = padded[row, : corners[row]][::-1]
    return Mesh(vertices=local, cells=padded, kind=kind, transform=transform)


def read_mesh(path, *, planarity_tolerance: float = 1e-6, file_format: str | None = None) -> Mesh:
    """Read a planar mesh with meshio (any format it reads) into a :class:`Mesh` (kind "imported").

    ``planarity_tolerance``: accepted out-of-plane distance as a fraction of the mesh extent.
    ``file_format``: meshio's format name when the extension does not tell.
    """

    path = Path(path)
    if not path.is_file():
        raise InputError("mesh file", str(path), "must be an existing file")
    # meshio prints its read errors and warnings (to stdout and stderr) and, for some unreadable
    # files, calls sys.exit: keep its chatter out of the CLI's one-line messages, and turn every
    # failure into an InputError.
    # heavy: meshio loads every format it knows, 0.04 s that runs without a mesh file skip
    import meshio

    chatter = io.StringIO()
    try:
        with (
            contextlib.redirect_stdout(chatter),
            contextlib.redirect_stderr(chatter),
            warnings.catch_warnings(),
        ):
            warnings.simplefilter("ignore")  # e.g. numpy overflow while sniffing a binary STL
            mesh_in = meshio.read(path, file_format=file_format)
    except (Exception, SystemExit) as error:  # meshio raises many types for unreadable files
        said = " ".join(chatter.getvalue().split())
        detail = f"{type(error).__name__}: {error}" if str(error) not in ("", "1") else said
        raise InputError(
            "mesh file", str(path), "must be a mesh meshio can read", detail[:300]
        ) from None
    cells = _surface_cells(mesh_in, path)
    return mesh_from_points_and_cells(
        mesh_in.points, cells, planarity_tolerance=planarity_tolerance, kind="imported"
    )
