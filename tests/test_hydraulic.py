"""Fluid-driven growth by the tensile-strength rule (lubrication flow + displacement discontinuity).

Checks against closed forms and against the other models: the linear-algebra pieces against
dense solves, mass conservation and positivity at every step, every break at its strength, the
viscosity-dominated case converging to the Dontsov (2016) solution, the toughness-dominated case
agreeing with the uniform-pressure model of :mod:`toughcal.growth.toughness` event by event,
leak-off, the pore convention, interrupts, persistence and the CLI. The acceptance runs of the
issue (>= 25 elements across the final radius) are ``slow``.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.spatial import Delaunay

import claims
import toughcal.growth.hydraulic as hydraulic_module
from toughcal.cases import build_case, builtin_case_parameters
from toughcal.cli import main
from toughcal.elasticity import make_operator
from toughcal.elasticity.linalg import right_preconditioned_gmres
from toughcal.growth import _compiled
from toughcal.growth.history import GrowthHistory, HydraulicHistory
from toughcal.growth.hydraulic import face_transmissibility, grow_hydraulic, source_weights
from toughcal.growth.hydraulic_runner import (
    HydraulicRunSpec,
    hydraulic_summary,
    prepare_hydraulic_run,
    reference_initial_state,
    run_hydraulic,
)
from toughcal.growth.hydraulic_settings import (
    MASS_BALANCE_TOLERANCE,
    HydraulicGrowthSettings,
    HydraulicInitialState,
)
from toughcal.growth.hydraulic_solver import NEAR_RADIUS, BrokenSet, NewtonSolver
from toughcal.growth.runner import StrengthSpec, ToughnessRunSpec, run_toughness
from toughcal.growth.toughness import initial_broken_disc
from toughcal.materials import dimensionless_time
from toughcal.mesh import square_grid
from toughcal.mesh.core import Mesh
from toughcal.mesh.factory import MeshSpec, build_mesh
from toughcal.reference.radial import DontsovSolution, KVertex
from toughcal.validation import InputError

BREAK_TOLERANCE = HydraulicGrowthSettings.__dataclass_fields__["break_tolerance"].default
# docs/hydraulic.md section 4: the verification list, its measured figures pinned below at their
# printed digits (issue 17; tests/claims.py) beside the bounds.
CHECKS = claims.table("docs/hydraulic.md", "| check | result |")


def _printed(check: str) -> str:
    """The result cell of the verification list's row ``check``."""
    return CHECKS.row(check)[CHECKS.column("result")]


def _case(name: str, **changes):
    parameters = builtin_case_parameters(name)
    parameters.update(changes)
    return build_case(parameters, name=name)


def _run(case, cells_across: float, **spec):
    """A run with d = (Dontsov radius at the final time) / cells_across."""
    radius = float(DontsovSolution(case).radius(case.time))
    mesh = MeshSpec(element_size=radius / cells_across, domain_size=3.0 * radius)
    return run_hydraulic(case, HydraulicRunSpec(mesh=mesh, **spec))


def _break_excess(history, intercept: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(normalised excess at break, event index) of every cell broken after the initial disc."""
    cells = np.flatnonzero(history.break_event >= 1)
    strength = history.tensile_strength[cells]
    excess = (history.break_effective_stress[cells] - strength) / np.abs(strength - intercept)
    return excess, history.break_event[cells]


@pytest.fixture(scope="module")
def viscous():
    """The paper's viscosity case (tau = 0.12) on a coarse grid: R/d = 8 at t = 1000 s."""
    return _run(_case("viscosity"), 8.0, snapshot_times=(300.0, 600.0))


@pytest.fixture(scope="module")
def toughness_pair():
    """The paper's toughness case on one grid (R_K/d = 10): uniform-pressure and fluid models."""
    case = _case("toughness")
    radius = float(KVertex(case).radius(case.time))
    mesh = MeshSpec(element_size=radius / 10.0, domain_size=2.5 * radius)
    uniform = run_toughness(case, ToughnessRunSpec(mesh=mesh))
    fluid = run_hydraulic(case, HydraulicRunSpec(mesh=mesh))
    return case, uniform, fluid


# ----------------------------------------------------------------------------- linear algebra
def _broken_disc(family: str, radius: float, near_radius: float = NEAR_RADIUS):
    """A BrokenSet of the cells within ``radius`` (m) of the origin on a d = 1 m mesh, added
    in three batches by distance (as growth adds them)."""

    mesh = build_mesh(
        MeshSpec(kind=family, element_size=1.0, domain_size=4 * radius, seed=2), (0, 0)
    )
    broken = BrokenSet(
        mesh, make_operator(mesh, 1e10), face_transmissibility(mesh), near_radius=near_radius
    )
    distance = np.hypot(*mesh.centroids.T)
    order = np.argsort(distance, kind="stable")
    inside = order[: int(np.count_nonzero(distance < radius))]
    for batch in np.array_split(inside, [inside.size // 2, inside.size // 2 + 7]):
        broken.add(batch)
    return mesh, broken


@pytest.mark.parametrize("family", ["square", "triangles"])
def test_the_near_field_is_c_on_the_pairs_within_the_near_radius(family):
    """BrokenSet.near_matrix, grown by three batches, must be C[B, B] on exactly the pairs of
    cells whose centroids are within NEAR_RADIUS d (both orders, and the diagonal) and zero
    elsewhere: a brute-force distance test over all pairs, compared entry for entry (the same
    numbers are gathered, so equality is exact)."""
    mesh, broken = _broken_disc(family, 8.0)
    centroids = mesh.centroids[broken.order]
    distance = np.linalg.norm(centroids[:, None, :] - centroids[None, :, :], axis=2)
    near = distance <= NEAR_RADIUS * mesh.element_size
    expected = np.where(near, broken.matrix, 0.0)
    np.testing.assert_array_equal(broken.near_matrix().toarray(), expected)
    # each pair once: no duplicates summed into an entry
    assert broken.near_rows.size == np.count_nonzero(near)
    if family == "square":  # the 8 neighbours and itself for an inner cell
        assert np.max(np.count_nonzero(near, axis=1)) == 9


def _jacobian(broken, dt_scale: float):
    """(solver, L_k, S, dt, dense J) at the elliptic openings of a disc (the toughness
    regime's shape), with dt chosen so that the median of dt (L_k C)_ii / A_i is dt_scale."""
    settings = HydraulicGrowthSettings(injection_rate=0.01, scaled_viscosity=0.1, final_time=1.0)
    solver = NewtonSolver(broken, settings, 0)
    radius = math.sqrt(broken.areas.sum() / math.pi)
    r = np.hypot(*broken.mesh.centroids[broken.order].T)
    openings = 1e-3 * np.sqrt(np.maximum(1.0 - (r / (radius + 0.5)) ** 2, 0.0))
    pressure, _ = broken.tractions(openings)
    laplacian, sensitivity = solver.sparse_parts(openings, pressure)
    diagonal = (laplacian @ broken.matrix).diagonal()
    dt = dt_scale / float(np.median(np.abs(diagonal) / broken.areas))
    matrix = np.diag(broken.areas) + dt * (laplacian @ broken.matrix + sensitivity.toarray())
    return solver, laplacian, sensitivity, dt, matrix


@pytest.mark.parametrize(("dt_scale", "bound"), [(1e2, 9), (1e4, 13)])
def test_the_near_field_factor_preconditions_the_jacobian(dt_scale, bound):
    """The class docstring's claim behind the fluid model's speed: the sparse LU of the
    near-field Jacobian diag(A) + dt (L_k C_near + S) makes GMRES on the full, dense J converge
    in a few iterations, because L_k (a Laplacian) nearly annihilates the smooth far field of C.
    On a disc of n = 793 grid cells at elliptic openings, random right-hand side, to 1e-6:
    measured 7 and 11 iterations (dt (L_k C)_ii / A_i = 1e2 and 1e4) with the 8 neighbours,
    14 and 23 with the diagonal of C alone (the run's own Jacobians: 6-12 against 15-27).
    Bounds: the measured counts + 2 (an ordering or pivoting change may cost an iteration or
    two; a near field that no longer carries L_k C's local part costs the diagonal's counts),
    and at least 1.5 times fewer than with the diagonal alone. The factor must also solve its
    own matrix to round-off (1e-10 relative: SuperLU, diagonal pivots, condition ~1e4)."""
    _, broken = _broken_disc("square", 16.0)
    _, diagonal_only = _broken_disc("square", 16.0, near_radius=0.5)
    rhs = np.random.default_rng(3).standard_normal(broken.size)
    iterations = {}
    for name, cells in (("near", broken), ("diagonal", diagonal_only)):
        solver, laplacian, sensitivity, dt, matrix = _jacobian(cells, dt_scale)
        factor = solver._build(laplacian, sensitivity, dt)
        own = np.diag(cells.areas) + dt * (laplacian @ cells.near_matrix() + sensitivity).toarray()
        residual = own @ factor.lu.solve(rhs) - rhs
        assert np.linalg.norm(residual) <= 1e-10 * np.linalg.norm(rhs)
        _, iterations[name], converged = right_preconditioned_gmres(
            lambda v, m=matrix: m @ v, factor.lu.solve, rhs, rtol=1e-6, max_iterations=60
        )
        assert converged
    assert iterations["near"] <= bound, iterations
    assert 1.5 * iterations["near"] <= iterations["diagonal"], iterations


def test_right_preconditioned_gmres_reaches_the_true_residual():
    """Right preconditioning minimises the true residual: the returned solution must satisfy
    ||b - A x|| <= rtol ||b|| (1.5 rtol allowed for round-off in the Arnoldi estimate), and an
    exact preconditioner must converge in one iteration."""
    rng = np.random.default_rng(2)
    matrix = rng.standard_normal((300, 300)) / math.sqrt(300) + np.diag(np.linspace(1, 50, 300))
    rhs = rng.standard_normal(300)
    diagonal = np.diag(matrix)
    solution, iterations, converged = right_preconditioned_gmres(
        lambda v: matrix @ v, lambda v: v / diagonal, rhs, rtol=1e-10, max_iterations=200
    )
    assert converged and 1 < iterations < 200
    assert np.linalg.norm(rhs - matrix @ solution) <= 1.5e-10 * np.linalg.norm(rhs)
    _, iterations, converged = right_preconditioned_gmres(
        lambda v: matrix @ v,
        lambda v: np.linalg.solve(matrix, v),
        rhs,
        rtol=1e-10,
        max_iterations=5,
    )
    assert converged and iterations == 1


# ----------------------------------------------------------------------------- invariants
def test_mass_balance_holds_at_every_step(viscous):
    """Injected = stored (+ leaked) at every step. The issue's bound is 1e-6; the scheme is
    conservative face by face and each step's defect is removed exactly, so what remains is
    the round-off of sums over a few hundred cells: 1e-12 is asserted."""
    errors = np.abs(viscous.mass_balance_error())
    assert errors.size == viscous.n_steps + 1 > 50
    assert np.max(errors) <= 1e-12 <= MASS_BALANCE_TOLERANCE
    np.testing.assert_allclose(viscous.step_injected_volume, 0.01 * viscous.step_time, rtol=1e-15)


def test_openings_stay_nonnegative_and_the_viscous_tip_is_under_suction(viscous):
    """Openings >= 0 (to round-off, 1e-9 of the largest) in every snapshot, while the net
    pressure near a viscous tip is negative (the fluid is drawn into the newly broken cells)."""
    assert viscous.snapshot_times.tolist()[:2] == [300.0, 600.0]
    for openings, pressures in zip(
        viscous.snapshot_openings, viscous.snapshot_net_pressures, strict=True
    ):
        broken = openings != 0.0
        assert np.min(openings) >= -1e-9 * np.max(openings)
        assert np.min(pressures[broken]) < 0.0 < np.max(pressures[broken])
    assert np.all(viscous.step_source_opening > 0.0)


def test_every_located_break_is_within_the_tolerance_of_its_strength(viscous, toughness_pair):
    """Breaks are located to ``break_tolerance`` (1e-3 of the tension to induce): every cell
    that broke after the initial state did so within it. The only exception allowed is the
    initial state itself, where the reference solution's stresses may already exceed a = 1's
    strength (those cells break at once, above it, never below)."""
    _, _, tough = toughness_pair
    for history in (viscous, tough):
        excess, event = _break_excess(history)
        later = history.event_time[event] > history.initial_time
        assert np.all(excess >= -BREAK_TOLERANCE * (1 + 1e-6))
        assert np.all(excess[later] <= BREAK_TOLERANCE * (1 + 1e-6))
        assert np.count_nonzero(later) > 100


def test_symmetric_ties_break_together(viscous):
    """Injection at a cell centre of a square grid: the broken set after every event is
    invariant under the square's eight symmetries (ties within 1e-6 break together)."""
    centroids = viscous.centroids / viscous.element_size
    index = {tuple(np.round(c).astype(int)): n for n, c in enumerate(centroids)}
    for event in range(viscous.n_events + 1):
        broken = np.flatnonzero(viscous.broken_mask(event))
        points = np.round(centroids[broken]).astype(int)
        for image in (points[:, ::-1], points * [-1, 1], points * [1, -1], -points[:, ::-1]):
            mapped = [index[tuple(p)] for p in image]
            assert np.all(viscous.broken_mask(event)[mapped])


def test_runs_are_bit_identical():
    """No timing enters the solver's choices: the same run twice gives the same bits."""
    case = _case("viscosity")
    first, second = _run(case, 6.0), _run(case, 6.0)
    np.testing.assert_array_equal(first.break_event, second.break_event)
    np.testing.assert_array_equal(first.step_time, second.step_time)
    np.testing.assert_array_equal(first.snapshot_openings, second.snapshot_openings)


# ----------------------------------------------------------------------------- initial state
def test_initial_state_is_the_reference_at_three_elements():
    """docs/physics.md section 4: the 29 cells within 3 d, at the time the Dontsov radius is 3 d
    (to 1e-12), holding the reference's stored volume Q0 t0 exactly; the cell averages of the
    profile need a rescaling of a few % (the cells' staircase against the disc), and the source
    cell's opening is then within 1 % of the reference's w(0) (its average over one cell of
    the flat centre)."""
    case = _case("viscosity")
    reference = DontsovSolution(case)
    mesh = square_grid(6.0, 90.0)
    state = reference_initial_state(mesh, reference, 0.01, (0.0, 0.0), 18.0)
    assert float(reference.radius(state.time)) == pytest.approx(18.0, rel=1e-12)
    np.testing.assert_array_equal(state.cells, initial_broken_disc(mesh, (0.0, 0.0), 18.0))
    assert state.cells.size == 29
    assert float(mesh.areas[state.cells] @ state.openings) == pytest.approx(
        0.01 * state.time, rel=1e-12
    )
    assert 0.95 < state.opening_scale < 1.05
    assert np.all(state.openings >= 0.0)
    source = state.cells[np.argmin(np.hypot(*mesh.centroids[state.cells].T))]
    source_opening = state.openings[np.flatnonzero(state.cells == source)[0]]
    assert source_opening == pytest.approx(
        float(reference.opening_at_injection(state.time)), rel=0.01
    )


# ----------------------------------------------------------------------------- physics
def test_viscosity_dominated_growth_converges_to_dontsov():
    """Viscosity case (tau = 0.12) at R/d = 8, 11 and 15 (a = 1). The time-averaged errors
    over the second half of the run (smoother than the final staircase value) of R_eq and of
    the opening at the injection point against Dontsov (2016) must fall monotonically; the fit
    e = a + b (d/R)^p through the three radius errors must show a positive order p in [0.5, 3]
    (the first-order piecewise-constant elements and the tip's two-point fluxes) and a limit
    within 3 % (the issue's tolerance; Dontsov itself is good to ~1 %). The opening error must
    stay within the issue's 5 % at every size (measured: -2.5, -2.2, -1.8 %)."""
    from scipy.optimize import brentq

    case = _case("viscosity")
    reference = DontsovSolution(case)
    sizes = np.array([8.0, 11.0, 15.0])
    radius_errors, opening_errors = [], []
    for cells in sizes:
        history = _run(case, cells)
        time = history.step_time
        step = np.diff(time)
        later = time[1:] >= 0.5 * case.time
        middle = 0.5 * (time[1:] + time[:-1])
        radius = history.step_equivalent_radius[:-1] / reference.radius(middle) - 1.0
        opening = history.step_source_opening[1:] / reference.opening_at_injection(time[1:]) - 1
        radius_errors.append(np.sum((radius * step)[later]) / np.sum(step[later]))
        opening_errors.append(np.sum((opening * step)[later]) / np.sum(step[later]))
    radius_errors, opening_errors = np.array(radius_errors), np.array(opening_errors)
    assert np.all(np.diff(np.abs(radius_errors)) < 0)
    assert np.all(np.diff(np.abs(opening_errors)) < 0)
    assert np.all(np.abs(opening_errors) < 0.05)
    h = 1.0 / sizes

    def mismatch(order):
        slope = (radius_errors[0] - radius_errors[1]) / (h[0] ** order - h[1] ** order)
        return radius_errors[1] + slope * (h[2] ** order - h[1] ** order) - radius_errors[2]

    order = brentq(mismatch, 0.3, 4.0)
    slope = (radius_errors[0] - radius_errors[1]) / (h[0] ** order - h[1] ** order)
    limit = radius_errors[2] - slope * h[2] ** order
    # docs/hydraulic.md prints the errors, the order and the limit at these digits.
    radius_cell = ", ".join(f"{100.0 * e:+.1f}" for e in radius_errors)
    opening_cell = ", ".join(f"{100.0 * e:+.1f}" for e in opening_errors)
    assert (
        f"R: {radius_cell} %; w(0): {opening_cell} %; fitted order ~{order:.1f}, "
        f"limit ~ {100.0 * limit:+.0f} %"
    ) == _printed("viscosity case, R/d = 8, 11, 15 (a = 1), time-averaged errors vs Dontsov")
    assert 0.5 <= order <= 3.0
    assert abs(limit) < 0.03


def test_toughness_regime_agrees_with_the_uniform_pressure_model(toughness_pair):
    """The paper's toughness case (tau = 1.8e6), same mesh and strength (a = 1): the fluid
    model must break the same cells in the same order as the uniform-pressure model (every
    event's broken count in common, same final R_eq) and at nearly the same times: the fluid
    lags by the time a just-broken tip cell takes to fill through its w^3 faces (about 1 s
    here, against event intervals of 5-50 s), so event times may be later by up to 2 %, and
    earlier only within the break tolerance (1e-3; sigma_eff ~ t at fixed broken set). The
    source pressure exceeds the uniform pressure by the viscous drop from the source (< 2 %)."""
    _, uniform, fluid = toughness_pair
    np.testing.assert_array_equal(fluid.event_broken_count[1:], uniform.event_broken_count[1:])
    np.testing.assert_array_equal(fluid.break_event >= 0, uniform.break_event >= 0)
    delay = fluid.event_time[1:] / uniform.event_time[1:] - 1.0
    # docs/hydraulic.md prints the events, the mean and largest delay and the pressure excess.
    printed = _printed(
        "toughness case vs the uniform-pressure model, same mesh and strength (R_K/d = 10)"
    )
    excess = fluid.final_net_pressure / uniform.final_net_pressure - 1.0
    for shown in (
        f"same {delay.size} events",
        f"later by {100.0 * np.mean(delay):.1f} % on average (max {100.0 * np.max(delay):.1f} %)",
        f"source pressure {100.0 * excess:.1f} % above",
    ):
        assert shown in printed, (shown, printed)
    assert np.all(delay >= -BREAK_TOLERANCE) and np.all(delay <= 0.02)
    assert fluid.final_equivalent_radius == uniform.final_equivalent_radius
    assert 0.0 < fluid.final_net_pressure / uniform.final_net_pressure - 1.0 < 0.02


def test_the_lag_behind_the_uniform_model_scales_with_the_viscosity(toughness_pair):
    """With mu' 100 times smaller (tau = 1.8e11) the fill delay shrinks ~100-fold: event times
    then agree with the uniform-pressure model to the break tolerance (1e-3) and the mean lag
    is at least 30 times smaller; the source pressure is within 0.1 % of the uniform one."""
    case, uniform, fluid = toughness_pair
    thin = _case("toughness", scaled_viscosity=1e-4)
    assert dimensionless_time(thin) > 1e11
    radius = float(KVertex(case).radius(case.time))
    mesh = MeshSpec(element_size=radius / 10.0, domain_size=2.5 * radius)
    faster = run_hydraulic(thin, HydraulicRunSpec(mesh=mesh))
    np.testing.assert_array_equal(faster.event_broken_count[1:], uniform.event_broken_count[1:])
    lag = faster.event_time[1:] / uniform.event_time[1:] - 1.0
    # docs/hydraulic.md prints the largest lag and the pressure, and the bound on the mean lag
    # asserted below. The thin fluid's mean lag sits at the noise level of the break location
    # (either sign, 1/240 to 1/730 of the viscous one as the last bits of the solver changed),
    # so its ratio to the viscous lag is not a figure to print.
    viscous = np.mean(fluid.event_time[1:] / uniform.event_time[1:] - 1.0)
    pressure = abs(faster.final_net_pressure / uniform.final_net_pressure - 1.0)
    assert (
        f"event times within {np.max(np.abs(lag)):.1e} (the break tolerance), mean lag under "
        f"1/30 of the viscous one (at the break location's noise level); "
        f"pressure within {100.0 * pressure:.2f} %"
    ).replace("e-0", "e-") == _printed("the same with mu' / 100 (tau = 1.8e11)")
    assert np.max(np.abs(lag)) <= BREAK_TOLERANCE
    assert abs(np.mean(lag)) * 30 < viscous, (np.mean(lag), viscous)
    assert faster.final_net_pressure == pytest.approx(uniform.final_net_pressure, rel=1e-3)
    assert np.max(np.abs(faster.mass_balance_error())) <= 1e-10


def test_very_viscous_growth_runs_at_tau_one_thousandth():
    """tau = 1e-3 (mu' raised 6.8 times): the run completes with exact mass balance, and on this
    coarse grid (R/d = 6) the radius is within 15 % and the opening at the injection point
    within 5 % of Dontsov (measured +10 % and -2.6 %: the coarse-grid overshoot of the viscous
    case, see the convergence test)."""
    case = _case("viscosity", scaled_viscosity=0.2 * (0.12157 / 1e-3) ** 0.4)
    assert dimensionless_time(case) == pytest.approx(1e-3, rel=1e-3)
    history = _run(case, 6.0)
    summary = hydraulic_summary(history, case)
    assert history.status == "final_time"
    # docs/hydraulic.md prints the two errors at these digits.
    assert (
        f"runs; R {claims.percent(summary['radius_error'], 0)}, w(0) "
        f"{claims.percent(summary['opening_error'], 1)} at R/d = 6"
    ) == _printed("tau = 1e-3 (mu' x 6.8)")
    assert abs(summary["radius_error"]) < 0.15
    assert abs(summary["opening_error"]) < 0.05
    assert np.max(np.abs(history.mass_balance_error())) <= 1e-12


def test_leak_off_keeps_the_ledger_and_dries_the_tip():
    """Carter leak-off (C_L = 1e-4 m/s^1/2, phi ~ 5e3: leak-off dominated). Injected = stored +
    leaked at every step (1e-12: exact up to round-off, dry cells leak exactly what reaches
    them), openings >= 0, and the stored fraction matches Dontsov's efficiency within 25 % on
    this coarse grid (R/d = 6; measured 8.4 % against 7.8 %)."""
    case = _case("viscosity", leak_off=1e-4)
    history = _run(case, 6.0)
    assert history.status == "final_time"
    assert np.max(np.abs(history.mass_balance_error())) <= 1e-12
    assert history.step_leaked_volume[-1] > 0.8 * history.step_injected_volume[-1]
    assert np.min(history.snapshot_openings) >= -1e-9 * np.max(history.snapshot_openings)
    efficiency = history.step_stored_volume[-1] / history.step_injected_volume[-1]
    dontsov = float(DontsovSolution(case).efficiency(case.time))
    # docs/hydraulic.md prints both fractions at these digits.
    assert f"mass exact; stored fraction {100.0 * efficiency:.1f} % vs Dontsov " + (
        f"{100.0 * dontsov:.1f} % at R/d = 6"
    ) == _printed("leak-off, C_L = 1e-4 (phi ~ 5e3)")
    assert efficiency == pytest.approx(float(DontsovSolution(case).efficiency(case.time)), rel=0.25)


def test_pore_convention_breaks_at_the_pore_criterion():
    """Pore convention: the element ahead carries the pore pressure, so its criterion is
    -(sigma0 - p_pore) - t_j >= sigma_t. With sigma_t = K_Ic/sqrt(d) - (sigma0 - p_pore) (the
    negative strength that convention needs) the fracture grows, and every located break has
    the recorded effective stress within the tolerance of that strength; the effective stress
    does not include the fracture pressure (it is below the fracture convention's)."""
    case = _case("toughness")
    radius = float(KVertex(case).radius(case.time))
    spec = HydraulicRunSpec(
        mesh=MeshSpec(element_size=radius / 8.0, domain_size=3.0 * radius),
        ahead_pressure="pore",
    )
    mesh, operator, strength, settings, initial, _ = prepare_hydraulic_run(case, spec)
    difference = case.rock.confining_stress - case.rock.pore_pressure
    history = grow_hydraulic(mesh, operator, strength - difference, settings, initial)
    excess, event = _break_excess(history, intercept=-difference)
    later = history.event_time[event] > history.initial_time
    assert np.count_nonzero(later) > 30
    assert np.all(np.abs(excess[later]) <= BREAK_TOLERANCE * (1 + 1e-6))
    cells = np.flatnonzero(history.break_event >= 1)
    assert np.all(history.break_effective_stress[cells] < 0.0)


# ----------------------------------------------------------------------------- the source
def _delaunay_mesh(seed: int):
    """A jittered Delaunay triangulation like the issue's user mesh (h = 1 m, 20 m square,
    inner vertices moved by up to 0.35 h), triangles turned counter-clockwise."""
    axis = np.linspace(-10.0, 10.0, 21)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    points = np.column_stack((x.ravel(), y.ravel()))
    inner = np.all(np.abs(points) < 10.0 - 1e-9, axis=1)
    rng = np.random.default_rng(seed)
    points[inner] += rng.uniform(-0.35, 0.35, (int(inner.sum()), 2))
    triangles = Delaunay(points).simplices.astype(np.int64)
    a, b, c = (points[triangles[:, k]] for k in range(3))
    u, v = b - a, c - a
    clockwise = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0] < 0.0
    triangles[clockwise] = triangles[clockwise][:, ::-1]
    return Mesh(vertices=points, cells=triangles)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_injection_is_shared_so_that_its_centre_is_the_injection_point(seed):
    """Where the injection point is not the centroid of the cell containing it, the injection
    is shared among the cells within 1.5 d with weights >= 0 that sum to 1 and whose centre of
    mass is the point (a linear condition solved in float64: 1e-12 of d). At a centroid the
    cell takes it all (every built-in family puts a centroid on the injection point, so their
    runs are unchanged bit for bit); at a vertex of four squares each takes a quarter (the
    weights favour near cells equally at equal distances); and only the allowed cells share."""
    square = build_mesh(MeshSpec(element_size=1.0, domain_size=10.0), (0.0, 0.0))
    cells, weights = source_weights(square, (0.0, 0.0))
    assert cells.tolist() == [hydraulic_module.source_cell(square, (0.0, 0.0))]
    assert weights.tolist() == [1.0]
    cells, weights = source_weights(square, (0.5, 0.5))
    assert cells.size == 4
    np.testing.assert_allclose(weights, 0.25, rtol=0, atol=1e-12)
    mesh = _delaunay_mesh(seed)
    for point in ((0.0, 0.0), (0.3, -0.2), (-1.7, 2.2)):
        cells, weights = source_weights(mesh, point)
        assert cells.size >= 3  # off every centroid: shared
        assert np.all(weights > 0.0) and np.all(weights <= 1.0)
        assert abs(weights.sum() - 1.0) <= 1e-12
        centre = weights @ mesh.centroids[cells]
        np.testing.assert_allclose(centre, point, rtol=0, atol=1e-12 * mesh.element_size)
        distance = np.hypot(*(mesh.centroids[cells] - np.asarray(point)).T)
        assert np.all(distance <= hydraulic_module.SOURCE_SHARE_RADIUS * mesh.element_size)
        allowed = np.zeros(mesh.n_cells, dtype=bool)
        allowed[cells[: max(cells.size - 1, 3)]] = True
        allowed[hydraulic_module.source_cell(mesh, point)] = True  # always in the initial set
        shared, _ = source_weights(mesh, point, allowed)
        assert np.all(allowed[shared])


@pytest.mark.parametrize("share", [True, False])
def test_a_source_between_cells_keeps_the_fracture_on_the_injection_point(share, monkeypatch):
    """The toughness case at R/d = 8 on the square grid, injected at a vertex of four cells
    with the initial disc centred there. Shared (a quarter each), the problem is symmetric
    about the injection point and the fracture stays on it: drift below 1e-9 d (measured
    1e-15). Fed into one of the four cells, as before the shares, the fracture centres on that
    cell instead: drift 0.707 d, the distance from the vertex to its centroid (measured 0.707;
    bound 0.5), and the circularity about the injection point is 0.67 against 0.94."""
    if not share:
        monkeypatch.setattr(hydraulic_module, "SOURCE_SHARE_RADIUS", 0.0)
    case = _case("toughness")
    radius = float(KVertex(case).radius(case.time))
    spec = HydraulicRunSpec(mesh=MeshSpec(element_size=radius / 8.0, domain_size=3.0 * radius))
    mesh, operator, strength, settings, _, _ = prepare_hydraulic_run(case, spec)
    d = mesh.element_size
    point = (0.5 * d, 0.5 * d)
    settings = dataclasses.replace(settings, injection_point=point)
    initial = reference_initial_state(
        mesh, DontsovSolution(case), settings.injection_rate, point, 3.0 * d
    )
    history = grow_hydraulic(mesh, operator, strength, settings, initial)
    assert history.final_equivalent_radius > 7.0 * d  # it grew from 3 d
    if share:
        assert history.drift() < 1e-9
        assert history.circularity() > 0.9
    else:
        assert history.drift() > 0.5
        assert history.circularity() < 0.8


# ----------------------------------------------------------------------------- run control
def test_interrupt_keeps_a_consistent_history(tmp_path):
    """A KeyboardInterrupt (here from the progress callback after 40 steps) returns the history
    up to the last accepted step: status interrupted, the records agree with each other, and it
    round-trips through a file."""
    case = _case("viscosity")
    radius = float(DontsovSolution(case).radius(case.time))
    spec = HydraulicRunSpec(mesh=MeshSpec(element_size=radius / 8.0, domain_size=3 * radius))
    mesh, operator, strength, settings, initial, _ = prepare_hydraulic_run(case, spec)
    calls = []

    def progress(fraction, info):
        calls.append(fraction)
        if len(calls) == 40:
            raise KeyboardInterrupt

    history = grow_hydraulic(mesh, operator, strength, settings, initial, progress=progress)
    assert history.status == "interrupted"
    assert history.n_steps == 40
    assert np.count_nonzero(history.break_event >= 0) == history.event_broken_count[-1]
    assert history.step_broken_count[-1] == history.event_broken_count[-1]
    assert np.max(np.abs(history.mass_balance_error())) <= 1e-12
    loaded = HydraulicHistory.load(history.save(tmp_path / "history.npz"))
    assert loaded.status == "interrupted"
    np.testing.assert_array_equal(loaded.step_time, history.step_time)


def test_checkpoint_receives_running_histories():
    case = _case("viscosity")
    radius = float(DontsovSolution(case).radius(case.time))
    spec = HydraulicRunSpec(mesh=MeshSpec(element_size=radius / 6.0, domain_size=3 * radius))
    mesh, operator, strength, settings, initial, _ = prepare_hydraulic_run(case, spec)
    seen = []
    final = grow_hydraulic(
        mesh,
        operator,
        strength,
        settings,
        initial,
        checkpoint=lambda history: seen.append(history),
        checkpoint_interval=0.0,
    )
    assert len(seen) >= final.n_steps - 1 > 10
    assert all(item.status == "running" for item in seen)
    assert seen[-1].step_time[-1] <= final.final_time


def test_history_round_trip_and_reads_as_a_growth_history(viscous, tmp_path):
    path = viscous.save(tmp_path / "history.npz")
    loaded = HydraulicHistory.load(path)
    for name in (
        "break_event",
        "break_effective_stress",
        "step_time",
        "step_source_opening",
        "snapshot_net_pressures",
        "event_time",
    ):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(viscous, name))
    assert loaded.source_cell == viscous.source_cell
    assert loaded.summary()["opening_at_injection"] == viscous.summary()["opening_at_injection"]
    plain = GrowthHistory.load(path)
    assert plain.summary()["equivalent_radius"] == viscous.summary()["equivalent_radius"]
    with np.load(path, allow_pickle=False) as archive:
        assert str(archive["history_kind"]) == "hydraulic"


def test_bad_input_raises_input_errors():
    with pytest.raises(InputError):
        HydraulicGrowthSettings(injection_rate=-1.0, scaled_viscosity=0.1, final_time=10.0)
    with pytest.raises(InputError):
        HydraulicGrowthSettings(injection_rate=0.01, scaled_viscosity=0.1)
    with pytest.raises(InputError):
        HydraulicGrowthSettings(
            injection_rate=0.01, scaled_viscosity=0.1, final_time=10.0, break_tolerance=0.5
        )
    with pytest.raises(InputError):
        HydraulicInitialState(
            cells=[0, 1], openings=[1e-3, -1e-3], time=1.0, exposure_times=[0.0, 0.0]
        )
    mesh = square_grid(1.0, 21.0)
    operator = make_operator(mesh, 1e10)
    settings = HydraulicGrowthSettings(injection_rate=0.01, scaled_viscosity=0.1, final_time=0.5)
    initial = HydraulicInitialState(
        cells=initial_broken_disc(mesh, (0.0, 0.0), 3.0),
        openings=np.full(29, 1e-4),
        time=1.0,
        exposure_times=np.zeros(29),
    )
    with pytest.raises(InputError):  # final time before the initial state
        grow_hydraulic(mesh, operator, np.full(mesh.n_cells, 1e6), settings, initial)


# ----------------------------------------------------------------------------- CLI
def test_cli_grow_fluid_prints_json_and_writes_outputs(tmp_path, capsys):
    output = tmp_path / "run"
    code = main(
        [
            "grow",
            "--fluid",
            "--case",
            "viscosity",
            "--element-size",
            "9",
            "--json",
            "--quiet",
            "--output",
            str(output),
        ]
    )
    assert code == 0
    document = json.loads(capsys.readouterr().out)
    for key in (
        "time",
        "equivalent_radius",
        "reference_radius",
        "k_vertex_radius",
        "radius_error",
        "circularity",
        "net_pressure",
        "broken_elements",
        "element_size",
        "opening_at_injection",
        "net_pressure_at_injection",
        "reference_opening_at_injection",
    ):
        assert key in document
    case = _case("viscosity")
    assert document["reference_radius"] == pytest.approx(float(DontsovSolution(case).radius(1e3)))
    assert document["radius_error"] == pytest.approx(
        document["equivalent_radius"] / document["reference_radius"] - 1.0
    )
    assert document["element_size"] == 9.0
    for name in ("history.npz", "summary.json", "figure.png", "profiles.png"):
        assert (output / name).stat().st_size > 0
    assert HydraulicHistory.load(output / "history.npz").status == "final_time"


def test_cli_grow_fluid_refuses_the_block_model_and_bad_numbers(capsys):
    assert main(["grow", "--fluid", "--case", "viscosity", "--model", "blocks", "--quiet"]) == 2
    assert main(["grow", "--fluid", "--case", "viscosity", "--element-size", "-1", "--quiet"]) == 2
    assert "error" in capsys.readouterr().err


# ----------------------------------------------------------------------------- acceptance (slow)
def _acceptance(name: str, cells: float, **spec):
    case = _case(name)
    history = _run(case, cells, **spec)
    return hydraulic_summary(history, case), history


@pytest.mark.slow
def test_acceptance_viscosity_case_with_a_equal_one():
    """Issue 7: viscosity case at t = 1000 s with a = 1 and 25 elements across the final
    radius: radius within 3 % and opening at the injection point within 5 % of Dontsov.
    Measured: +2.65 % and -1.3 %."""
    summary, history = _acceptance("viscosity", 25.0)
    assert abs(summary["radius_error"]) < 0.03
    assert abs(summary["opening_error"]) < 0.05
    assert summary["max_mass_balance_error"] <= 1e-10


@pytest.mark.slow
def test_acceptance_toughness_case_with_a_equal_one_is_off_as_the_uniform_model():
    """Issue 7: toughness case with a = 1 is off as in the toughness-growth model: on the same
    mesh (25 elements across the Dontsov radius) the fluid model's final R_eq equals the
    uniform-pressure model's within one break level (1 %), and both are more than 3 % short of
    the reference. Measured: -7.0 % for both."""
    case = _case("toughness")
    radius = float(DontsovSolution(case).radius(case.time))
    mesh = MeshSpec(element_size=radius / 25.0, domain_size=3.0 * radius)
    uniform = run_toughness(case, ToughnessRunSpec(mesh=mesh))
    fluid = run_hydraulic(case, HydraulicRunSpec(mesh=mesh))
    summary = hydraulic_summary(fluid, case)
    assert fluid.final_equivalent_radius == pytest.approx(uniform.final_equivalent_radius, rel=0.01)
    assert summary["radius_error"] < -0.03


@pytest.mark.slow
def test_acceptance_transition_case_is_reported():
    """Issue 7: the transition case (tau = 217) is to be reported (docs/hydraulic.md). With
    a = 1 at 25 elements across: measured -3.7 % in radius, +3.3 % in opening. Asserted: the
    run completes with exact mass balance and the radius lies between the toughness case's
    a = 1 deficit (-8 %) and the viscosity case's excess (+3 %)."""
    summary, history = _acceptance("transition", 25.0)
    assert history.status == "final_time"
    assert -0.08 < summary["radius_error"] < 0.03
    assert summary["max_mass_balance_error"] <= 1e-10


@pytest.mark.slow
def test_acceptance_toughness_case_with_the_calibrated_strength():
    """Issue 7: toughness case with the calibrated strength within 2 % of Dontsov (25 elements
    across). Measured: +1.45 % at t = 1000 s (the uniform-pressure model on the same mesh ends
    at the same R_eq; its window means are -0.2 to -0.3 %)."""
    summary, _ = _acceptance("toughness", 25.0, strength=StrengthSpec(rule="calibrated"))
    assert abs(summary["radius_error"]) < 0.02


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="known at this resolution: with the calibrated strength the viscosity case's radius "
    "is +3.25 % at 25 elements across (+3.37 % at 30) against the issue's 3 %; a = 1 gives "
    "+2.65 % and +2.27 %. The excess is the lubrication discretisation at the viscous tip, first "
    "order in d/R; from 36 elements across the bound holds (next test; docs/hydraulic.md 6)",
)
def test_viscosity_case_with_the_calibrated_strength_at_25_elements_across():
    """Viscosity case with the calibrated strength at 25 elements across: the opening passes
    (-1.7 %), the radius does not (+3.25 %): recorded so that a change of the lubrication
    model that fixes it is noticed."""
    summary, _ = _acceptance("viscosity", 25.0, strength=StrengthSpec(rule="calibrated"))
    assert abs(summary["opening_error"]) < 0.05
    assert abs(summary["radius_error"]) < 0.03


@pytest.mark.slow
def test_the_corrected_strength_makes_the_fluid_driven_front_round():
    """Calibrated strength with the per-element geometric correction (the lead's 'corrected'
    family), toughness case, 25 elements across: the radius within 2 % of Dontsov and a round
    front (circularity >= 0.98; the calibrated strength alone leaves the square grid's octagon,
    0.93). Measured: -0.37 %, circularity 0.990 (+0.04 %, 0.998 with the corrected family
    before its refit)."""
    summary, _ = _acceptance("toughness", 25.0, strength=StrengthSpec(rule="corrected"))
    assert abs(summary["radius_error"]) < 0.02
    assert summary["circularity"] >= 0.98


@pytest.mark.slow
@pytest.mark.parametrize("rule", ["uniform", "calibrated"])
def test_acceptance_viscosity_case_at_36_elements_across(rule):
    """Issue 7: viscosity case at t = 1000 s, 36 elements across the Dontsov radius, with a = 1
    and with the calibrated strength alike: radius within 3 % and opening at the injection
    point within 5 % of Dontsov. Measured: a = 1 +2.17 %, -1.08 %; calibrated +2.89 %, -1.44 %
    (+2.81 %, -1.39 % at 40 across). The margin of the calibrated radius is thin: the mean over
    the break levels with R/d in 30-40 is +3.15 % (+3.09 % at 40 across), so this is the
    staircase's value at t = 1000 s on a converging error, not a smooth one below 3 %."""
    summary, _ = _acceptance("viscosity", 36.0, strength=StrengthSpec(rule=rule))
    assert abs(summary["radius_error"]) < 0.03
    assert abs(summary["opening_error"]) < 0.05
    assert summary["max_mass_balance_error"] <= 1e-10


@pytest.mark.acceptance
@pytest.mark.parametrize(
    "kind",
    [
        "perturbed",
        pytest.param(
            "polygons",
            marks=pytest.mark.xfail(
                strict=True,
                raises=AssertionError,
                reason="circularity measured 0.942 < 0.95 on Voronoi polygons without the "
                "centring term (0.965 with it; the radius passes); README known shortfalls",
            ),
        ),
    ],
)
def test_the_correction_is_round_on_distorted_meshes_in_the_fluid_driven_model(kind):
    """Correction issue, in the fluid-driven model (the source anchors the fracture, so it does
    not drift as the uniform-pressure one does): toughness case, 25 elements across the Dontsov
    radius, corrected strength: radius within 1.5 % of the K vertex and circularity about the
    injection point >= 0.95, the issue's bounds. Without the centring term (the fluid model's
    default, issue 18) the Voronoi mesh of this set-up is 0.942 round (with it: perturbed 0.972,
    Voronoi 0.965; one strength per family: 0.696 and 0.640). Triangles need 36 elements
    across (0.985 with the centring term; 0.929 at 25 without), a 28-minute run, not repeated
    here."""
    case = _case("toughness")
    radius = float(DontsovSolution(case).radius(case.time))
    mesh = MeshSpec(kind=kind, element_size=radius / 25.0, domain_size=3.0 * radius)
    history = run_hydraulic(
        case, HydraulicRunSpec(mesh=mesh, strength=StrengthSpec(rule="corrected"))
    )
    k_vertex = float(KVertex(case).radius(history.final_time))
    assert abs(history.final_equivalent_radius / k_vertex - 1.0) < 0.015
    assert history.circularity() >= 0.95


@pytest.mark.parametrize("family", ["square", "triangles"])
def test_broken_set_tractions_follow_the_broken_set_and_the_front(family):
    """C[B, B] w and C[F, B] w of the broken set (the FFT box on grids, the dense product and
    its kept front block elsewhere) equal the operator's own blocks after every growth of B and
    change of F, and so does the Jacobian's product (its float32 copy of C[B, B] on a dense
    operator). Tolerance 1e-12 of the largest traction: FFT round-off on the grid (the dense
    path is exact up to the order of its sums). The kept front block, grown by rows of the
    cells joining the front and columns of the cells breaking, must equal the operator's block
    entry for entry."""

    mesh = build_mesh(MeshSpec(kind=family, element_size=1.0, domain_size=16.0, seed=1), (0, 0))
    operator = make_operator(mesh, 1e10)
    broken = BrokenSet(mesh, operator, face_transmissibility(mesh))
    distance = np.hypot(*mesh.centroids.T)
    order = np.argsort(distance, kind="stable")
    rng = np.random.default_rng(3)
    added = 0
    for count in (7, 19, 40):
        broken.add(order[added:count])
        added = count
        for front in (order[count : count + 9], order[count + 3 : count + 30]):
            broken.set_front(front)
            openings = rng.uniform(0.5, 1.5, broken.size)
            inside, ahead = broken.tractions(openings, front=True)
            expected_inside = operator.block(broken.order, broken.order) @ openings
            expected_ahead = operator.block(front, broken.order) @ openings
            scale = np.max(np.abs(expected_inside))
            np.testing.assert_allclose(inside, expected_inside, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(ahead, expected_ahead, rtol=0, atol=1e-12 * scale)
            if broken.convolution is None:  # the kept rows and appended columns: the same
                # numbers as the whole block (each entry is one kernel evaluation)
                whole = operator.block(front, broken.order)
                np.testing.assert_array_equal(broken._front_block, whole)
            # The Jacobian's products in GMRES: the same FFT product on the grid; the float32
            # copy of C[B, B] with a dense operator, to float32 rounding (6e-8 per entry and
            # per opening, summed over at most 40 terms of either sign: 2e-6 of the largest
            # traction is a bound, a float64 sum is ~1e-15).
            jacobian = broken.jacobian_tractions(openings)
            if broken.convolution is not None:
                np.testing.assert_array_equal(jacobian, inside)
            else:
                assert jacobian.dtype == np.float64
                np.testing.assert_allclose(jacobian, expected_inside, rtol=0, atol=2e-6 * scale)
                assert np.max(np.abs(jacobian - expected_inside)) > 1e-12 * scale  # float32


@pytest.mark.parametrize("family", ["square", "triangles"])
def test_the_compiled_jacobian_blocks_are_the_scipy_blocks_bit_for_bit(family):
    """The numba assembly of the local Jacobian block (toughcal.growth._compiled) does the
    SciPy path's floating-point operations in the same order, so whole runs do not depend on
    whether numba is installed: the local block of a set of stale cells must be equal bit for
    bit."""

    if not _compiled.available():  # pragma: no cover - the "fast" extra is installed by make setup
        pytest.skip("numba is not installed: the SciPy path is the only one")
    mesh = build_mesh(MeshSpec(kind=family, element_size=1.0, domain_size=24.0, seed=2), (0, 0))
    broken = BrokenSet(mesh, make_operator(mesh, 1e10), face_transmissibility(mesh))
    order = np.argsort(np.hypot(*mesh.centroids.T), kind="stable")
    broken.add(order[:150])
    broken.add(order[150:170])  # C[B, B] now a view of a larger store (row stride > n)
    settings = HydraulicGrowthSettings(injection_rate=0.01, scaled_viscosity=0.1, final_time=1.0)
    compiled = NewtonSolver(broken, settings, 0, compiled=True)
    scipy_path = NewtonSolver(broken, settings, 0, compiled=False)
    rng = np.random.default_rng(4)
    openings = rng.uniform(0.0, 1e-3, broken.size)
    pressure = rng.uniform(-1e5, 1e6, broken.size)
    laplacian, sensitivity = compiled.sparse_parts(openings, pressure)
    n, dt = broken.size, 0.37
    # The local block of the stale cells T (an index set), J[T, T] from C[:, T].
    stale = np.sort(rng.choice(n, 40, replace=False))
    columns = broken.columns(stale)
    # On the grid from the rows (C is symmetric to the last bit), on triangles gathered: the
    # same numbers either way.
    assert columns.flags["C_CONTIGUOUS"] or family == "triangles"
    np.testing.assert_array_equal(columns, broken.matrix[:, stale])
    fast = compiled._local_block(laplacian, sensitivity, dt, stale, columns)
    slow = scipy_path._local_block(laplacian, sensitivity, dt, stale, columns)
    np.testing.assert_array_equal(fast, slow)


def test_the_mass_defect_is_removed_when_the_stale_direction_sums_to_zero(tmp_path, capsys):
    """A layered run (toughness contrast, corrected strength) once stopped at t = 17.7 s on the
    ledger ("mass balance violated ... 2.2e-06"): the stale factor's J^-1 1 summed to -0.087 over
    the areas, the defect removal was skipped and 4e-8 m^3 stayed per step. With the uniform
    fallback every step closes: measured 2e-15 (the bound of the ledger check is 1e-6; 1e-12 here
    is far above round-off and far below the 1e-5 the skipped removal reached)."""
    case = tmp_path / "contrast.toml"
    case.write_text(
        "[rock]\nplane_strain_modulus = 20e9\npoisson_ratio = 0.25\ntoughness = 2e6\n"
        "confining_stress = 5e6\n\n[fluid]\nscaled_viscosity = 1e-6\n\n"
        "[[layers]]\nlower = -10.0\nupper = 10.0\ntoughness = 1e6\n"
    )
    arguments = ["grow", "--fluid", "--case", str(case), "--injection-rate", "1e-3"]
    arguments += ["--time", "80", "--element-size", "1", "--domain-size", "100"]
    assert main([*arguments, "--strength", "corrected", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "final_time"
    assert summary["max_mass_balance_error"] < 1e-12
