"""One fluid-driven run from plain specifications: case -> mesh -> operator -> hydraulic growth.

The assembly shared by ``toughcal grow --fluid``, the benchmark and the tests: build the mesh and
its elasticity operator, the strength field (the same rules as the toughness model), the initial
state from the reference solution (docs/physics.md section 4), run :func:`grow_hydraulic` and
compare
with the Dontsov (2016) solution. The compute core stays in :mod:`toughcal.growth.hydraulic`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Unpack

import numpy as np

from toughcal.elasticity import make_operator
from toughcal.growth.footprint import footprint_summary
from toughcal.growth.history import HydraulicHistory, RunHooks, run_hooks
from toughcal.growth.hydraulic import grow_hydraulic
from toughcal.growth.hydraulic_settings import HydraulicGrowthSettings, HydraulicInitialState
from toughcal.growth.layered import (
    case_at_injection,
    check_schedule_start,
    references_defined,
    run_rock_field,
    run_strength,
    sizing_time,
)
from toughcal.growth.runner import RunSpec, grow_run, run_metadata, settings_arguments
from toughcal.growth.toughness import AHEAD_PRESSURE_CONVENTIONS, initial_broken_disc
from toughcal.materials import (
    Case,
    dimensionless_time,
    plane_strain_modulus,
    scaled_leak_off,
    scaled_viscosity,
)
from toughcal.mesh.factory import build_mesh, conforming_to_layers
from toughcal.reference.radial import DontsovSolution, KVertex, MVertex
from toughcal.validation import InputError, check_positive

__all__ = [
    "HydraulicRunSpec",
    "reference_initial_state",
    "cell_average",
    "resolve_hydraulic_spec",
    "prepare_hydraulic_run",
    "run_hydraulic",
    "hydraulic_summary",
    "DEFAULT_CELLS_ACROSS_RADIUS",
    "DEFAULT_DOMAIN_RADII",
]

#: Default element size: the final reference radius over this many elements (as `toughcal grow`).
DEFAULT_CELLS_ACROSS_RADIUS = 20.0
#: Default domain (full width) in final reference radii. Wider than the toughness model's 2.5:
#: on coarse meshes the fluid model runs ahead of the reference (viscous and leak-off cases),
#: and the cost does not depend on the domain (the FFT box covers the fracture only).
DEFAULT_DOMAIN_RADII = 3.0


@dataclass(frozen=True)
class HydraulicRunSpec(RunSpec):
    """Everything a fluid-driven run needs besides the case (see ``toughcal grow --fluid``).

    ``numerics`` are extra keyword arguments of :class:`HydraulicGrowthSettings` (tolerances,
    step control), given as a tuple of (name, value) pairs so that the spec stays hashable.
    """

    #: ``StrengthSpec.centring = None`` means off in this model (it anchors itself).
    centring_default: ClassVar[bool] = False

    initial_radius_elements: float = 3.0
    numerics: tuple[tuple[str, float], ...] = ()
    rock_field: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.ahead_pressure not in AHEAD_PRESSURE_CONVENTIONS:
            raise InputError("ahead_pressure", self.ahead_pressure, "must be 'fracture' or 'pore'")
        if self.final_radius is not None:
            check_positive("final_radius", self.final_radius, "m")
        check_positive("initial_radius_elements", self.initial_radius_elements)
        known = set(HydraulicGrowthSettings.__dataclass_fields__)
        for name, _ in self.numerics:
            if name not in known:
                raise InputError("numerics", name, f"must be one of {', '.join(sorted(known))}")

    @property
    def model(self) -> str:
        """The elasticity model: the fluid-driven model runs on displacement discontinuities
        (its strength rules use the relation's DDM families)."""
        return "ddm"


def _stop_radius(case: Case, spec: HydraulicRunSpec, reference) -> float:
    radius = float(reference.radius(sizing_time(case)))
    return min(radius, spec.final_radius) if spec.final_radius else radius


def resolve_hydraulic_spec(case: Case, spec: HydraulicRunSpec, reference=None) -> HydraulicRunSpec:
    """Fill the case-dependent defaults: element size R_stop/20 and domain 3 R_stop, with
    R_stop the Dontsov radius at the final time (or the final radius if smaller)."""
    reference = reference or DontsovSolution(case)
    stop = _stop_radius(case, spec, reference)
    mesh = spec.mesh
    if not mesh.is_file:
        size = (
            mesh.element_size
            if mesh.element_size is not None
            else stop / DEFAULT_CELLS_ACROSS_RADIUS
        )
        domain = mesh.domain_size if mesh.domain_size is not None else DEFAULT_DOMAIN_RADII * stop
        mesh = replace(mesh, element_size=size, domain_size=domain)
    mesh = conforming_to_layers(mesh, case.layers)
    return replace(spec, mesh=mesh)


def cell_average(
    mesh, cells: np.ndarray, function: Callable[[np.ndarray], np.ndarray], levels: int = 4
) -> np.ndarray:
    """Mean of ``function(points (m, 2)) -> (m,)`` over each cell, by a composite rule: the
    cell is fanned into triangles from its centroid and each triangle split into levels^2 equal
    sub-triangles sampled at their centroids (exact for linear functions)."""
    cells = np.asarray(cells, dtype=np.int64)
    q = int(levels)
    upward = [((i + 1.0 / 3.0) / q, (j + 1.0 / 3.0) / q) for i in range(q) for j in range(q - i)]
    downward = [
        ((i + 2.0 / 3.0) / q, (j + 2.0 / 3.0) / q) for i in range(q - 1) for j in range(q - 1 - i)
    ]
    barycentric = np.array(upward + downward)  # q^2 points, equal weights
    centroids = mesh.centroids[cells]
    corners = mesh.cells[cells]
    counts = mesh.corner_counts[cells]
    total = np.zeros(cells.size)
    for corner in range(corners.shape[1]):
        valid = corner < counts
        if not np.any(valid):
            continue
        start = mesh.vertices[corners[valid, corner]]
        following = np.where(corner + 1 < counts[valid], corner + 1, 0)
        end = mesh.vertices[corners[valid][np.arange(valid.sum()), following]]
        centre = centroids[valid]
        edge_a, edge_b = start - centre, end - centre
        area = 0.5 * np.abs(edge_a[:, 0] * edge_b[:, 1] - edge_a[:, 1] * edge_b[:, 0])
        points = (
            centre[:, None, :]
            + barycentric[None, :, 0:1] * edge_a[:, None, :]
            + barycentric[None, :, 1:2] * edge_b[:, None, :]
        )
        values = function(points.reshape(-1, 2)).reshape(points.shape[:2])
        total[valid] += area * values.mean(axis=1)
    return total / mesh.areas[cells]


def _time_of_radius(reference, radius: float, upper: float) -> float:
    """The time at which the reference radius equals ``radius`` (brentq in ln t)."""
    # heavy: scipy.optimize is 0.07 s of a process's start and exit, which only fluid runs use
    from scipy.optimize import brentq

    high = float(upper)
    while float(reference.radius(high)) < radius:
        high *= 10.0
    low = high
    while float(reference.radius(low)) > radius:
        low /= 10.0
        if low < 1e-300:
            raise InputError("element_size", radius, "is too small for the reference solution")
    log_time = brentq(
        lambda x: math.log(float(reference.radius(math.exp(x))) / radius),
        math.log(low),
        math.log(high),
        xtol=1e-14,
        rtol=1e-14,
    )
    return math.exp(log_time)


def reference_initial_state(
    mesh, reference, injection_rate: float, injection_point, radius: float, *, levels: int = 4
) -> HydraulicInitialState:
    """docs/physics.md section 4: the broken disc of centroids within ``radius`` of the injection
    point, with the reference solution's openings at the time t0 its radius equals ``radius``.

    Openings are the cell averages of the reference profile w(t0, r/R) (zero beyond R); they
    are then scaled so that the stored volume is exactly the reference's stored volume
    ``eta(t0) Q0 t0`` (the cells' staircase covers a slightly different area than the disc; the
    factor is reported as ``opening_scale``), which makes the ledger injected = Q0 t exact from
    the start. The pressure is not imposed separately: on broken cells the model's net pressure
    is C w (elasticity), so it follows from these openings. With leak-off, cells are exposed at
    the time the reference front reached their centroid, and the reference's leaked volume
    ``(1 - eta) Q0 t0`` is on the ledger.
    """
    cells = initial_broken_disc(mesh, injection_point, radius)
    time = _time_of_radius(reference, radius, upper=getattr(reference.case, "time", 1.0))
    point = np.asarray(injection_point, dtype=float)

    def profile(points: np.ndarray) -> np.ndarray:
        rho = np.hypot(*(points - point).T) / radius
        inside = rho < 1.0
        values = np.zeros(rho.size)
        if np.any(inside):
            values[inside] = reference.opening(time, rho[inside])
        return values

    openings = cell_average(mesh, cells, profile, levels)
    efficiency = float(reference.efficiency(time))
    stored = efficiency * injection_rate * time
    volume = float(mesh.areas[cells] @ openings)
    if not volume > 0.0:
        raise InputError("initial state", volume, "the reference openings carry no volume")
    scale = stored / volume
    openings = openings * scale
    distance = np.hypot(*(mesh.centroids[cells] - point).T)
    exposure = np.zeros(cells.size)
    if float(getattr(reference, "scaled_leak_off", 0.0)) > 0.0:
        grid = np.geomspace(time * 1e-12, time, 481)
        radii = np.asarray(reference.radius(grid), dtype=float)
        inside = distance > radii[0]
        exposure[inside] = np.exp(np.interp(np.log(distance[inside]), np.log(radii), np.log(grid)))
        exposure = np.minimum(exposure, time)
    return HydraulicInitialState(
        cells=cells,
        openings=openings,
        time=time,
        exposure_times=exposure,
        leaked_volume=(1.0 - efficiency) * injection_rate * time,
        opening_scale=scale,
    )


def prepare_hydraulic_run(case: Case, spec: HydraulicRunSpec, rock=None):
    """Build (mesh, operator, strength, settings, initial, spec) for a run; ``rock``: Python
    values of a per-element rock (``toughcal.growth.layered.run_rock_field``)."""
    return _prepare(case, spec, rock)[:6]


def _prepare(case: Case, spec: HydraulicRunSpec, rock=None):
    """prepare_hydraulic_run and the run's per-element rock (None: homogeneous)."""
    reference = DontsovSolution(case)
    spec = resolve_hydraulic_spec(case, spec, reference)
    mesh = build_mesh(spec.mesh, spec.injection_point)
    operator = make_operator(mesh, plane_strain_modulus(case.rock))
    rock = run_rock_field(mesh, case, spec, rock)
    strength = run_strength(mesh, case, spec, rock)
    local = case_at_injection(case, mesh, rock, spec.injection_point)
    if local is not case:
        reference = DontsovSolution(local)  # the start: the rock of the injection point
    initial = reference_initial_state(
        mesh,
        reference,
        case.injection.injection_rate,
        spec.injection_point,
        spec.initial_radius_elements * mesh.element_size,
    )
    check_schedule_start(case, initial.time)
    settings = HydraulicGrowthSettings(
        **settings_arguments(case, spec, mesh, rock, initial.time),
        scaled_viscosity=scaled_viscosity(case.fluid),
        scaled_leak_off=scaled_leak_off(local.fluid),
        **dict(spec.numerics),
    )
    return mesh, operator, strength, settings, initial, spec, rock


def run_hydraulic(
    case: Case, spec: HydraulicRunSpec, *, rock=None, **hooks: Unpack[RunHooks]
) -> HydraulicHistory:
    """Run the fluid-driven tensile-strength model; the history carries its inputs.
    ``hooks`` (:class:`~toughcal.growth.history.RunHooks`): ``checkpoint(history)`` receives the
    partial history every ``checkpoint_interval`` s. ``rock``: Python values of a per-element
    rock (``toughcal.growth.layered.run_rock_field``).
    """
    mesh, operator, strength, settings, initial, spec, rock = _prepare(case, spec, rock)
    metadata = run_metadata("hydraulic", case, spec, mesh) | {
        "scaled_viscosity": scaled_viscosity(case.fluid),
        "tau": dimensionless_time(case),
        "initial_time": initial.time,
        "initial_opening_scale": initial.opening_scale,
        "operator": type(operator).__name__,
    }
    arguments = (mesh, operator, strength, settings, initial)
    fields = ("confining_stress", "leak_off")
    return grow_run(grow_hydraulic, arguments, metadata, spec, rock, run_hooks(hooks), fields)


def hydraulic_summary(history: HydraulicHistory, case: Case) -> dict[str, Any]:
    """The final-state numbers of ``toughcal grow --fluid --json`` (against Dontsov 2016)."""
    reference = DontsovSolution(case)
    summary = history.summary()
    summary.update(footprint_summary(history))
    time = history.final_time
    if not references_defined(history, case):
        # A layered rock or a changed rate: the radial references no longer describe the run.
        summary.update(
            {
                key: None
                for key in (
                    "reference",
                    "reference_radius",
                    "k_vertex_radius",
                    "m_vertex_radius",
                    "radius_error",
                    "reference_opening_at_injection",
                    "opening_error",
                    "reference_net_pressure_at_injection",
                    "reference_net_pressure",
                    "net_pressure_error",
                    "tau",
                    "radius_windows",
                )
            }
        )
        return summary
    radius = summary["equivalent_radius"]
    reference_radius = float(reference.radius(time))
    reference_opening = float(reference.opening_at_injection(time))
    reference_pressure = float(reference.net_pressure_at_injection(time))
    opening = summary["opening_at_injection"]
    pressure = summary["net_pressure_at_injection"]
    summary.update(
        reference="dontsov",
        reference_radius=reference_radius,
        k_vertex_radius=float(KVertex(case).radius(time)),
        m_vertex_radius=float(MVertex(case).radius(time)),
        radius_error=radius / reference_radius - 1.0,
        reference_opening_at_injection=reference_opening,
        opening_error=opening / reference_opening - 1.0,
        reference_net_pressure_at_injection=reference_pressure,
        reference_net_pressure=reference_pressure,
        net_pressure_error=pressure / reference_pressure - 1.0,
        tau=float(dimensionless_time(case, time)),
        radius_windows=history.radius_errors(reference.radius),
    )
    return summary
