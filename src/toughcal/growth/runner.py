"""One toughness-dominated run from plain specifications: case -> mesh -> operator -> growth.

This is the assembly the CLI, the calibration sweeps and the study share: build the mesh and its
elasticity operator, the strength field, the back end, run the event-driven growth and compare
with the K vertex. The compute core stays in :mod:`toughcal.growth.toughness`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..cases import case_as_parameters
from ..elasticity import make_operator
from ..materials import Case, plane_strain_modulus, scaled_toughness
from ..mesh.factory import MeshSpec, build_mesh
from ..reference.radial import KVertex
from ..results import GrowthHistory
from ..validation import InputError, check_choice, check_float_array, check_positive
from .response import DirectResponse, IterativeResponse
from .toughness import AHEAD_PRESSURE_CONVENTIONS, ToughnessGrowthSettings, grow_toughness_dominated

__all__ = [
    "StrengthSpec",
    "ToughnessRunSpec",
    "STRENGTH_RULES",
    "RESPONSE_KINDS",
    "DIRECT_LIMIT",
    "resolve_run_spec",
    "prepare_toughness_run",
    "run_toughness",
    "toughness_summary",
]

#: Expected broken cells above which "auto" chooses the iterative back end (memory of the factor).
DIRECT_LIMIT = 20_000
RESPONSE_KINDS = ("auto", "direct", "iterative")
MODELS = ("ddm", "blocks")


@dataclass(frozen=True)
class StrengthSpec:
    """How the per-element tensile strength is set.

    rule: ``uniform`` (sigma_t = factor K_Ic/sqrt(d)), ``calibrated`` (the universal relation),
    ``corrected`` (calibrated with the per-element geometric correction) or ``field`` (read
    from ``field_path``, a CSV of ``element_id,x,y,area,tensile_strength``).
    """

    rule: str = "uniform"
    factor: float = 1.0
    field_path: str | None = None
    relation_path: str | None = None
    #: Convention the calibrated strength is computed for (None: the run's own). Setting it to
    #: "fracture" in a pore-convention run reproduces the naive use of the fracture relation.
    convention: str | None = None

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
class ToughnessRunSpec:
    """Everything a uniform-pressure run needs besides the case (see ``toughcal grow``)."""

    mesh: MeshSpec = field(default_factory=MeshSpec)
    strength: StrengthSpec = field(default_factory=StrengthSpec)
    ahead_pressure: str = "fracture"
    injection_point: tuple[float, float] = (0.0, 0.0)
    final_radius: float | None = None
    snapshot_times: tuple[float, ...] = ()
    response: str = "auto"
    #: Elasticity model: "ddm" (displacement discontinuities) or "blocks" (block-and-joint FEM).
    model: str = "ddm"
    block_size: float | None = None
    joint_stiffness: float | None = None

    def __post_init__(self) -> None:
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


def _field_strength(mesh, case: Case, spec: StrengthSpec, run: ToughnessRunSpec) -> np.ndarray:
    from ..strength import read_strength_field

    strength = read_strength_field(spec.field_path, mesh)
    if run.ahead_pressure == "fracture" and np.any(strength <= 0.0):
        bad = int(np.flatnonzero(strength <= 0.0)[0])
        raise InputError(
            "strength_field", f"{spec.field_path}: element {bad}",
            "tensile_strength must be > 0 Pa in the fracture convention (a strength <= 0 breaks "
            "at zero injected volume)", repr(float(strength[bad])),
        )
    return strength


def _uniform(mesh, case: Case, spec: StrengthSpec, run: ToughnessRunSpec) -> np.ndarray:
    from ..strength import uniform_strength

    return uniform_strength(mesh, case.rock.toughness, spec.factor)


def _calibrated(mesh, case: Case, spec: StrengthSpec, run: ToughnessRunSpec) -> np.ndarray:
    return _relation_strength(mesh, case, spec, run, corrected=False)


def _corrected(mesh, case: Case, spec: StrengthSpec, run: ToughnessRunSpec) -> np.ndarray:
    return _relation_strength(mesh, case, spec, run, corrected=True)


def _relation_strength(mesh, case, spec, run, corrected: bool) -> np.ndarray:
    from ..calibration.relation import load_relation
    from ..strength import strength_field

    relation = load_relation(spec.relation_path)
    return strength_field(
        mesh,
        case.rock,
        run.injection_point,
        spec.convention or run.ahead_pressure,
        corrected=corrected,
        relation=relation,
    )


def _geometric(mesh, case: Case, spec: StrengthSpec, run: ToughnessRunSpec) -> np.ndarray:
    """factor x g_j x K_Ic/sqrt(d) without the centring term: what the calibration fits the
    corrected model's A(d/r) from (square grids, fracture convention)."""
    from ..geometric_correction import geometric_factor

    factor = geometric_factor(mesh, run.injection_point, centring=False)
    return spec.factor * factor * case.rock.toughness / math.sqrt(mesh.element_size)


_STRENGTH_BUILDERS: dict[str, Callable[..., np.ndarray]] = {
    "uniform": _uniform,
    "geometric": _geometric,
    "calibrated": _calibrated,
    "corrected": _corrected,
    "field": _field_strength,
}
STRENGTH_RULES = tuple(_STRENGTH_BUILDERS)


def resolve_run_spec(case: Case, spec: ToughnessRunSpec) -> ToughnessRunSpec:
    """Fill the defaults that depend on the case: the element size (R_stop/20) and the domain
    (2.5 R_stop), with R_stop the K-vertex radius at the final time or the final radius."""
    reference = float(KVertex(case).radius(case.time))
    stop = min(reference, spec.final_radius) if spec.final_radius else reference
    mesh = spec.mesh
    if not mesh.is_file:
        size = mesh.element_size if mesh.element_size is not None else stop / 20.0
        domain = mesh.domain_size if mesh.domain_size is not None else 2.5 * stop
        mesh = replace(mesh, element_size=size, domain_size=domain)
    return replace(spec, mesh=mesh)


def prepare_toughness_run(case: Case, spec: ToughnessRunSpec):
    """Build (mesh, response, strength, settings) for a run."""
    spec = resolve_run_spec(case, spec)
    mesh = build_mesh(spec.mesh, spec.injection_point)
    strength = _STRENGTH_BUILDERS[spec.strength.rule](mesh, case, spec.strength, spec)
    response = _RESPONSE_BUILDERS[spec.model](mesh, case, spec)
    settings = ToughnessGrowthSettings(
        injection_rate=case.injection.injection_rate,
        final_time=case.time,
        final_radius=spec.final_radius,
        ahead_pressure=spec.ahead_pressure,
        confining_stress=case.rock.confining_stress,
        pore_pressure=case.rock.pore_pressure,
        injection_point=spec.injection_point,
        snapshot_times=tuple(t for t in spec.snapshot_times if t < case.time),
    )
    return mesh, response, strength, settings, spec


def _expected_broken(mesh, case: Case, spec: ToughnessRunSpec) -> int:
    reference = float(KVertex(case).radius(case.time))
    stop = min(reference, spec.final_radius) if spec.final_radius else reference
    return int(1.3 * math.pi * (stop / mesh.element_size) ** 2) + 64


def _ddm_response(mesh, case: Case, spec: ToughnessRunSpec):
    operator = make_operator(mesh, plane_strain_modulus(case.rock))
    expected = _expected_broken(mesh, case, spec)
    kind = spec.response
    if kind == "auto":
        kind = "direct" if expected <= DIRECT_LIMIT else "iterative"
    if kind == "direct":
        return DirectResponse(operator, capacity=min(expected, mesh.n_cells))
    return IterativeResponse(operator)


def _block_response(mesh, case: Case, spec: ToughnessRunSpec):
    """The block-and-joint back end; the quarter model when the problem has the grid's symmetry
    (injection at the central cell of an axis-aligned grid, strength a function of distance)."""
    from ..elasticity.blocks import build_block_response

    symmetric = (
        mesh.kind == "square"
        and tuple(spec.injection_point) == (0.0, 0.0)
        and spec.strength.rule in ("uniform", "calibrated")
    )
    return build_block_response(
        mesh,
        case,
        spec.block_size,
        spec.joint_stiffness,
        symmetry="quarter" if symmetric else "none",
    )


_RESPONSE_BUILDERS: dict[str, Callable] = {"ddm": _ddm_response, "blocks": _block_response}


def run_toughness(
    case: Case,
    spec: ToughnessRunSpec,
    progress: Callable[[float, dict[str, float]], None] | None = None,
    checkpoint: Callable[[GrowthHistory], None] | None = None,
    checkpoint_interval: float = 20.0,
) -> GrowthHistory:
    """Run the uniform-pressure tensile-strength model; the history carries its inputs.

    ``checkpoint(history)`` receives the partial history (status ``running``) every
    ``checkpoint_interval`` seconds of wall time (see ``grow_toughness_dominated``).
    """
    checkpoint_interval = check_positive("checkpoint_interval", checkpoint_interval, "s")
    mesh, response, strength, settings, spec = prepare_toughness_run(case, spec)
    metadata: dict[str, Any] = {
        "model": "toughness",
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
        "response": type(response).__name__,
        "elasticity_model": spec.model,
    }
    return grow_toughness_dominated(
        mesh, response, strength, settings, metadata=metadata, progress=progress,
        checkpoint=checkpoint, checkpoint_interval=checkpoint_interval,
    )


def toughness_summary(history: GrowthHistory, case: Case) -> dict[str, Any]:
    """The final-state numbers of ``toughcal grow --json`` (against the K vertex)."""
    vertex = KVertex(case)
    summary = history.summary()
    time = history.final_time
    if not time > 0.0:
        raise InputError(
            "tensile_strength", f"{history.n_events} events at zero injected volume",
            "must exceed -(confining_stress - pore_pressure) on the front in the pore convention "
            "(else the fracture breaks through without any fluid)",
        )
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
