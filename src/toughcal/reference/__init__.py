"""Reference solutions: the radial hydraulic fracture (vertices and Dontsov 2016) and the static
penny crack (Sneddon). Functions of time and position, never of a mesh."""

from toughcal.reference.penny import (
    penny_net_pressure_for_toughness,
    penny_normal_stress_ahead,
    penny_opening,
    penny_stress_intensity,
    penny_volume,
)
from toughcal.reference.radial import (
    PRESSURE_SAMPLE_RHO,
    REFERENCE_SOLUTIONS,
    DontsovParameters,
    DontsovSolution,
    KVertex,
    MVertex,
    RadialSolution,
    RadialState,
    leak_off_toughness_vertex_opening,
    leak_off_vertex_radius,
    reference_solution,
)

__all__ = [
    "PRESSURE_SAMPLE_RHO",
    "REFERENCE_SOLUTIONS",
    "DontsovParameters",
    "DontsovSolution",
    "KVertex",
    "MVertex",
    "RadialSolution",
    "RadialState",
    "leak_off_toughness_vertex_opening",
    "leak_off_vertex_radius",
    "reference_solution",
    "penny_net_pressure_for_toughness",
    "penny_normal_stress_ahead",
    "penny_opening",
    "penny_stress_intensity",
    "penny_volume",
]
