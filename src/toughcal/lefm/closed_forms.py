"""Closed forms the planar solver is verified against (docs/lefm.md section 4).

- Penny crack at K_I = K_Ic under a uniform net pressure (Sneddon; docs/physics.md section 3):
  ``V = 16 p R^3/(3 E')`` and ``K_I = 2 p (R/pi)^(1/2)`` give
  ``R = (3 E' V/(8 pi^(1/2) K_Ic))^(2/5)`` and ``p = K_Ic (pi/R)^(1/2)/2``. (This is the K vertex
  ``R = (3/(2^(1/2) pi))^(2/5) (E' Q0 t/K')^(2/5)`` with Q0 t = V and K' = (32/pi)^(1/2) K_Ic.)
- Ellipse of semi-axes a (along x) >= b under a uniform net pressure (Green and Sneddon 1950;
  Irwin 1962; docs/physics.md section 7), ``k^2 = 1 - b^2/a^2``:
  ``w = (4 p b/(E' E(k))) (1 - x^2/a^2 - y^2/b^2)^(1/2)``, ``V = 8 pi p a b^2/(3 E' E(k))``,
  ``K_I(phi) = p (pi b)^(1/2)/E(k) (sin^2 phi + (b/a)^2 cos^2 phi)^(1/4)``. Under the toughness of
  :class:`~toughcal.lefm.fields.EllipticalToughness` (K_x along x, aspect b/a) the ellipse
  grows self-similarly: K_I(0) = K_x fixes ``p = K_x E(k) (a/(pi b^2))^(1/2)`` and the volume
  then gives ``b = (3 E' V (b/a)^(3/2)/(8 pi^(1/2) K_x))^(2/5)``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ellipe

from toughcal.validation import InputError, check_positive

__all__ = [
    "penny_radius_for_volume",
    "penny_pressure_for_volume",
    "SelfSimilarEllipse",
    "self_similar_ellipse",
    "ellipse_opening",
    "ellipse_stress_intensity",
]


def penny_radius_for_volume(volume, plane_strain_modulus, toughness):
    """R (m) of the penny crack holding ``volume`` (m^3) at K_I = K_Ic (arrays broadcast)."""
    volume = np.asarray(volume, dtype=float)
    return (3.0 * plane_strain_modulus * volume / (8.0 * math.sqrt(math.pi) * toughness)) ** 0.4


def penny_pressure_for_volume(volume, plane_strain_modulus, toughness):
    """Net pressure p = K_Ic (pi/R)^(1/2)/2 (Pa) of that penny crack."""
    radius = penny_radius_for_volume(volume, plane_strain_modulus, toughness)
    return 0.5 * toughness * np.sqrt(math.pi / radius)


class SelfSimilarEllipse:
    """The ellipse of aspect b/a <= 1 grown under :class:`EllipticalToughness` (module
    docstring): ``at(volume) -> (a, b, p)``."""

    def __init__(self, plane_strain_modulus: float, toughness_x: float, aspect: float):
        self.plane_strain_modulus = check_positive("plane_strain_modulus", plane_strain_modulus)
        self.toughness_x = check_positive("toughness_x", toughness_x, "Pa m^1/2")
        self.aspect = check_positive("aspect", aspect)
        if self.aspect > 1.0:
            raise InputError("aspect", aspect, "must be b/a <= 1 (a the semi-axis along x)")
        self.elliptic_e = float(ellipe(1.0 - self.aspect**2))

    def at(self, volume: float) -> tuple[float, float, float]:
        """Semi-axes a, b (m) and net pressure p (Pa) at ``volume`` (m^3)."""
        volume = check_positive("volume", volume, "m^3")
        gamma = self.aspect
        b = (
            3.0
            * self.plane_strain_modulus
            * volume
            * gamma**1.5
            / (8.0 * math.sqrt(math.pi) * self.toughness_x)
        ) ** 0.4
        a = b / gamma
        pressure = self.toughness_x * self.elliptic_e * math.sqrt(a / (math.pi * b * b))
        return a, b, pressure

    def volume(self, b: float) -> float:
        """The volume (m^3) at which the minor semi-axis is ``b`` (m)."""
        gamma = self.aspect
        return (
            8.0
            * math.sqrt(math.pi)
            * self.toughness_x
            * b**2.5
            / (3.0 * self.plane_strain_modulus * gamma**1.5)
        )


def self_similar_ellipse(volume, plane_strain_modulus, toughness_x, aspect):
    """(a, b, p) of :class:`SelfSimilarEllipse` at one volume."""
    return SelfSimilarEllipse(plane_strain_modulus, toughness_x, aspect).at(volume)


def ellipse_opening(x, y, a, b, pressure, plane_strain_modulus):
    """w(x, y) (m) of the ellipse under uniform net pressure (0 outside)."""
    e = float(ellipe(1.0 - (b / a) ** 2))
    inside = np.clip(1.0 - (np.asarray(x) / a) ** 2 - (np.asarray(y) / b) ** 2, 0.0, None)
    return 4.0 * pressure * b / (plane_strain_modulus * e) * np.sqrt(inside)


def ellipse_stress_intensity(phi, a, b, pressure):
    """K_I (Pa m^1/2) at the front point (a cos phi, b sin phi) (Irwin)."""
    e = float(ellipe(1.0 - (b / a) ** 2))
    phi = np.asarray(phi, dtype=float)
    return (
        pressure
        * math.sqrt(math.pi * b)
        / e
        * (np.sin(phi) ** 2 + (b / a) ** 2 * np.cos(phi) ** 2) ** 0.25
    )
