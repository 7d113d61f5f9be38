"""Mesh data structure and builders: geometry, adjacency and refusal of bad meshes."""

import math

import numpy as np
import pytest

from toughcal.mesh import GridInfo, Mesh, PlaneTransform, grid_cell_count, square_grid
from toughcal.validation import InputError

UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_grid_cell_count_is_the_smallest_odd_count_covering_the_domain():
    assert grid_cell_count(1.0, 10.0) == 11
    assert grid_cell_count(1.0, 11.0) == 11
    assert grid_cell_count(2.0, 200.0) == 101
    assert grid_cell_count(0.1, 0.7) == 7  # 0.7 / 0.1 = 6.999...: round-off must not add 2
    assert grid_cell_count(5.0, 1.0) == 1


@pytest.mark.parametrize("center", [(0.0, 0.0), (3.25, -7.5)])
def test_square_grid_is_centred_on_its_central_cell(center):
    mesh = square_grid(0.5, 4.2, center=center)
    nx, ny = mesh.grid.shape
    assert (nx, ny) == (9, 9)
    central = mesh.grid.cell_index(nx // 2, ny // 2)
    # Exact up to one rounding of origin + 4 d: the injection point must be a cell centre.
    np.testing.assert_allclose(mesh.centroids[central], center, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mesh.areas, 0.25, rtol=1e-12)
    assert mesh.element_size == pytest.approx(0.5, rel=1e-12)
    assert mesh.kind == "square"
    # Point symmetry about the centre: the cell list maps onto itself.
    mirrored = 2.0 * np.asarray(center) - mesh.centroids[::-1]
    np.testing.assert_allclose(mirrored, mesh.centroids, atol=1e-12)


def test_grid_adjacency_counts_and_lengths():
    mesh = square_grid(1.0, 5.0)
    n = 5
    assert len(mesh.faces) == 2 * n * (n - 1)  # interior edges of an n x n grid
    assert np.all(mesh.faces[:, 0] < mesh.faces[:, 1])
    assert np.all(np.diff(mesh.faces[:, 0] * mesh.n_cells + mesh.faces[:, 1]) > 0)  # sorted
    np.testing.assert_allclose(mesh.face_lengths, 1.0)
    assert list(mesh.neighbours(12)) == [7, 11, 13, 17]
    assert list(mesh.neighbours(0)) == [1, 5]
    degree = np.diff(mesh.neighbour_offsets)
    assert degree.sum() == 2 * len(mesh.faces)
    # Neighbours share an edge: their centroids are exactly one spacing apart.
    a, b = mesh.faces.T
    np.testing.assert_allclose(np.linalg.norm(mesh.centroids[a] - mesh.centroids[b], axis=1), 1.0)


def test_grid_info_maps_cells_to_grid_positions():
    mesh = square_grid(2.0, (6.0, 10.0))
    assert mesh.grid.shape == (3, 5)
    i, j = mesh.grid.cell_ij(np.arange(mesh.n_cells))
    np.testing.assert_allclose(mesh.centroids[:, 0], (i - 1) * 2.0)
    np.testing.assert_allclose(mesh.centroids[:, 1], (j - 2) * 2.0)


def test_polygon_centroid_and_area():
    # An L-free convex pentagon and a triangle with known area and centroid.
    vertices = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 3.0], [0.0, 2.0], [6.0, 0.0]])
    cells = np.array([[0, 1, 2, 3, 4], [1, 5, 2, -1, -1]])
    mesh = Mesh(vertices, cells, kind="polygons")
    assert mesh.areas[0] == pytest.approx(8.0 + 2.0, rel=1e-14)  # rectangle + roof triangle
    # Centroid of rectangle (2, 1) area 8 and roof (2, 7/3) area 2.
    np.testing.assert_allclose(mesh.centroids[0], [2.0, (8 * 1 + 2 * 7 / 3) / 10], rtol=1e-14)
    assert mesh.areas[1] == pytest.approx(2.0, rel=1e-14)
    np.testing.assert_allclose(mesh.centroids[1], [14 / 3, 2 / 3], rtol=1e-14)
    assert mesh.faces.tolist() == [[0, 1]]
    np.testing.assert_allclose(mesh.face_lengths, [2.0])
    assert mesh.element_size == pytest.approx(math.sqrt(6.0))


def test_arrays_are_read_only():
    mesh = square_grid(1.0, 3.0)
    with pytest.raises(ValueError):
        mesh.centroids[0, 0] = 1.0
    with pytest.raises(AttributeError):
        mesh.kind = "triangles"


@pytest.mark.parametrize(
    ("vertices", "cells", "bad_cell", "words"),
    [
        (UNIT_SQUARE, np.zeros((0, 3), dtype=int), None, "empty"),
        (np.zeros((0, 2)), [[0, 1, 2]], None, "empty"),
        (UNIT_SQUARE, [[0, 1, 2], [0, 2, 7]], 1, "vertex indices"),
        (UNIT_SQUARE, [[0, 1, 2], [0, 3, 2]], 1, "inverted"),  # clockwise
        (np.vstack([UNIT_SQUARE, [[2.0, 2.0]]]), [[0, 1, 2], [0, 2, 4]], 1, "degenerate"),
        (np.vstack([UNIT_SQUARE, [[1.0, 1.0]]]), [[0, 1, 2], [0, 4, 3]], 1, "duplicate"),
        (UNIT_SQUARE, [[0, 1, 2, -1], [0, 2, 2, 3]], 1, "repeat"),
        (UNIT_SQUARE, [[0, 1, 2, -1], [0, -1, 2, 3]], 1, "padding"),
        (UNIT_SQUARE, [[0, 1, 2], [0, 1, 3]], 1, "overlapping"),
        (np.array([[0, 0], [2, 0], [1, 0.2], [1, 1.0]]), [[0, 1, 2, 3]], 0, "convex"),
        (np.array([[0, 0], [1, 0], [np.nan, 1.0]]), [[0, 1, 2]], None, "finite"),
    ],
)
def test_bad_meshes_are_refused_naming_the_first_bad_cell(vertices, cells, bad_cell, words):
    with pytest.raises(InputError) as caught:
        Mesh(np.asarray(vertices, dtype=float), np.asarray(cells))
    message = str(caught.value)
    assert words in message
    if bad_cell is not None:
        assert f"cells[{bad_cell}]" in message


def test_grid_info_must_match_the_cells():
    mesh = square_grid(1.0, 3.0)
    wrong = GridInfo(shape=(3, 3), spacing=1.0, origin=(0.0, 0.0))
    with pytest.raises(InputError, match="grid"):
        Mesh(mesh.vertices, mesh.cells, kind="square", grid=wrong)


def test_plane_transform_round_trip_and_normal():
    basis = np.array([[1.0, 0.0], [0.0, math.cos(0.3)], [0.0, math.sin(0.3)]])
    transform = PlaneTransform(origin=np.array([1.0, 2.0, 3.0]), basis=basis)
    local = np.array([[0.5, -2.0], [3.0, 4.0]])
    np.testing.assert_allclose(transform.to_local(transform.to_global(local)), local, atol=1e-14)
    np.testing.assert_allclose(transform.normal, [0.0, -math.sin(0.3), math.cos(0.3)], atol=1e-15)
    with pytest.raises(InputError, match="orthonormal"):
        PlaneTransform(origin=np.zeros(3), basis=np.array([[1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]))
