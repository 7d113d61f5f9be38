"""The discrete near-tip problem: straight front, piecewise-constant elements, plane strain."""

import math

import numpy as np

from toughcal.calibration.near_tip import next_element_factor, plane_strain_strip_influence


def test_strip_self_influence_is_the_closed_form():
    """Self term of a strip of width d: E'/(pi d) (finite part of the hypersingular integral)."""
    matrix = plane_strain_strip_influence(np.array([0.0, 3.0]), 2.0, modulus=7.0)
    assert abs(matrix[0, 0] - 7.0 / (math.pi * 2.0)) < 1e-14  # round-off of two terms


def test_next_element_stress_tends_to_k_over_sqrt_2d_at_first_order():
    """(sigma + p) d^(1/2)/K_I at the next centroid converges to 1/sqrt(2) as d/L -> 0, at first
    order: fit the rate from four sizes; the rate must be 1 within 0.1 and the extrapolated limit
    within 2e-4 of 1/sqrt(2) (the fit's own error at these sizes is ~1e-5)."""
    sizes = np.array([40, 80, 160, 320])
    values = np.array([next_element_factor(int(n)) for n in sizes])
    errors = values - 1 / math.sqrt(2)
    assert np.all(errors > 0)
    rate = -np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    assert abs(rate - 1.0) < 0.1
    # Richardson extrapolation with the first-order rate.
    limit = 2 * values[-1] - values[-2]
    assert abs(limit - 1 / math.sqrt(2)) < 2e-4
