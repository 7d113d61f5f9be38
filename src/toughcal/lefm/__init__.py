"""Planar LEFM reference: toughness-dominated fractures under a uniform fluid pressure, volume
controlled, with K_Ic(x, y, alpha) and sigma0(x, y) varying in the plane (docs/lefm.md).

An independent reference for layered rock (issue 16): the front is placed where K_I = K_Ic by
the tip asymptote and a level set on a square grid, never by a tensile-strength rule.
"""

from toughcal.lefm.closed_forms import (
    SelfSimilarEllipse,
    ellipse_opening,
    ellipse_stress_intensity,
    penny_pressure_for_volume,
    penny_radius_for_volume,
    self_similar_ellipse,
)
from toughcal.lefm.fields import (
    EllipticalToughness,
    Layer,
    LayeredField,
    stress_function,
    toughness_function,
)
from toughcal.lefm.history import FOOTPRINT_SERIES, FootprintHistory
from toughcal.lefm.solver import (
    TOUGHNESS_SCALE,
    PlanarProblem,
    PlanarSettings,
    PlanarState,
    circle_outline,
    ellipse_outline,
    solve_planar,
)

__all__ = [
    "PlanarProblem",
    "PlanarSettings",
    "PlanarState",
    "solve_planar",
    "FootprintHistory",
    "FOOTPRINT_SERIES",
    "circle_outline",
    "ellipse_outline",
    "EllipticalToughness",
    "Layer",
    "LayeredField",
    "toughness_function",
    "stress_function",
    "SelfSimilarEllipse",
    "self_similar_ellipse",
    "ellipse_opening",
    "ellipse_stress_intensity",
    "penny_radius_for_volume",
    "penny_pressure_for_volume",
    "TOUGHNESS_SCALE",
]
