"""The discrete near-tip problem behind the calibration (docs/calibration.md, section 1).

A straight crack in plane strain divided into piecewise-constant displacement-discontinuity
elements of width d, under uniform net pressure p: how large is the effective tensile stress
sigma + p at the centroid of the next (intact) element, compared with the crack's stress
intensity factor K_I? For a continuum crack the stress at distance s ahead is K_I/(2 pi s)^(1/2);
the discrete model samples it at the next centroid, d/2 beyond the last element, with openings
that are themselves discrete. The answer, (sigma + p) d^(1/2)/K_I -> 1/sqrt(2), is the limit that
the tensile-strength relation sigma_t = a K_Ic/d^(1/2) must honour for a straight front.
"""

from __future__ import annotations

import math

import numpy as np

from toughcal.validation import check_in_range

__all__ = ["plane_strain_strip_influence", "next_element_factor"]


def plane_strain_strip_influence(centres: np.ndarray, width: float, modulus: float = 1.0):
    """Collocation matrix of constant-opening strips of width d in plane strain (t = C w).

    The traction at x due to a unit opening on [x1, x2] is
    ``(E'/(4 pi)) (1/(x2 - x) - 1/(x1 - x))`` (finite part when x is inside); self term E'/(pi d).
    """
    centres = np.asarray(centres, dtype=float)
    left = centres - 0.5 * width
    right = centres + 0.5 * width
    offset = centres[:, None]
    return (
        modulus
        / (4.0 * math.pi)
        * (1.0 / (right[None, :] - offset) - 1.0 / (left[None, :] - offset))
    )


def next_element_factor(elements_per_half_length: int) -> float:
    """(sigma + p) d^(1/2) / K_I at the next element of a crack of 2N strips (half-length N d).

    K_I = p (pi L)^(1/2) for a crack of half-length L under uniform pressure p.
    """
    count = int(check_in_range("elements_per_half_length", elements_per_half_length, 2, 20000))
    width = 1.0
    centres = (np.arange(-count, count) + 0.5) * width
    openings = np.linalg.solve(plane_strain_strip_influence(centres, width), np.ones(2 * count))
    ahead = np.array([count * width + 0.5 * width])
    traction = plane_strain_strip_influence(np.concatenate((centres, ahead)), width)[-1, :-1]
    # The influence row of the target 'ahead' against the crack's strips.
    stress = -(traction @ openings)
    return (stress + 1.0) * math.sqrt(width) / math.sqrt(math.pi * count * width)
