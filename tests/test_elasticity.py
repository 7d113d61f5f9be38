"""Elasticity kernels and operators against closed forms, quadrature and cutde."""

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
import scipy.integrate

from toughcal.elasticity import (
    _compiled,
    kernels,
    linalg,
    make_operator,
    operator_kinds,
    operators,
)
from toughcal.mesh import (
    Mesh,
    perturbed_grid,
    read_mesh,
    rotated_grid,
    square_grid,
    triangle_mesh,
    voronoi_mesh,
)
from toughcal.validation import InputError, SolverError

YOUNGS_PLANE_STRAIN = 20e9
PENTAGON = np.array([[0.0, 0.0], [2.0, -0.3], [2.6, 1.2], [1.1, 2.0], [-0.4, 1.0]])
TRIANGLE = np.array([[0.0, 0.0], [1.0, 0.2], [0.3, 0.9]])


# -- kernels ------------------------------------------------------------------------------------
def _inside_factor_by_polar_quadrature(point, polygon):
    """G = Int_0^{2 pi} d theta / rho_b(theta) for a point inside a convex polygon.

    Independent of the edge sum: the finite part of Int rho^-2 d rho from 0 to rho_b is -1/rho_b.
    """
    starts, ends = polygon, np.roll(polygon, -1, axis=0)
    tangents = (ends - starts) / np.linalg.norm(ends - starts, axis=1)[:, None]
    normals = np.stack([tangents[:, 1], -tangents[:, 0]], axis=1)
    distances = np.einsum("ij,ij->i", starts - point, normals)

    def inverse_reach(theta):
        direction = np.array([math.cos(theta), math.sin(theta)])
        cosines = normals @ direction
        reach = np.where(cosines > 0, distances / np.where(cosines > 0, cosines, 1.0), np.inf)
        return 1.0 / reach.min()

    corners = np.sort(np.mod(np.arctan2(*(polygon - point).T[::-1]), 2 * math.pi))
    value, _ = scipy.integrate.quad(
        inverse_reach, 0.0, 2 * math.pi, points=corners, limit=200, epsabs=0, epsrel=1e-13
    )
    return value


@pytest.mark.parametrize("polygon", [PENTAGON, TRIANGLE], ids=["pentagon", "triangle"])
def test_finite_part_inside_matches_polar_quadrature(polygon):
    rng = np.random.default_rng(3)
    weights = rng.dirichlet(np.ones(len(polygon)), size=5)
    for point in weights @ polygon:
        expected = _inside_factor_by_polar_quadrature(point, polygon)
        # Adaptive quadrature of a piecewise-smooth integrand at epsrel 1e-13: 1e-11 is the
        # quadrature's accuracy, not the kernel's.
        assert kernels.polygon_factor(point, polygon) == pytest.approx(expected, rel=1e-11)


@pytest.mark.parametrize("polygon", [PENTAGON, TRIANGLE], ids=["pentagon", "triangle"])
def test_outside_matches_area_quadrature(polygon):
    # -Int 1/rho^3 dA over the polygon (fan of triangles from corner 0), by scipy dblquad.
    points = np.array([[4.0, 0.5], [-1.0, -1.0], [1.0, 3.5], [0.6, -0.8]])
    for point in points:
        total = 0.0
        for k in range(1, len(polygon) - 1):
            a, b, c = polygon[0], polygon[k], polygon[k + 1]

            def integrand(v, u, a=a, b=b, c=c, point=point):
                x = a + u * (b - a) + v * (c - a)
                return 1.0 / np.linalg.norm(x - point) ** 3

            jacobian = abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
            value, _ = scipy.integrate.dblquad(
                integrand, 0, 1, 0, lambda u: 1 - u, epsabs=0, epsrel=1e-12
            )
            total -= jacobian * value
        # Smooth integrand away from the polygon: dblquad is good to ~1e-12; allow 1e-10.
        assert kernels.polygon_factor(point, polygon) == pytest.approx(total, rel=1e-10)


def test_square_self_term_and_rectangle_corner_form():
    side = 0.7
    square = side * (np.array([[0, 0], [1, 0], [1, 1], [0, 1]]) - 0.5)
    # Closed form 8 sqrt(2)/d; both evaluate a handful of square roots: 1e-14.
    assert kernels.polygon_factor(np.zeros(2), square) == pytest.approx(
        8 * math.sqrt(2) / side, rel=1e-14
    )
    rng = np.random.default_rng(0)
    targets = rng.uniform(-2.0, 2.0, (200, 2))
    lower, upper = np.array([-0.3, -0.5]), np.array([0.4, 0.2])
    edge_form = kernels.rectangle_factor(targets, lower, upper)
    corner_form = kernels.rectangle_factor_by_corners(
        lower[0] - targets[:, 0],
        upper[0] - targets[:, 0],
        lower[1] - targets[:, 1],
        upper[1] - targets[:, 1],
    )
    # Within a few sizes of the rectangle the corner form loses at most (4/0.7)^2 ~ 30 ulps.
    np.testing.assert_allclose(edge_form, corner_form, rtol=1e-12)


def _edge_term_high_precision(target, start, end):
    """(1/h)(s2/r2 - s1/r1) in 60-digit decimal arithmetic (the direct, cancelling form)."""
    getcontext().prec = 60
    tx, ty = (Decimal(float(v)) for v in target)
    ax, ay = (Decimal(float(v)) for v in start)
    bx, by = (Decimal(float(v)) for v in end)
    length = ((bx - ax) ** 2 + (by - ay) ** 2).sqrt()
    ux, uy = (bx - ax) / length, (by - ay) / length
    rx, ry = ax - tx, ay - ty
    h = rx * uy - ry * ux
    s1 = rx * ux + ry * uy
    s2 = s1 + length
    r1 = (h * h + s1 * s1).sqrt()
    r2 = (h * h + s2 * s2).sqrt()
    return float((s2 / r2 - s1 / r1) / h)


@pytest.mark.parametrize("offset", [1e-3, 1e-6, 1e-9, -1e-7])
def test_edge_term_is_stable_near_the_extension_of_the_edge(offset):
    start, end = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    target = np.array([1.7, offset])  # beyond the end, just off the edge's line
    expected = _edge_term_high_precision(target, start, end)
    # The stable form has no cancellation: a few ulps. The naive form loses ~1/offset^2 ulps.
    assert kernels.edge_factor(target, start, end) == pytest.approx(expected, rel=1e-13)


def test_kernel_matches_cutde_triangular_dislocations():
    cutde = pytest.importorskip("cutde.fullspace")
    rng = np.random.default_rng(1)
    triangles = rng.uniform(-1, 1, (12, 3, 2))
    first, second = triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    clockwise = first[:, 0] * second[:, 1] - first[:, 1] * second[:, 0] < 0
    triangles[clockwise] = triangles[clockwise][:, ::-1]
    points = np.vstack([rng.uniform(-2, 2, (20, 2)), triangles.mean(axis=1)])
    shear_modulus, poisson = 1.0, 0.25
    plane_strain = 2 * shear_modulus / (1 - poisson)  # E/(1-nu^2) with E = 2 mu (1 + nu)
    padded = np.concatenate([triangles, np.zeros((12, 3, 1))], axis=2)
    observation = np.concatenate([points, np.zeros((len(points), 1))], axis=1)
    strain = cutde.strain_matrix(observation, padded, poisson)[:, :, :, 2]  # tensile slip
    stress = cutde.strain_to_stress(
        np.transpose(strain, (0, 2, 1)).reshape(-1, 6), shear_modulus, poisson
    ).reshape(len(points), 12, 6)[..., 2]
    factors = np.array([[kernels.polygon_factor(p, t) for t in triangles] for p in points])
    # sigma_zz = -t = -(E'/(8 pi)) G for unit opening. cutde's analytic TDE is double precision
    # with its own cancellations near edges: 1e-9 relative to the largest entry.
    expected = -plane_strain / (8 * math.pi) * factors
    np.testing.assert_allclose(stress, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


# -- the shared operator contract ---------------------------------------------------------------
def _split_grid_into_triangles(element_size, size):
    grid = square_grid(element_size, size)
    nx, ny = grid.grid.shape
    cells = []
    for i in range(nx):
        for j in range(ny):
            a, b, c, d = grid.cells[i * ny + j]
            if (i + j) % 2:
                cells += [[a, b, c], [a, c, d]]
            else:
                cells += [[a, b, d], [b, c, d]]
    return Mesh(grid.vertices, np.array(cells), kind="triangles")


def _reference_matrix(mesh):
    """The slow obvious matrix: one polygon_factor call per cell (independent of cell_factor)."""
    columns = [
        kernels.polygon_factor(mesh.centroids, mesh.cell_polygon(c)) for c in range(mesh.n_cells)
    ]
    return kernels.traction_prefactor(YOUNGS_PLANE_STRAIN) * np.stack(columns, axis=1)


MESHES = {
    "square": lambda: square_grid(2.0, 34.0),  # 17 x 17
    "rotated": lambda: rotated_grid(1.5, (20.0, 14.0), rotation=0.4),
    "split squares": lambda: _split_grid_into_triangles(1.0, 11.0),
    # Large enough (about 40 d across) that the precorrected FFT's far field (beyond 6 d) matters.
    "triangles": lambda: triangle_mesh(1.0, 40.0, seed=1),
    "polygons": lambda: voronoi_mesh(1.0, (40.0, 30.0), seed=2),
    "perturbed": lambda: perturbed_grid(1.0, 35.0, 0.25, seed=3),
}
# (operator kind, mesh name, relative agreement with the reference it must reach)
CONTRACT_CASES = [
    ("dense", "square", 1e-12),
    ("dense", "split squares", 1e-12),
    ("dense", "triangles", 1e-12),
    ("fft", "square", 1e-10),
    ("fft", "rotated", 1e-10),
    ("pfft", "triangles", 1e-6),
    ("pfft", "polygons", 1e-6),
    ("pfft", "perturbed", 1e-6),
    ("pfft", "square", 1e-6),
]


@pytest.fixture(scope="module")
def meshes_and_references():
    built = {name: build() for name, build in MESHES.items()}
    return {name: (mesh, _reference_matrix(mesh)) for name, mesh in built.items()}


def _disc(mesh, fraction=0.6):
    centre = mesh.centroids.mean(axis=0)
    radius = fraction * 0.5 * np.ptp(mesh.centroids, axis=0).min()
    return np.flatnonzero(np.linalg.norm(mesh.centroids - centre, axis=1) < radius)


@pytest.mark.parametrize(("kind", "mesh_name", "tolerance"), CONTRACT_CASES)
def test_operator_contract(kind, mesh_name, tolerance, meshes_and_references):
    mesh, reference = meshes_and_references[mesh_name]
    operator = make_operator(mesh, YOUNGS_PLANE_STRAIN, kind=kind)
    assert operator.kind == kind
    rng = np.random.default_rng(7)
    # matvec: random and smooth openings, relative 2-norm error.
    for openings in (rng.standard_normal(mesh.n_cells), np.cos(mesh.centroids[:, 0] / 5.0)):
        expected = reference @ openings
        error = np.linalg.norm(operator.matvec(openings) - expected) / np.linalg.norm(expected)
        assert error <= tolerance
    # block and diagonal, relative to the largest coefficient.
    scale = np.abs(reference).max()
    rows = rng.choice(mesh.n_cells, 40, replace=False)
    cols = rng.choice(mesh.n_cells, 25, replace=False)
    block = operator.block(rows, cols)
    assert block.shape == (40, 25)
    assert np.abs(block - reference[np.ix_(rows, cols)]).max() <= tolerance * scale
    assert np.abs(operator.diagonal() - reference.diagonal()).max() <= tolerance * scale
    # symmetric flag honest: an operator that claims symmetry (and so uses CG) must be right.
    asymmetry = np.abs(reference - reference.T).max() / scale
    if operator.symmetric:
        assert asymmetry <= 1e-12
    if kind in ("fft", "dense") and mesh.grid is not None:
        assert operator.symmetric  # uniform grids are symmetric and must get CG
    # Solve on a disc, direct and iterative paths, against the reference's direct solve.
    subset = rng.permutation(_disc(mesh))
    tractions = 1e6 * (1.0 + 0.3 * np.sin(mesh.centroids[subset, 1]))
    expected = np.linalg.solve(reference[np.ix_(subset, subset)], tractions)
    direct = operator.solve(subset, tractions)
    operator.direct_solve_limit = 0
    iterative = operator.solve(subset, tractions, tolerance=1e-12)
    warm = operator.solve(subset, tractions, initial=iterative * (1 + 1e-3), tolerance=1e-12)
    # The restricted matrix has condition ~ 10-100: the solutions inherit the operator's
    # tolerance times that (1e3 margin) plus the solve tolerance.
    for solution in (direct, iterative, warm):
        relative = np.linalg.norm(solution - expected) / np.linalg.norm(expected)
        assert relative <= 1e3 * (tolerance + 1e-12)
    # Bad inputs.
    with pytest.raises(InputError):
        operator.matvec(np.ones(mesh.n_cells + 1))
    with pytest.raises(InputError):
        operator.solve(np.array([0, 0]), np.ones(2))
    with pytest.raises(InputError):
        operator.solve(subset, np.ones(len(subset) - 1))
    with pytest.raises(InputError):
        operator.block([mesh.n_cells], [0])


def test_boolean_subset_and_empty_subset():
    mesh = square_grid(1.0, 7.0)
    operator = make_operator(mesh, YOUNGS_PLANE_STRAIN)
    mask = np.linalg.norm(mesh.centroids, axis=1) < 2.0
    by_mask = operator.solve(mask, np.ones(mask.sum()))
    by_index = operator.solve(np.flatnonzero(mask), np.ones(mask.sum()))
    np.testing.assert_array_equal(by_mask, by_index)
    assert operator.solve(np.array([], dtype=int), np.zeros(0)).shape == (0,)


def test_make_operator_chooses_by_mesh_type():
    assert make_operator(square_grid(1.0, 5.0), YOUNGS_PLANE_STRAIN).kind == "fft"
    assert make_operator(_split_grid_into_triangles(1.0, 5.0), YOUNGS_PLANE_STRAIN).kind == "dense"
    assert {"auto", "dense", "fft"} <= set(operator_kinds())
    with pytest.raises(InputError, match="operator kind"):
        make_operator(square_grid(1.0, 5.0), YOUNGS_PLANE_STRAIN, kind="hmatrix-from-nowhere")
    with pytest.raises(InputError, match="uniform grid"):
        make_operator(_split_grid_into_triangles(1.0, 5.0), YOUNGS_PLANE_STRAIN, kind="fft")


def test_iterative_solver_failure_raises_with_residual():
    matrix = np.diag(np.linspace(1.0, 1e4, 200))
    with pytest.raises(SolverError, match="residual"):
        linalg.conjugate_gradient(lambda v: matrix @ v, np.ones(200), max_iterations=3)
    with pytest.raises(SolverError, match="residual"):
        linalg.gmres(
            lambda v: matrix @ v + 1e-3 * v[::-1],
            np.ones(200),
            restart=2,
            max_iterations=4,
            inverse_diagonal=np.ones(200),
        )


# -- Sneddon's pressurised disc -----------------------------------------------------------------
def _pressurised_disc(radius_in_cells):
    """Uniform pressure on the grid cells with centroid inside R = N d; Sneddon at R_eq."""
    spacing, pressure = 1.0, 1e6
    radius = radius_in_cells * spacing
    mesh = square_grid(spacing, 2 * 3.2 * radius)  # room for the stress ahead up to r = 3 R
    operator = make_operator(mesh, YOUNGS_PLANE_STRAIN)
    distance = np.linalg.norm(mesh.centroids, axis=1)
    broken = np.flatnonzero(distance < radius)
    openings = operator.solve(broken, np.full(broken.size, pressure))
    equivalent = math.sqrt(broken.size * spacing**2 / math.pi)
    centre = broken[np.argmin(distance[broken])]
    full = np.zeros(mesh.n_cells)
    full[broken] = openings
    stress = -operator.matvec(full)
    ahead = (distance >= 1.2 * equivalent) & (distance <= 3.0 * equivalent)
    rho = distance[ahead] / equivalent
    sneddon_stress = (2 * pressure / math.pi) * (1 / np.sqrt(rho**2 - 1) - np.arcsin(1 / rho))
    return {
        "d_over_R": spacing / equivalent,
        "centre": full[centre] / (8 * pressure * equivalent / (math.pi * YOUNGS_PLANE_STRAIN)) - 1,
        "volume": openings.sum()
        * spacing**2
        / (16 * pressure * equivalent**3 / (3 * YOUNGS_PLANE_STRAIN))
        - 1,
        "stress": np.max(np.abs(stress[ahead] - sneddon_stress) / sneddon_stress),
    }


@pytest.fixture(scope="module")
def disc_series():
    return [_pressurised_disc(n) for n in (12, 17, 24, 34)]


def _rate(series, key):
    d_over_r = np.array([entry["d_over_R"] for entry in series])
    error = np.array([abs(entry[key]) for entry in series])
    return np.polyfit(np.log(d_over_r), np.log(error), 1)[0]


def test_disc_opening_and_volume_converge_at_first_order(disc_series):
    at_17 = disc_series[1]
    # docs/physics.md section 6: within 1.5% (centre) and 4% (volume) at R = 17 d.
    assert abs(at_17["centre"]) < 0.015
    assert abs(at_17["volume"]) < 0.04
    # First order: fitted exponent of |error| ~ (d/R)^k over 4 sizes (R = 12 d .. 34 d; R = 8 d is
    # still pre-asymptotic for the stress, exponent 1.3 there); the staircase boundary makes
    # R_eq jitter, so allow +-0.2 around 1.
    for key in ("centre", "volume"):
        assert 0.8 < _rate(disc_series, key) < 1.2, key


def test_stress_ahead_of_the_disc_matches_sneddon(disc_series):
    for entry in disc_series:
        # docs/physics.md section 6: within 2.5 d/R (relative) at r/R = 1.2 .. 3.
        assert entry["stress"] < 2.5 * entry["d_over_R"]
    # ... and decreasing at first order (fitted exponent, same +-0.2 band).
    assert 0.8 < _rate(disc_series, "stress") < 1.2


def test_compiled_and_numpy_kernels_agree():
    if not _compiled.available():
        pytest.skip("numba is not installed")
    mesh = voronoi_mesh(1.0, 12.0, seed=1)  # polygons with padding: exercises the masks
    starts, ends, mask = mesh.edges()
    targets = np.vstack([mesh.centroids, mesh.centroids + 0.31])
    fast = kernels.cell_factor_matrix(targets, starts, ends, mask, compiled=True)
    slow = kernels.cell_factor_matrix(targets, starts, ends, mask, compiled=False)
    # Same formula and branch, different evaluation order: a few ulps of the largest entry.
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-14 * np.abs(slow).max())
    rows = np.arange(len(targets)) % mesh.n_cells
    cols = (7 * np.arange(len(targets))) % mesh.n_cells
    pairs = kernels.cell_factor_pairs(targets, starts, ends, mask, np.arange(len(targets)), cols)
    pairs_numpy = kernels.cell_factor_pairs(
        targets, starts, ends, mask, np.arange(len(targets)), cols, compiled=False
    )
    np.testing.assert_allclose(pairs, fast[np.arange(len(targets)), cols], rtol=1e-14)
    np.testing.assert_allclose(pairs_numpy, pairs, rtol=1e-13)
    assert rows.size == len(targets)


def test_auto_uses_the_fast_operator_for_large_unstructured_meshes(monkeypatch):
    mesh = triangle_mesh(1.0, 20.0)
    assert make_operator(mesh, YOUNGS_PLANE_STRAIN).kind == "dense"
    monkeypatch.setattr(operators, "DENSE_AUTO_LIMIT", mesh.n_cells - 1)
    assert make_operator(mesh, YOUNGS_PLANE_STRAIN).kind == "pfft"
    assert make_operator(square_grid(1.0, 201.0), YOUNGS_PLANE_STRAIN).kind == "fft"


def test_imported_inclined_mesh_gives_the_same_solution(tmp_path):
    meshio = pytest.importorskip("meshio")
    original = triangle_mesh(1.0, 14.0, seed=3)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, -0.8], [0.0, 0.8, 0.6]])
    points = np.c_[original.vertices, np.zeros(original.n_vertices)] @ tilt.T + [5.0, 0.0, 9.0]
    path = tmp_path / "inclined.vtu"
    meshio.write(path, meshio.Mesh(points, [("triangle", original.cells)]))
    imported = read_mesh(path)
    subsets = []
    for mesh in (original, imported):
        centre = mesh.centroids[np.argmin(np.linalg.norm(original.centroids, axis=1))]
        subsets.append(np.flatnonzero(np.linalg.norm(mesh.centroids - centre, axis=1) < 4.0))
    assert np.array_equal(*subsets)
    solutions = [
        make_operator(mesh, YOUNGS_PLANE_STRAIN).solve(subsets[0], np.full(subsets[0].size, 1e6))
        for mesh in (original, imported)
    ]
    # A rigid motion changes only round-off in the geometry (1e-14 m on 10 m): 1e-10 relative.
    np.testing.assert_allclose(solutions[1], solutions[0], rtol=1e-10)


def _triangle_disc(radius_in_cells):
    spacing, pressure = 1.0, 1e6
    radius = radius_in_cells * spacing
    mesh = triangle_mesh(spacing, 2 * radius + 3 * spacing, seed=11)
    operator = make_operator(mesh, YOUNGS_PLANE_STRAIN, kind="dense")
    distance = np.linalg.norm(mesh.centroids, axis=1)
    broken = np.flatnonzero(distance < radius)
    openings = operator.solve(broken, np.full(broken.size, pressure))
    equivalent = math.sqrt(mesh.areas[broken].sum() / math.pi)
    centre = np.argmin(distance[broken])
    return {
        "d_over_R": mesh.element_size / equivalent,
        "centre": openings[centre] / (8 * pressure * equivalent / (math.pi * YOUNGS_PLANE_STRAIN))
        - 1,
        "volume": (openings * mesh.areas[broken]).sum()
        / (16 * pressure * equivalent**3 / (3 * YOUNGS_PLANE_STRAIN))
        - 1,
    }


def test_disc_on_triangles_converges_at_first_order():
    series = [_triangle_disc(n) for n in (12, 17, 24, 30)]
    at_17 = series[1]
    # Issue 3 acceptance: within 3% (centre) and 5% (volume) at R = 17 d on triangles.
    assert abs(at_17["centre"]) < 0.03
    assert abs(at_17["volume"]) < 0.05
    for key in ("centre", "volume"):
        assert 0.8 < _rate(series, key) < 1.2, key  # first order, same band as on squares


@pytest.mark.acceptance
def test_stress_ahead_of_a_disc_on_triangles():
    # Measured: within 2.5 d/R from R = 17 d (0.134 < 0.147, 0.089 < 0.104); at 8 d and 12 d the
    # jagged front puts single cells at r = 1.2 R slightly above (0.33 vs 0.31, 0.22 vs 0.21).
    results = []
    for n in (17, 24):
        spacing, pressure, radius = 1.0, 1e6, float(n)
        mesh = triangle_mesh(spacing, 2 * 3.2 * radius)
        operator = make_operator(mesh, YOUNGS_PLANE_STRAIN)
        distance = np.linalg.norm(mesh.centroids, axis=1)
        broken = np.flatnonzero(distance < radius)
        full = np.zeros(mesh.n_cells)
        full[broken] = operator.solve(broken, np.full(broken.size, pressure))
        stress = -operator.matvec(full)
        equivalent = math.sqrt(mesh.areas[broken].sum() / math.pi)
        ahead = (distance >= 1.2 * equivalent) & (distance <= 3.0 * equivalent)
        rho = distance[ahead] / equivalent
        sneddon = (2 * pressure / math.pi) * (1 / np.sqrt(rho**2 - 1) - np.arcsin(1 / rho))
        error = np.max(np.abs(stress[ahead] - sneddon) / sneddon)
        assert error < 2.5 * mesh.element_size / equivalent
        results.append(error)
    assert results[1] < results[0]


@pytest.mark.parametrize("even", [False, True])
def test_embedded_toeplitz_product_is_the_cropped_product_bit_for_bit(even):
    """``embedded_product`` (values already in the zero-padded FFT array, used by the fluid
    model's grid convolution) runs the same FFTs as ``__call__``: equal bit for bit (tolerance
    0: a pure rearrangement of copies), and it refuses an array of the wrong shape."""
    from toughcal.elasticity.toeplitz import ToeplitzConvolver

    rng = np.random.default_rng(7)
    half = rng.standard_normal((9, 7))
    table = np.zeros((17, 13))
    table[8:, 6:] = half  # an even table: T(-di, dj) = T(di, dj) = T(di, -dj)
    table[:8, 6:] = half[:0:-1]
    table[:, :6] = table[:, 12:6:-1]
    convolver = ToeplitzConvolver(table, even=even)
    box = (6, 5)
    values = rng.standard_normal(box)
    embedded = np.zeros(convolver.embedded_shape(box))
    embedded[: box[0], : box[1]] = values
    product = convolver.embedded_product(embedded, box)[: box[0], : box[1]]
    np.testing.assert_array_equal(product, convolver(values))
    with pytest.raises(ValueError, match="shape"):
        convolver.embedded_product(np.zeros((3, 3)), box)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_direct_transforms_are_scipy_fft_bit_for_bit(dtype, monkeypatch):
    """The grid products call pocketfft's compiled layer below scipy.fft's dispatch
    (``toeplitz.DIRECT_TRANSFORMS``): its transforms must be scipy.fft.rfft2/irfft2 bit for bit
    (tolerance 0: the same C++ code, only the Python argument handling skipped), at the odd
    and even, prime and composite shapes of padded boxes and in both precisions; a product
    with the public functions alone (the fallback) must equal the direct one bit for bit."""
    import scipy.fft

    from toughcal.elasticity import toeplitz

    assert toeplitz.DIRECT_TRANSFORMS  # the SciPy of the test environment has the layer
    rng = np.random.default_rng(11)
    for shape in [(25, 25), (45, 36), (81, 100), (97, 13), (144, 144)]:
        values = rng.standard_normal(shape).astype(dtype)
        spectrum = toeplitz.real_transform(values)
        expected = scipy.fft.rfft2(values)
        assert spectrum.dtype == expected.dtype
        np.testing.assert_array_equal(spectrum, expected)
        back = toeplitz.inverse_real_transform(spectrum, shape)
        assert back.dtype == values.dtype
        np.testing.assert_array_equal(back, scipy.fft.irfft2(expected, s=shape))
    half = rng.standard_normal((30, 26))
    table = np.concatenate((half[:0:-1], half))
    table = np.concatenate((table[:, :0:-1], table), axis=1)  # even, (59, 51)
    values = rng.standard_normal((20, 17))
    for even in (False, True):
        direct = toeplitz.ToeplitzConvolver(table, even=even, dtype=dtype)(values)
        monkeypatch.setattr(toeplitz, "DIRECT_TRANSFORMS", False)
        public = toeplitz.ToeplitzConvolver(table, even=even, dtype=dtype)(values)
        monkeypatch.setattr(toeplitz, "DIRECT_TRANSFORMS", True)
        np.testing.assert_array_equal(direct, public)


def test_a_subset_with_a_repeated_cell_or_a_cell_off_the_mesh_is_refused():
    """The restricted solves check their subset (by counting since the repeat check stopped
    sorting): a repeated cell or one outside [0, n_cells) gets an InputError naming
    ``subset`` and what is accepted; a valid subset in any order is solved."""
    operator = make_operator(square_grid(1.0, 9.0), YOUNGS_PLANE_STRAIN, kind="fft")
    with pytest.raises(InputError, match=r"subset.*each cell may appear once"):
        operator.solve(np.array([40, 41, 40]), np.ones(3))
    with pytest.raises(InputError, match=r"subset.*\[0, 81\)"):
        operator.solve(np.array([40, 81]), np.ones(2))
    openings = operator.solve(np.array([41, 40, 31]), np.ones(3))
    assert openings.shape == (3,) and np.all(openings > 0)
