"""Static penny crack under uniform pressure (Sneddon; docs/physics.md section 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from toughcal.reference.axisymmetric import ring_kernel
from toughcal.reference.penny import (
    penny_net_pressure_for_toughness,
    penny_normal_stress_ahead,
    penny_opening,
    penny_stress_intensity,
    penny_volume,
)
from toughcal.validation import InputError

RADIUS, PRESSURE, MODULUS = 12.0, 2.5e6, 2.2e10


def test_volume_is_the_integral_of_the_opening():
    # V = Int 2 pi r w dr by adaptive quadrature (1e-10: quad's own accuracy).
    value = integrate.quad(
        lambda r: 2 * math.pi * r * float(penny_opening(r, RADIUS, PRESSURE, MODULUS)),
        0.0,
        RADIUS,
        epsabs=0,
        epsrel=1e-12,
    )[0]
    assert float(penny_volume(RADIUS, PRESSURE, MODULUS)) == pytest.approx(value, rel=1e-10)


def test_opening_near_front_gives_the_stress_intensity():
    # Near the front w = (K'/E') s^(1/2) (1 + O(s/R)) with K' = (32/pi)^(1/2) K_I: the relative
    # deviation must fall linearly in s/R (fitted slope 1 +- 0.01) and be < 1e-5 at s/R = 1e-5.
    k_i = float(penny_stress_intensity(RADIUS, PRESSURE))
    k_prime = math.sqrt(32 / math.pi) * k_i
    s = RADIUS * np.array([1e-3, 1e-4, 1e-5])
    opening = penny_opening(RADIUS - s, RADIUS, PRESSURE, MODULUS)
    deviation = np.abs(opening / (k_prime / MODULUS * np.sqrt(s)) - 1)
    assert deviation[-1] < 1e-5
    assert np.polyfit(np.log(s), np.log(deviation), 1)[0] == pytest.approx(1.0, abs=0.01)
    assert float(penny_opening(RADIUS * 1.5, RADIUS, PRESSURE, MODULUS)) == 0.0


def test_stress_ahead_near_tip_expansion():
    # sigma = K_I/(2 pi s)^(1/2) - p + O(s^(1/2)): the remainder falls as s^(1/2)
    # (fitted slope 0.5 +- 0.01 over s/R = 1e-3..1e-6).
    k_i = float(penny_stress_intensity(RADIUS, PRESSURE))
    s = RADIUS * np.array([1e-3, 1e-4, 1e-5, 1e-6])
    stress = penny_normal_stress_ahead(RADIUS + s, RADIUS, PRESSURE)
    remainder = np.abs(stress - (k_i / np.sqrt(2 * math.pi * s) - PRESSURE))
    assert np.polyfit(np.log(s), np.log(remainder), 1)[0] == pytest.approx(0.5, abs=0.01)


def test_stress_ahead_far_field():
    # sigma -> (2p/(3 pi)) (R/r)^3 (1 + O((R/r)^2)): at r = 1000 R to 1e-5.
    r = 1000 * RADIUS
    stress = float(penny_normal_stress_ahead(r, RADIUS, PRESSURE))
    assert stress == pytest.approx(2 * PRESSURE / (3 * math.pi) * (RADIUS / r) ** 3, rel=1e-5)


def test_stress_ahead_from_the_opening_by_the_ring_kernel():
    # Independent route: the pressure integral p = -(E'/(2 pi R)) Int M w' ds is the traction
    # that holds the opening, so the induced (tension-positive) stress is its negative,
    # +(E'/(2 pi R)) Int M w' ds; at rho > 1 the kernel is smooth and adaptive quadrature of
    # the elliptic opening must match Sneddon's closed form to quad's accuracy (1e-9).
    w0 = 8 * PRESSURE * RADIUS / (math.pi * MODULUS)
    for rho in (1.2, 1.5, 2.0, 3.0):

        def integrand(s, rho=rho):
            slope = -w0 * s / math.sqrt(1 - s * s)  # dw/ds for w = w0 (1 - s^2)^(1/2)
            return float(ring_kernel(rho, s, s - rho)) * slope

        integral = integrate.quad(integrand, 0.0, 1.0, epsabs=0, epsrel=1e-12, limit=200)[0]
        induced = MODULUS / (2 * math.pi * RADIUS) * integral
        expected = float(penny_normal_stress_ahead(rho * RADIUS, RADIUS, PRESSURE))
        assert induced == pytest.approx(expected, rel=1e-9)


def test_pressure_for_toughness_inverts_the_stress_intensity():
    k_ic = 0.94e6
    pressure = penny_net_pressure_for_toughness(np.array([1.0, 10.0, 100.0]), k_ic)
    np.testing.assert_allclose(
        penny_stress_intensity(np.array([1.0, 10.0, 100.0]), pressure), k_ic, rtol=1e-14
    )


def test_broadcasting_shapes():
    r = np.linspace(0, RADIUS, 7)[:, None]
    p = np.array([1e6, 2e6])[None, :]
    assert penny_opening(r, RADIUS, p, MODULUS).shape == (7, 2)


@pytest.mark.parametrize(
    ("call", "parameter"),
    [
        (lambda: penny_opening(1.0, 0.0, 1.0, 1.0), "radius"),
        (lambda: penny_opening(-1.0, 1.0, 1.0, 1.0), "radial_distance"),
        (lambda: penny_opening(1.0, 1.0, float("nan"), 1.0), "net_pressure"),
        (lambda: penny_volume(1.0, 1.0, -1.0), "plane_strain_modulus"),
        (lambda: penny_normal_stress_ahead(1.0, 1.0, 1.0), "radial_distance"),
        (lambda: penny_normal_stress_ahead(0.5, 1.0, 1.0), "radial_distance"),
        (lambda: penny_net_pressure_for_toughness(1.0, 0.0), "toughness"),
        (lambda: penny_stress_intensity(float("inf"), 1.0), "radius"),
    ],
)
def test_bad_input(call, parameter):
    with pytest.raises(InputError) as info:
        call()
    assert info.value.parameter == parameter
