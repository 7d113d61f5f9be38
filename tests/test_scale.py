"""Large-scale growth: single-layer preconditioned grid solves, GridResponse, batched growth."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from toughcal.cli import main
from toughcal.elasticity import make_operator
from toughcal.elasticity.calderon import (
    CalderonGridSolver,
    single_layer_square_factor,
    single_layer_table,
)
from toughcal.growth.grid_response import GridResponse, GridResponseSettings
from toughcal.growth.response import DirectResponse
from toughcal.growth.runner import BATCHED_SOLVE_TOLERANCE, make_response
from toughcal.growth.toughness import (
    ToughnessGrowthSettings,
    _neighbours,
    grow_toughness_dominated,
)
from toughcal.mesh import square_grid, triangle_mesh
from toughcal.validation import InputError

MODULUS = 5e9  # the paper's toughness case
TOUGHNESS = 3e6 / math.sqrt(32 / math.pi)
RATE = 0.01


def _disc(radius_cells: float):
    """Operator of a grid 2.6 R wide and the cells of the disc of radius R (d = 1 m)."""
    mesh = square_grid(1.0, 2.6 * radius_cells)
    operator = make_operator(mesh, MODULUS)
    centres = mesh.centroids
    return operator, np.flatnonzero(np.hypot(centres[:, 0], centres[:, 1]) <= radius_cells)


# -- the single-layer kernel ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "offset", [(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (-3.0, 5.0), (40.0, -7.0), (0.5, 0.2)]
)
def test_single_layer_of_a_square_matches_quadrature(offset):
    """Int over the square of dA/|x| by the corner antiderivative against adaptive quadrature
    (split at the origin when it lies inside: an integrable 1/r point; at offset (0.5, 0.2) it
    lies on an edge, where a corner coordinate is 0).
    Both are accurate to ~1e-13; 1e-10 relative leaves room for the corner cancellation at
    40 d (relative loss ~ (r/d)^2 1e-16)."""
    side = 1.3
    x0, y0 = np.asarray(offset) * side
    value = single_layer_square_factor(np.array([x0, y0]), side)
    half = side / 2

    def integrand(y, x):
        return 1.0 / math.hypot(x, y)

    cuts_x = sorted({x0 - half, x0 + half, *([0.0] if abs(x0) < half else [])})
    cuts_y = sorted({y0 - half, y0 + half, *([0.0] if abs(y0) < half else [])})
    total = 0.0
    for xa, xb in zip(cuts_x[:-1], cuts_x[1:], strict=True):
        for ya, yb in zip(cuts_y[:-1], cuts_y[1:], strict=True):
            total += scipy.integrate.dblquad(integrand, xa, xb, ya, yb, epsabs=0, epsrel=1e-13)[0]
    assert value == pytest.approx(total, rel=1e-10)


def test_single_layer_self_term_and_far_field():
    """Self term 4 d ln(1 + sqrt 2) (closed form); on an axis far away the moment expansion
    d^2/r + d^4/(24 r^3) - 7 d^6/(1920 r^5) (second and fourth moments of the square), whose
    neglected O(d^8/r^7) term is ~1e-12 relative at r = 30 d: 1e-11."""
    side = 2.0
    assert single_layer_square_factor(np.zeros(2), side) == pytest.approx(
        4 * side * math.log(1 + math.sqrt(2)), rel=1e-14
    )
    r = 30 * side
    expected = side**2 / r + side**4 / (24 * r**3) - 7 * side**6 / (1920 * r**5)
    assert single_layer_square_factor(np.array([r, 0.0]), side) == pytest.approx(
        expected, rel=1e-11
    )
    table = single_layer_table((4, 3), side)
    assert table.shape == (7, 5)
    np.testing.assert_array_equal(table, table[::-1, ::-1])


def test_preconditioner_is_the_inverse_symbol_of_the_operator():
    """On a plane wave of wavelength 16 d in a large box, M C w = w up to the discretisation's
    O((k d)^2) symbol error (measured 4.3 %, 1.2 %, 0.26 % at wavelengths 8, 16, 32 d): 3 %,
    while C alone scales it by E' |k|/4 (a factor ~ 5e8 here). Checks the 2/(pi E') scale."""
    operator, _ = _disc(100.0)
    solver = CalderonGridSolver(operator, preconditioner_precision="double")
    nx, ny = operator.grid.shape
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    wave = np.cos(2 * math.pi * i / 16.0) * np.exp(
        -(((i - nx / 2) ** 2 + (j - ny / 2) ** 2) / (0.2 * nx) ** 2)
    )
    traction = solver._traction(wave)
    back = solver._single_layer(traction)
    centre = (slice(nx // 2 - 8, nx // 2 + 8), slice(ny // 2 - 8, ny // 2 + 8))
    ratio = np.linalg.norm(back[centre]) / np.linalg.norm(wave[centre])
    assert ratio == pytest.approx(1.0, abs=0.03)


# -- preconditioned solves ----------------------------------------------------------------------
def test_preconditioned_solve_agrees_with_the_direct_solve():
    """Disc of R = 20 d (1 257 cells): CG to a relative residual of 1e-12 against a dense LU
    solve. The opening error is at most cond(C_SS) (~ 2 R/d) times the residual: 1e-10."""
    operator, subset = _disc(20.0)
    reference = np.linalg.solve(operator.block(subset, subset), np.ones(subset.size))
    for precision in ("single", "double"):
        solver = CalderonGridSolver(operator, preconditioner_precision=precision)
        solution = solver.solve(subset, np.ones(subset.size), tolerance=1e-12)
        error = np.abs(solution.openings - reference).max() / reference.max()
        assert error < 1e-10
        # The returned box tractions are C w: 1 on the disc, the induced tractions outside.
        full = np.zeros(operator.n_cells)
        full[subset] = solution.openings
        product = operator.matvec(full)
        box_cells = np.setdiff1d(_neighbours(operator.mesh, subset), subset)
        np.testing.assert_allclose(
            solution.tractions_at(operator.grid, box_cells),
            product[box_cells],
            rtol=0,
            atol=1e-12 * np.abs(product).max(),
        )


def test_iteration_counts_stay_bounded_while_jacobi_grows():
    """Cold-start CG to 1e-10 on discs of R = 10, 20, 40 d. Single-layer preconditioning:
    measured 12, 13, 15 iterations (single precision), bounded here by 18 and by a growth of at
    most 4 over the fourfold radius; Jacobi needs 20, 28, 41 (~ (R/d)^(1/2)): its count must at
    least double."""
    counts = {"calderon": [], "jacobi": []}
    for radius in (10.0, 20.0, 40.0):
        operator, subset = _disc(radius)
        for name in counts:
            solver = CalderonGridSolver(operator, preconditioner=name)
            counts[name].append(
                solver.solve(subset, np.ones(subset.size), tolerance=1e-10).iterations
            )
    assert max(counts["calderon"]) <= 18
    assert counts["calderon"][-1] - counts["calderon"][0] <= 4
    assert counts["jacobi"][-1] >= 2 * counts["jacobi"][0]
    assert counts["jacobi"][-1] >= 2 * counts["calderon"][-1]


def test_solver_refuses_bad_input():
    operator, subset = _disc(5.0)
    with pytest.raises(InputError, match="preconditioner"):
        CalderonGridSolver(operator, preconditioner="multigrid")
    with pytest.raises(InputError, match="operator"):
        CalderonGridSolver(make_operator(triangle_mesh(1.0, 12.0), MODULUS))
    solver = CalderonGridSolver(operator)
    with pytest.raises(InputError, match="tractions"):
        solver.solve(subset, np.ones(subset.size + 1))
    with pytest.raises(InputError, match="output_margin"):
        solver.solve(subset, np.ones(subset.size), margin=2, output_margin=1)


# -- growth -------------------------------------------------------------------------------------
def _grow(radius_cells, response_factory, batch=0.0):
    mesh = square_grid(1.0, 2.5 * radius_cells)
    operator = make_operator(mesh, MODULUS)
    response = response_factory(operator)
    history = grow_toughness_dominated(
        mesh,
        response,
        np.full(mesh.n_cells, TOUGHNESS),
        ToughnessGrowthSettings(
            injection_rate=RATE, final_radius=float(radius_cells), batch_tolerance=batch
        ),
    )
    return history, response


@pytest.fixture(scope="module")
def exact_run():
    return _grow(24, DirectResponse)[0]


def test_grid_response_reproduces_exact_growth(exact_run):
    """Exact mode (every event solved to 1e-12, no local updates): the same break sequence as
    the incremental direct factorisation, critical volumes within 1e-9 relative."""
    history, response = _grow(24, GridResponse)
    np.testing.assert_array_equal(history.break_event, exact_run.break_event)
    np.testing.assert_allclose(history.event_volume, exact_run.event_volume, rtol=1e-9)
    assert len(response.iterations) == history.n_events + 1
    assert response.local_update_count == 0


def _window_differences(history, exact, windows=((10, 15), (15, 20), (20, 24))):
    """Mean over log-spaced times in each window of R/d of R_eq(t) / R_eq,exact(t) - 1."""
    radius = exact.event_equivalent_radius()
    rows = []
    for low, high in windows:
        start = exact.event_time[np.searchsorted(radius, low)]
        stop = exact.event_time[min(np.searchsorted(radius, high), exact.n_events)]
        times = np.geomspace(start, min(stop, history.final_time), 1000)
        rows.append(float(np.mean(history.radius_at(times) / exact.radius_at(times) - 1.0)))
    return np.array(rows)


@pytest.mark.parametrize("budget", [None, 0.0, 1e-2], ids=["runner", "local", "local-levels"])
def test_batched_growth_stays_within_two_per_mille_of_exact(exact_run, budget):
    """Batched growth (batch window 1e-3, solves to 1e-6) against exact growth on the same grid:
    as the runner assembles it (here global solves only: local updates start at 4 000 broken
    cells), with local cascade updates from the first event (a global solve before every
    level), and with levels decided on local updates too (budget 1e-2). The time-averaged R_eq
    in every window of R/d within 0.2 % (the acceptance bound; measured 0.004 %, 0.003 % and
    0.10 % here, the last with local updates from the first event, which the runner does not
    do; <= 0.05 % up to R = 80 d), with fewer global solves than events for local updates."""
    if budget is None:

        def factory(operator):
            return make_response(operator, "iterative", 2000, 1e-3)
    else:

        def factory(operator):
            return GridResponse(
                operator,
                tolerance=BATCHED_SOLVE_TOLERANCE,
                settings=GridResponseSettings(
                    local_updates=True, local_threshold=0, level_budget=budget
                ),
            )

    history, response = _grow(24, factory, batch=1e-3)
    assert isinstance(response, GridResponse) and response.local_updates
    differences = _window_differences(history, exact_run)
    assert np.all(np.abs(differences) < 2e-3), differences
    if budget is not None:
        assert response.local_update_count > 0.9 * history.n_events
        assert len(response.iterations) < 0.6 * history.n_events
    assert history.status == "final_radius"
    # The final openings come from a global solve (refined): they carry the volume.
    assert float(history.areas @ history.snapshot_openings[-1]) == pytest.approx(
        history.final_volume, rel=1e-5
    )


def test_batched_direct_growth_also_stays_close(exact_run):
    """The batch window alone (exact direct solves) merges near-simultaneous levels: within
    0.2 % in every window (measured 0 here: 212 events for 216, the merged levels fall between
    the sampled times; 0.06 % at R = 80 d) with no more events than exact growth."""
    history, _ = _grow(24, DirectResponse, batch=1e-3)
    assert np.all(np.abs(_window_differences(history, exact_run)) < 2e-3)
    assert history.n_events <= exact_run.n_events


def test_local_update_approximates_a_global_solve():
    """One local update (patch radius 8, stress box 16) after breaking one front cell of a disc
    of R = 20 d, against the global re-solve: critical pressures of the front and the volume
    within 1e-3 (measured 2.3e-4 and 1.2e-4: the patch truncates the correction's far field; up
    to 3e-3 for the multi-cell cascades of a disc of 60 d, which is why every volume level is
    decided on a global solve); refine() then gives the global solution (as a fresh response).
    """
    operator, disc = _disc(20.0)
    response = GridResponse(
        operator, settings=GridResponseSettings(local_updates=True, local_threshold=0)
    )
    response.add_broken(disc)
    response.unit_openings()
    front = np.setdiff1d(_neighbours(operator.mesh, disc), disc)
    new = front[:1]
    response.add_broken(new)
    assert response.approximate
    broken = np.concatenate((disc, new))
    front = np.setdiff1d(_neighbours(operator.mesh, broken), broken)
    local_pressure = 1.0 / (response.unit_stress(front) + 1.0)
    local_volume = response.unit_openings().sum()
    assert response.refine() and not response.refine()
    exact_pressure = 1.0 / (response.unit_stress(front) + 1.0)
    assert np.max(np.abs(local_pressure / exact_pressure - 1)) < 1e-3
    assert local_volume == pytest.approx(response.unit_openings().sum(), rel=1e-3)
    fresh = GridResponse(operator)
    fresh.add_broken(broken)
    np.testing.assert_allclose(fresh.unit_openings(), response.unit_openings(), rtol=1e-9)


def test_batch_tolerance_is_validated_and_the_exact_default_is_zero():
    assert ToughnessGrowthSettings(injection_rate=RATE, final_radius=1.0).batch_tolerance == 0.0
    with pytest.raises(InputError, match="batch_tolerance"):
        ToughnessGrowthSettings(injection_rate=RATE, final_radius=1.0, batch_tolerance=0.2)
    with pytest.raises(InputError, match="patch_radius"):
        GridResponse(_disc(5.0)[0], settings=GridResponseSettings(patch_radius=0))


def test_grow_cli_runs_batched_and_iterative(capsys):
    code = main(
        [
            "grow",
            "--case",
            "toughness",
            "--element-size",
            "4",
            "--time",
            "300",
            "--json",
            "--response",
            "iterative",
            "--batch-tolerance",
            "1e-3",
        ]
    )
    assert code == 0
    assert (
        main(
            [
                "grow",
                "--case",
                "toughness",
                "--element-size",
                "4",
                "--time",
                "300",
                "--batch-tolerance",
                "0.5",
            ]
        )
        == 2
    )
    assert "batch_tolerance" in capsys.readouterr().err
