"""Static penny-shaped crack of radius R under a uniform net pressure p (Sneddon 1946).

docs/physics.md section 3. Pure array functions (numpy broadcasting); SI units. ``net_pressure`` is
the fluid pressure minus the confining stress (positive opens the crack); the induced stress is
tension-positive and excludes the far-field stress (add ``-sigma0`` for the total).

* opening ``w = (8 p R/(pi E')) (1 - (r/R)^2)^(1/2)`` for r <= R (0 outside),
* volume ``V = 16 p R^3/(3 E')``,
* stress intensity ``K_I = 2 p (R/pi)^(1/2)``,
* normal stress in the crack plane ahead of the front (r > R)
  ``sigma_zz = (2 p/pi) [R/(r^2 - R^2)^(1/2) - arcsin(R/r)]``, which near the tip is
  ``K_I/(2 pi s)^(1/2) - p + O(s^(1/2))`` (s = r - R) and far away ``(2 p/(3 pi)) (R/r)^3``.
"""

from __future__ import annotations

import numpy as np

from toughcal.validation import InputError

__all__ = [
    "penny_opening",
    "penny_volume",
    "penny_stress_intensity",
    "penny_normal_stress_ahead",
    "penny_net_pressure_for_toughness",
]


def _array(parameter: str, value, *, positive: bool = False, nonnegative: bool = False):
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(parameter, value, "must be a number or an array of numbers") from None
    if not np.all(np.isfinite(array)):
        raise InputError(parameter, value, "must be finite")
    if positive and np.any(array <= 0.0):
        raise InputError(parameter, value, "must be > 0")
    if nonnegative and np.any(array < 0.0):
        raise InputError(parameter, value, "must be >= 0")
    return array


def penny_opening(radial_distance, radius, net_pressure, plane_strain_modulus) -> np.ndarray:
    """Opening w(r) (m) at ``radial_distance`` r >= 0 (m); 0 beyond the front r > R.

    radius R > 0 (m), net_pressure p (Pa, any sign), plane_strain_modulus E' > 0 (Pa); all
    broadcast together.
    """
    r = _array("radial_distance", radial_distance, nonnegative=True)
    big_r = _array("radius", radius, positive=True)
    p = _array("net_pressure", net_pressure)
    modulus = _array("plane_strain_modulus", plane_strain_modulus, positive=True)
    rho = r / big_r
    inside = np.clip(1.0 - rho, 0.0, None) * (1.0 + rho)
    return 8.0 * p * big_r / (np.pi * modulus) * np.sqrt(inside)


def penny_volume(radius, net_pressure, plane_strain_modulus) -> np.ndarray:
    """Crack volume ``V = 16 p R^3/(3 E')`` (m^3)."""
    big_r = _array("radius", radius, positive=True)
    p = _array("net_pressure", net_pressure)
    modulus = _array("plane_strain_modulus", plane_strain_modulus, positive=True)
    return 16.0 * p * big_r**3 / (3.0 * modulus)


def penny_stress_intensity(radius, net_pressure) -> np.ndarray:
    """Mode I stress intensity factor ``K_I = 2 p (R/pi)^(1/2)`` (Pa m^1/2)."""
    big_r = _array("radius", radius, positive=True)
    p = _array("net_pressure", net_pressure)
    return 2.0 * p * np.sqrt(big_r / np.pi)


def penny_normal_stress_ahead(radial_distance, radius, net_pressure) -> np.ndarray:
    """Induced normal stress sigma_zz (Pa, tension positive) in the crack plane at r > R.

    ``(2 p/pi) [R/(r^2 - R^2)^(1/2) - arcsin(R/r)]``; r must exceed R strictly (the stress is
    singular at the front).
    """
    r = _array("radial_distance", radial_distance, positive=True)
    big_r = _array("radius", radius, positive=True)
    p = _array("net_pressure", net_pressure)
    if np.any(r <= big_r):
        raise InputError(
            "radial_distance", radial_distance, "must be > radius (ahead of the front)"
        )
    ratio = big_r / r
    # R/sqrt(r^2 - R^2) = ratio/sqrt((1 - ratio)(1 + ratio)), accurate near the front.
    return (2.0 * p / np.pi) * (ratio / np.sqrt((1.0 - ratio) * (1.0 + ratio)) - np.arcsin(ratio))


def penny_net_pressure_for_toughness(radius, toughness) -> np.ndarray:
    """Uniform net pressure at which K_I = K_Ic: ``p = K_Ic (pi/R)^(1/2)/2`` (Pa)."""
    big_r = _array("radius", radius, positive=True)
    k_ic = _array("toughness", toughness, positive=True)
    return 0.5 * k_ic * np.sqrt(np.pi / big_r)
