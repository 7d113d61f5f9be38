"""Structured tetrahedral meshes of the elastic block above a joint, and their dof orderings.

The block is the half-space side ``z >= 0`` of a joint at ``z = 0``: a box of lateral half-widths
``half_width`` around the joint centre and depth ``depth``. Its node coordinates are tensor
products of graded coordinate arrays (:func:`graded_coordinates`): spacing ``element_size`` over
the fracture region of the joint, growing geometrically towards the far faces, so that a domain
many fracture radii wide costs few elements.

Tetrahedra come from scikit-fem's own ``MeshTet.init_tensor`` (six tetrahedra per hexahedron
around the hexahedron's main diagonal). Built on the quadrant ``x, y >= 0`` and mirrored about
``x = 0`` and ``y = 0`` (``MeshTet.mirrored``; the union merges the nodes on the mirror planes),
the mesh is symmetric about both planes and about ``x = y``: the symmetry of a square grid around
its central cell, so that a symmetric problem keeps its symmetry exactly and can be solved on the
quadrant alone. The joint face is then triangulated with one diagonal per square, pointing away
from the centre in every quadrant; its P1 tributary areas (one third of the adjacent triangles,
the rule of a distinct element code's sub-contacts) are ``element_size**2`` at every fine node
except the centre, where the four diagonals meet and the area is ``4/3 element_size**2``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from toughcal.validation import InputError, check_in_range, check_positive

__all__ = [
    "graded_coordinates",
    "BODY_DIAGONALS",
    "block_tet_mesh",
    "node_grid_indices",
    "nested_dissection_order",
]


def graded_coordinates(
    element_size: float,
    fine_steps: int,
    extent: float,
    growth_ratio: float,
    *,
    near_extent: float | None = None,
    near_ratio: float | None = None,
) -> np.ndarray:
    """Coordinates ``0, d, ..., fine_steps d``, then growing steps up to exactly ``extent``.

    Beyond the fine region the step grows by ``near_ratio`` while the coordinate is below
    ``near_extent`` (if given), then by ``growth_ratio`` (r). The steps of that last stage are
    scaled by one factor so that the last coordinate is ``extent``: of the two step counts that
    bracket the remaining length the one whose factor is closer to 1, among those that keep the
    stage's first step at least as long as the step before it. Returns a strictly increasing
    float64 array starting at 0.
    """
    d = check_positive("element_size", element_size, "m")
    ratio = check_in_range("growth_ratio", growth_ratio, 1.0, 3.0, low_open=True)
    fine_steps = int(fine_steps)
    if fine_steps < 1:
        raise InputError("fine_steps", fine_steps, "must be an integer >= 1")
    extent = check_positive("extent", extent, "m")
    coordinates = list(np.arange(fine_steps + 1) * d)
    step = d
    if near_extent is not None:
        near = check_in_range("near_ratio", near_ratio, 1.0, 3.0)
        near_extent = min(float(near_extent), extent)
        while coordinates[-1] + step * near <= near_extent:
            step *= near
            coordinates.append(coordinates[-1] + step)
    start = coordinates[-1]
    remaining = extent - start
    if remaining < step * (1.0 - 1e-9):
        raise InputError(
            "block_size",
            2.0 * extent,
            f"must leave at least one element beyond the fine region (> {2 * (start + step):g} m)",
        )
    geometric = step * ratio ** np.arange(1, 400)
    sums = np.cumsum(geometric)
    count = int(np.searchsorted(sums, remaining * (1.0 - 1e-12))) + 1
    candidates = [n for n in (count - 1, count) if n >= 1]
    scales = {n: remaining / sums[n - 1] for n in candidates}
    allowed = [n for n in candidates if geometric[0] * scales[n] >= step * (1.0 - 1e-12)]
    best = min(allowed, key=lambda n: abs(math.log(scales[n])))
    graded = start + np.cumsum(geometric[:best] * scales[best])
    result = np.concatenate((np.asarray(coordinates), graded))
    result[-1] = extent
    return result


#: The four body diagonals of a hexahedron, as the (x, y) orientation of the quadrant's split:
#: (1, 1) joins the corner nearest the joint centre to the farthest (the default, symmetric
#: about x = y); the others are its images under x -> -x, y -> -y or both.
BODY_DIAGONALS = ((1, 1), (-1, 1), (1, -1), (-1, -1))


def block_tet_mesh(x_coordinates, y_coordinates, z_coordinates, quarter: bool, diagonal=(1, 1)):
    """Tetrahedral mesh (``skfem.MeshTet``) of the block from non-negative coordinate arrays.

    ``x_coordinates`` and ``y_coordinates`` start at 0 (the joint centre), ``z_coordinates`` at 0
    (the joint). ``quarter=True`` returns the quadrant ``x, y >= 0`` only (for problems symmetric
    about ``x = 0`` and ``y = 0``); otherwise the quadrant is mirrored into the full block.
    ``diagonal`` (one of :data:`BODY_DIAGONALS`) picks the body diagonal around which the
    quadrant's hexahedra are split (built on the reflected coordinates and reflected back).
    """
    if tuple(diagonal) not in BODY_DIAGONALS:
        raise InputError("diagonal", diagonal, f"must be one of {BODY_DIAGONALS}")
    from skfem import MeshTet  # optional extra (blocks)

    for name, values in (
        ("x_coordinates", x_coordinates),
        ("y_coordinates", y_coordinates),
        ("z_coordinates", z_coordinates),
    ):
        values = np.asarray(values, dtype=float)
        if values.ndim != 1 or values.size < 2 or values[0] != 0.0 or np.any(np.diff(values) <= 0):
            raise InputError(name, values.shape, "must be increasing coordinates starting at 0")
    sx, sy = diagonal
    x = np.asarray(x_coordinates, dtype=float)
    y = np.asarray(y_coordinates, dtype=float)
    mesh = MeshTet.init_tensor(
        x if sx > 0 else -x[::-1], y if sy > 0 else -y[::-1], np.asarray(z_coordinates, float)
    )
    if sx < 0:
        mesh = mesh.mirrored((1.0, 0.0, 0.0))
    if sy < 0:
        mesh = mesh.mirrored((0.0, 1.0, 0.0))
    if not quarter:
        # Joining meshes rounds coordinates to 1e-8 m (to merge the mirror planes' nodes); the
        # snap below puts them back onto the lattice, exactly symmetric and graded as asked.
        mesh = mesh + mesh.mirrored((1.0, 0.0, 0.0))
        mesh = mesh + mesh.mirrored((0.0, 1.0, 0.0))
    if sx < 0 or sy < 0 or not quarter:
        indices = node_grid_indices(mesh.p, x_coordinates, y_coordinates, z_coordinates)
        exact = np.stack(
            [
                np.sign(index) * np.asarray(values, dtype=float)[np.abs(index)]
                for index, values in zip(
                    indices, (x_coordinates, y_coordinates, z_coordinates), strict=True
                )
            ]
        )
        mesh = replace(mesh, doflocs=exact)
    return mesh


def node_grid_indices(points: np.ndarray, x_coordinates, y_coordinates, z_coordinates):
    """Integer tensor indices (ix, iy, iz) of mesh nodes ``points`` (3, n) on the coordinate arrays.

    x and y indices are signed (mirror images of a quadrant node get negative indices); z >= 0.
    Raises if a node is not on the tensor lattice (to 1e-9 of the smallest spacing).
    """
    indices = []
    for axis, coordinates in enumerate((x_coordinates, y_coordinates, z_coordinates)):
        coordinates = np.asarray(coordinates, dtype=float)
        values = points[axis]
        magnitude = np.abs(values)
        index = np.clip(np.searchsorted(coordinates, magnitude), 0, coordinates.size - 1)
        lower = np.clip(index - 1, 0, coordinates.size - 1)
        pick = np.where(
            np.abs(coordinates[lower] - magnitude) < np.abs(coordinates[index] - magnitude),
            lower,
            index,
        )
        # scikit-fem rounds joined meshes' coordinates to 1e-8 m.
        tolerance = 1e-6 * float(np.min(np.diff(coordinates))) + 1e-8
        if np.any(np.abs(coordinates[pick] - magnitude) > tolerance):
            raise InputError("mesh", "nodes", "are not on the tensor-product lattice")
        indices.append(np.where(values < 0.0, -pick, pick).astype(np.int64))
    return tuple(indices)


def nested_dissection_order(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, leaf: int = 48):
    """Geometric nested-dissection ordering of the nodes of a tensor-product mesh.

    The node set is split at the middle lattice plane of its longest extent; the two halves are
    ordered recursively and the separating plane last. On a 3-D lattice this bounds the fill of
    a sparse factorisation near O(n^(4/3)), well below what a column ordering of the assembled
    matrix finds (measured: 1.5 times less fill and 3 times less time than SuperLU's COLAMD).
    Returns a permutation of ``arange(len(ix))``.
    """
    coordinates = np.stack([np.asarray(ix), np.asarray(iy), np.asarray(iz)], axis=0)
    order: list[np.ndarray] = []
    # Explicit stack of (nodes, separator-pending) to avoid deep recursion; post-order emission.
    stack: list[tuple[np.ndarray, bool]] = [(np.arange(coordinates.shape[1]), False)]
    while stack:
        nodes, is_separator = stack.pop()
        if is_separator or nodes.size <= leaf:
            order.append(nodes)
            continue
        local = coordinates[:, nodes]
        low, high = local.min(axis=1), local.max(axis=1)
        axis = int(np.argmax(high - low))
        if high[axis] - low[axis] < 2:
            order.append(nodes)
            continue
        middle = (int(high[axis]) + int(low[axis])) // 2
        left = nodes[local[axis] < middle]
        right = nodes[local[axis] > middle]
        separator = nodes[local[axis] == middle]
        # Pushed in reverse: left is emitted first, then right, then the separator.
        stack.append((separator, True))
        stack.append((right, False))
        stack.append((left, False))
    permutation = np.concatenate(order)
    if permutation.size != coordinates.shape[1]:
        raise AssertionError("nested dissection lost nodes")  # pragma: no cover
    return permutation
