"""One toughness-dominated run from plain specifications: case -> mesh -> operator -> growth.

This is the assembly the CLI, the calibration sweeps and the study share: build the mesh and its
elasticity operator, the strength field, the back end, run the event-driven growth and compare
with the K vertex. The compute core stays in :mod:`toughcal.growth.toughness`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any, ClassVar, Unpack

import numpy as np

from toughcal.cases import case_as_parameters
from toughcal.elasticity import make_operator
from toughcal.growth.block_response import build_block_response
from toughcal.growth.footprint import footprint_summary
from toughcal.growth.grid_response import BATCHED_LEVEL_BUDGET, BATCHED_SOLVE_TOLERANCE
from toughcal.growth.history import GrowthHistory, RunHooks, run_hooks
from toughcal.growth.layered import (
    injection_schedule,
    layered_metadata,
    reference_stress,
    references_defined,
    run_rock_field,
    run_strength,
    sizing_time,
)
from toughcal.growth.response import (
    AUTO_RESPONSE,
    FAST_RESPONSE,
    RESPONSES,
    ResponseRequest,
    build_response,
)
from toughcal.growth.toughness import (
    AHEAD_PRESSURE_CONVENTIONS,
    ToughnessGrowthSettings,
    grow_toughness_dominated,
)
from toughcal.materials import Case, plane_strain_modulus, scaled_toughness
from toughcal.mesh.factory import MeshSpec, build_mesh, conforming_to_layers
from toughcal.reference.radial import KVertex
from toughcal.strength.rules import STRENGTH_RULES
from toughcal.validation import InputError, check_choice, check_float_array, check_positive

__all__ = [
    "StrengthSpec",
    "RunSpec",
    "ToughnessRunSpec",
    "STRENGTH_RULES",
    "RESPONSE_KINDS",
    "FAST_BATCH_TOLERANCE",
    "DIRECT_LIMIT",
    "BATCHED_SOLVE_TOLERANCE",
    "BATCHED_LEVEL_BUDGET",
    "make_response",
    "resolve_run_spec",
    "prepare_toughness_run",
    "mirror_symmetric_strength",
    "run_toughness",
    "toughness_summary",
]

#: Expected broken cells above which "auto" chooses the iterative back end (memory of the factor).
DIRECT_LIMIT = 20_000
#: The ``--response`` choices: "auto" and the registered responses (growth.response.RESPONSES;
#: every module that registers one is imported above). BATCHED_SOLVE_TOLERANCE and
#: BATCHED_LEVEL_BUDGET (batched growth on grids) live with GridResponse.
RESPONSE_KINDS = (AUTO_RESPONSE, FAST_RESPONSE, *RESPONSES)
#: The batch window of ``fast`` on square grids. Measured against exact event-by-event growth
#: (square grid, d = 1, to R = 40 d, BENCHMARKS.md "Default back end"): final R_eq +0.08 %,
#: window means of R_eq within 0.01 %, the volume at which each radius level is reached within
#: 0.36 % (0.14 % in R at equal volume, R ~ V^(2/5)) at one level and 0.09 % at every other.
FAST_BATCH_TOLERANCE = 1e-3
MODELS = ("ddm", "blocks")


@dataclass(frozen=True)
class StrengthSpec:
    """How the per-element tensile strength is set.

    rule: ``uniform`` (sigma_t = factor K_Ic/sqrt(d)), ``calibrated`` (the universal relation),
    ``corrected`` (calibrated with the per-element geometric correction), ``geometric``
    (sigma_t = factor g_j K_Ic/sqrt(d) with the pure geometric factor g_j, no centring term:
    the corrected model's counterpart of a uniform factor, from which the strength scaling law
    calibrates its A(d/r)) or ``field`` (read from ``field_path``, a CSV of
    ``element_id,x,y,area,tensile_strength``). ``calibrated`` and ``corrected`` use the relation
    family of the run's elasticity model (``relation_family``: ``blocks`` for the block model).
    """

    rule: str = "uniform"
    factor: float = 1.0
    field_path: str | None = None
    relation_path: str | None = None
    #: Convention the calibrated strength is computed for (None: the run's own). Setting it to
    #: "fracture" in a pore-convention run reproduces the naive use of the fracture relation.
    convention: str | None = None
    #: Whether ``corrected`` has the uniform-pressure centring term c(r) (docs/correction.md
    #: section 5). None: the model's default, on in the uniform-pressure model (it needs the
    #: anchor), off in the fluid-driven model (it anchors itself) and in layered rock.
    centring: bool | None = None

    def __post_init__(self) -> None:
        check_choice("strength", self.rule, STRENGTH_RULES)
        check_positive("strength_factor", self.factor)
        if self.convention is not None:
            check_choice("convention", self.convention, ("fracture", "pore"))
        for name in ("field_path", "relation_path"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), str):
                raise InputError(name, getattr(self, name), "must be a file path (text) or None")
        if (self.rule == "field") != (self.field_path is not None):
            raise InputError(
                "strength_field", self.field_path, "is given with --strength-field only"
            )


@dataclass(frozen=True)
class RunSpec:
    """The fields both models' run specs begin with (:class:`ToughnessRunSpec`,
    ``HydraulicRunSpec``): the mesh, the strength, the pressure convention ahead of the front,
    the injection point, the stop radius and the snapshot times. Each model's spec ends with
    ``rock_field``, a per-element rock CSV (element_id,x,y and any of toughness,
    confining_stress, leak_off), checked here."""

    mesh: MeshSpec = field(default_factory=MeshSpec)
    strength: StrengthSpec = field(default_factory=StrengthSpec)
    ahead_pressure: str = "fracture"
    injection_point: tuple[float, float] = (0.0, 0.0)
    final_radius: float | None = None
    snapshot_times: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        rock_field = getattr(self, "rock_field", None)
        if rock_field is not None and not isinstance(rock_field, str):
            raise InputError("rock_field", rock_field, "must be a file path (text) or None")


@dataclass(frozen=True)
class ToughnessRunSpec(RunSpec):
    """Everything a uniform-pressure run needs besides the case (see ``toughcal grow``)."""

    #: ``StrengthSpec.centring = None`` means on in this model.
    centring_default: ClassVar[bool] = True

    response: str = "auto"
    batch_tolerance: float = 0.0
    #: Elasticity model: "ddm" (displacement discontinuities) or "blocks" (block-and-joint FEM).
    model: str = "ddm"
    block_size: float | None = None
    joint_stiffness: float | None = None
    rock_field: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model not in MODELS:
            raise InputError("model", self.model, f"must be one of {', '.join(MODELS)}")
        if self.block_size is not None:
            check_positive("block_size", self.block_size, "m")
        if self.joint_stiffness is not None:
            check_positive("joint_stiffness", self.joint_stiffness, "Pa/m")
        check_choice("ahead_pressure", self.ahead_pressure, AHEAD_PRESSURE_CONVENTIONS)
        check_choice("response", self.response, RESPONSE_KINDS)
        for name, kind in (("mesh", MeshSpec), ("strength", StrengthSpec)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(name, getattr(self, name), f"must be a {kind.__name__}")
        point = check_float_array("injection_point", self.injection_point, (2,))
        object.__setattr__(self, "injection_point", (float(point[0]), float(point[1])))
        if isinstance(self.snapshot_times, str | bytes) or not np.iterable(self.snapshot_times):
            raise InputError("snapshot_times", self.snapshot_times, "must be a sequence of times")
        for time in self.snapshot_times:
            check_positive("snapshot_times", time, "s")
        if self.final_radius is not None:
            check_positive("final_radius", self.final_radius, "m")
        if not 0.0 <= self.batch_tolerance <= 0.05:
            raise InputError("batch_tolerance", self.batch_tolerance, "must be in [0, 0.05]")


def resolve_run_spec(case: Case, spec: ToughnessRunSpec) -> ToughnessRunSpec:
    """Fill the defaults that depend on the case: the element size (R_stop/20) and the domain
    (2.5 R_stop), with R_stop the K-vertex radius at the final time or the final radius (for a
    schedule, at the time a constant rate injects the final volume: ``sizing_time``), and the
    ``fast`` back end: batched iterative growth (``iterative``, batch window
    :data:`FAST_BATCH_TOLERANCE` unless one is given) on square grids with the DDM model,
    ``auto`` (exact event by event) everywhere else."""
    reference = float(KVertex(case).radius(sizing_time(case)))
    stop = min(reference, spec.final_radius) if spec.final_radius else reference
    mesh = spec.mesh
    if mesh.element_size is not None and not mesh.is_file and stop < 3.0 * mesh.element_size:
        raise InputError(
            "element_size",
            mesh.element_size,
            f"must be at most a third of the final reference radius {stop:.4g} m (R/d >= 3: a "
            "coarser fracture is a few cells, not a fracture)",
        )
    if not mesh.is_file:
        size = mesh.element_size if mesh.element_size is not None else stop / 20.0
        domain = mesh.domain_size if mesh.domain_size is not None else 2.5 * stop
        mesh = replace(mesh, element_size=size, domain_size=domain)
    mesh = conforming_to_layers(mesh, case.layers)
    spec = replace(spec, mesh=mesh)
    if spec.response == FAST_RESPONSE:
        if spec.model == "ddm" and not mesh.is_file and mesh.kind == "square":
            window = spec.batch_tolerance if spec.batch_tolerance > 0.0 else FAST_BATCH_TOLERANCE
            spec = replace(spec, response="iterative", batch_tolerance=window)
        else:
            spec = replace(spec, response=AUTO_RESPONSE)
    return spec


def prepare_toughness_run(case: Case, spec: ToughnessRunSpec, rock=None):
    """Build (mesh, response, strength, settings, spec) for a run; ``rock``: Python values of a
    per-element rock (``toughcal.growth.layered.run_rock_field``)."""
    return _prepare(case, spec, rock)[:5]


def _prepare(case: Case, spec: ToughnessRunSpec, rock=None):
    """prepare_toughness_run and the run's per-element rock (None: homogeneous)."""
    spec = resolve_run_spec(case, spec)
    mesh = build_mesh(spec.mesh, spec.injection_point)
    rock = run_rock_field(mesh, case, spec, rock)
    strength = run_strength(mesh, case, spec, rock)
    symmetric = False
    if spec.model == "blocks":
        exact = mirror_symmetric_strength(mesh, strength, spec.injection_point)
        if exact is not None:
            strength, symmetric = exact, True
    response = _RESPONSE_BUILDERS[spec.model](mesh, case, spec, symmetric)
    settings = ToughnessGrowthSettings(
        **settings_arguments(case, spec, mesh, rock), batch_tolerance=spec.batch_tolerance
    )
    return mesh, response, strength, settings, spec, rock


def settings_arguments(case: Case, spec, mesh, rock, start: float = 0.0) -> dict[str, Any]:
    """The settings both growth drivers take from the case and the run spec (a
    ToughnessRunSpec or a HydraulicRunSpec): rate, final time and radius, convention, the
    reference confining stress at the injection point (``rock``: the run's per-element rock or
    None), pore pressure, injection point, the snapshot times in (``start``, final time) and
    the injection schedule."""
    return {
        "injection_rate": case.injection.injection_rate,
        "final_time": case.time,
        "final_radius": spec.final_radius,
        "ahead_pressure": spec.ahead_pressure,
        "confining_stress": reference_stress(
            mesh, rock, spec.injection_point, case.rock.confining_stress
        ),
        "pore_pressure": case.rock.pore_pressure,
        "injection_point": spec.injection_point,
        "snapshot_times": tuple(t for t in spec.snapshot_times if start < t < case.time),
        "injection_schedule": injection_schedule(case),
    }


def make_response(operator, kind: str, expected_broken: int, batch_tolerance: float = 0.0):
    """The elastic back end of a run, chosen through the registry of responses
    (:func:`toughcal.growth.response.build_response`).

    ``direct``: :class:`~toughcal.growth.response.DirectResponse` (incremental LU, exact; memory
    grows as the square of the broken cells). ``iterative``: on uniform grids
    :class:`~toughcal.growth.grid_response.GridResponse` (single-layer preconditioned CG on FFTs;
    with ``batch_tolerance > 0`` it decides cascades, and volume levels within
    :data:`BATCHED_LEVEL_BUDGET`, on local patch updates and solves to 1e-5; otherwise it solves
    every event to 1e-12), on other meshes :class:`~toughcal.growth.response.IterativeResponse`
    (the operator's own solve). ``auto``: direct up to :data:`DIRECT_LIMIT` expected broken
    cells, iterative above.
    """
    check_choice("response", kind, (AUTO_RESPONSE, *RESPONSES))
    if kind == AUTO_RESPONSE:
        kind = "direct" if expected_broken <= DIRECT_LIMIT else "iterative"
    return build_response(kind, operator, ResponseRequest(expected_broken, batch_tolerance))


def _expected_broken(mesh, case: Case, spec: ToughnessRunSpec) -> int:
    reference = float(KVertex(case).radius(sizing_time(case)))
    stop = min(reference, spec.final_radius) if spec.final_radius else reference
    return int(1.3 * math.pi * (stop / mesh.element_size) ** 2) + 64


def _ddm_response(mesh, case: Case, spec: ToughnessRunSpec):
    operator = make_operator(mesh, plane_strain_modulus(case.rock))
    return make_response(
        operator, spec.response, _expected_broken(mesh, case, spec), spec.batch_tolerance
    )


def mirror_symmetric_strength(mesh, strength: np.ndarray, injection_point) -> np.ndarray | None:
    """The strength averaged over its mirror images about the injection point's x and y axes, if
    the problem has that symmetry; else None.

    The symmetry holds for an axis-aligned square grid with an odd number of cells per side whose
    central cell is centred on the injection point, and a strength field equal to its mirror
    images within the growth driver's tie tolerance (1e-9 relative). The average differs from
    ``strength`` by round-off only and makes the symmetry exact, which the quarter block model
    needs (mirror images must break together).
    """
    grid = getattr(mesh, "grid", None)
    if mesh.kind != "square" or grid is None or abs(grid.rotation) > 1e-12:
        return None
    nx, ny = grid.shape
    if nx % 2 == 0 or ny % 2 == 0:
        return None
    centre = np.asarray(grid.origin) + np.array([nx // 2, ny // 2]) * grid.spacing
    if np.hypot(*(centre - np.asarray(injection_point, dtype=float))) > 1e-9 * grid.spacing:
        return None
    values = np.asarray(strength, dtype=float).reshape(nx, ny)
    images = (values, values[::-1, :], values[:, ::-1], values[::-1, ::-1])
    scale = np.max(np.abs(values))
    if any(np.max(np.abs(image - values)) > 1e-9 * scale for image in images[1:]):
        return None
    # Grouped in pairs of mirror images, so that the sum is itself exactly symmetric (floating
    # point addition is commutative, not associative).
    return (0.25 * ((images[0] + images[1]) + (images[2] + images[3]))).ravel()


def _block_response(mesh, case: Case, spec: ToughnessRunSpec, symmetric: bool):
    """The block-and-joint back end; the quarter model when the problem has the grid's mirror
    symmetry (see :func:`mirror_symmetric_strength`)."""

    return build_block_response(
        mesh,
        case,
        spec.block_size,
        spec.joint_stiffness,
        symmetry="quarter" if symmetric else "none",
    )


def _ddm_builder(mesh, case: Case, spec: ToughnessRunSpec, symmetric: bool):
    return _ddm_response(mesh, case, spec)


_RESPONSE_BUILDERS: dict[str, Callable] = {"ddm": _ddm_builder, "blocks": _block_response}


def run_metadata(model: str, case: Case, spec, mesh) -> dict[str, Any]:
    """What a history records of its run, for both models: the case (parameters and scaled
    moduli), the mesh spec and the mesh, the strength rule, the pressure convention, the
    injection point and the stop radius (``spec``: a ToughnessRunSpec or a HydraulicRunSpec)."""
    return {
        "model": model,
        "case": case.name,
        "case_parameters": case_as_parameters(case),
        "plane_strain_modulus": plane_strain_modulus(case.rock),
        "scaled_toughness": scaled_toughness(case.rock),
        "mesh": asdict(spec.mesh),
        "mesh_kind": mesh.kind,
        "n_cells": mesh.n_cells,
        "strength": asdict(spec.strength),
        "ahead_pressure": spec.ahead_pressure,
        "injection_point": list(spec.injection_point),
        "final_radius": spec.final_radius,
    }


def run_toughness(
    case: Case, spec: ToughnessRunSpec, *, rock=None, **hooks: Unpack[RunHooks]
) -> GrowthHistory:
    """Run the uniform-pressure tensile-strength model; the history carries its inputs.

    ``hooks`` (:class:`~toughcal.growth.history.RunHooks`): ``checkpoint(history)`` receives
    the partial history (status ``running``) every ``checkpoint_interval`` seconds of wall time
    (see ``grow_toughness_dominated``). ``rock``: Python values of a per-element rock
    (``toughcal.growth.layered.run_rock_field``).
    """
    hooks = run_hooks(hooks)
    hooks["checkpoint_interval"] = check_positive(
        "checkpoint_interval", hooks["checkpoint_interval"], "s"
    )
    mesh, response, strength, settings, spec, rock = _prepare(case, spec, rock)
    metadata = run_metadata("toughness", case, spec, mesh) | {
        "response": type(response).__name__,
        "batch_tolerance": spec.batch_tolerance,
        "elasticity_model": spec.model,
    }
    arguments = (mesh, response, strength, settings)
    return grow_run(grow_toughness_dominated, arguments, metadata, spec, rock, hooks)


def grow_run(grow, arguments: tuple, metadata, spec, rock, hooks: RunHooks, rock_fields=None):
    """The end of a run of either model: ``grow(*arguments, ...)`` (a growth driver; the
    settings are ``arguments[3]``) with the run's ``metadata`` and its layered rock's, the
    per-element rock fields ``rock_fields`` (None each for a homogeneous rock; default
    ``("confining_stress",)``) and the caller's ``hooks``."""
    settings = arguments[3]
    metadata = metadata | layered_metadata(rock, spec, settings.confining_stress)
    per_element = {
        name: None if rock is None else getattr(rock, name)
        for name in rock_fields or ("confining_stress",)
    }
    return grow(*arguments, metadata=metadata, **per_element, **hooks)


def toughness_summary(history: GrowthHistory, case: Case) -> dict[str, Any]:
    """The final-state numbers of ``toughcal grow --json`` (against the K vertex)."""
    vertex = KVertex(case)
    summary = history.summary()
    summary.update(footprint_summary(history))
    time = history.final_time
    if not time > 0.0:
        raise InputError(
            "tensile_strength",
            f"{history.n_events} events at zero injected volume",
            "must exceed -(confining_stress - pore_pressure) on the front in the pore convention "
            "(else the fracture breaks through without any fluid)",
        )
    if not references_defined(history, case):
        # A layered rock or a changed rate: the K vertex no longer describes the run.
        summary.update(
            reference_radius=None,
            k_vertex_radius=None,
            radius_error=None,
            reference_net_pressure=None,
            net_pressure_error=None,
            radius_windows=None,
        )
        return summary
    reference = float(vertex.radius(time))
    radius = summary["equivalent_radius"]
    reference_pressure = float(vertex.net_pressure_at_injection(time))
    windows = history.radius_errors(vertex.radius)
    summary.update(
        reference_radius=reference,
        k_vertex_radius=reference,
        radius_error=radius / reference - 1.0,
        reference_net_pressure=reference_pressure,
        net_pressure_error=(
            summary["net_pressure"] / reference_pressure - 1.0 if summary["net_pressure"] else None
        ),
        radius_windows=windows,
    )
    return summary
