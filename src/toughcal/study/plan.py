"""What ``toughcal study`` runs: the plan (sizes) and the pieces (independent units of work).

A :class:`Piece` is one unit of work with a stable name, a kind (the function that runs it, see
:mod:`toughcal.study.pieces`), JSON parameters, the names of the pieces it needs first, and an a
priori cost estimate (seconds on one core of the development machine; only for the progress
display, refined by the measured speed as pieces finish). A piece that needs a model that is not
in this version of toughcal (the geometric correction, the fluid-driven model) is kept in the plan
as *unavailable*, with the reason, so that the report shows the slot instead of a number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from toughcal.calibration.pipeline import (
    COMBINATIONS,
    CalibrationPlan,
    fit_family,
    fit_points,
    verification_points,
)
from toughcal.calibration.store import point_key
from toughcal.mesh.factory import MESH_FAMILIES
from toughcal.strength.rules import STRENGTH_RULES

__all__ = [
    "CASES",
    "LAYERED_CONTRASTS",
    "LAYERED_STRENGTH_RULES",
    "RELATION_FROM_STUDY",
    "RELATION_PACKAGED",
    "Piece",
    "StudyPlan",
    "layered_case",
    "layered_stress_step",
    "study_pieces",
]

#: The paper's three cases (docs/physics.md section 1), in the order of the report.
CASES = ("viscosity", "transition", "toughness")
#: Placeholders for the relation a calibrated piece uses, resolved when it runs.
RELATION_PACKAGED = "@packaged"
RELATION_FROM_STUDY = "@study"
#: Strength rules of the toughness-dominated runs, in the order of the report's columns.
#: The study's selection from the registries (the growth runner's strength rules and the mesh
#: families): a subset, checked here so that a renamed rule or family fails at import.
STUDY_STRENGTH_RULES = ("uniform", "calibrated", "corrected")
STUDY_MESH_FAMILIES = ("square", "triangles")
if not set(STUDY_STRENGTH_RULES) <= set(STRENGTH_RULES) or not set(STUDY_MESH_FAMILIES) <= set(
    MESH_FAMILIES
):  # pragma: no cover - a programming error
    raise ImportError("the study names a strength rule or mesh family that is not registered")


@dataclass(frozen=True)
class StudyPlan:
    """Sizes of the study (``quick()`` for tests and a first look, ``full()`` for ``make demo``).

    square_cells, triangle_cells: R_K(T)/d of the toughness-dominated runs of the paper's
    toughness case (R_K: K-vertex radius at the final time T = 1000 s); domain_factor: full mesh
    width over R_K(T); snapshot_radii: openings are kept at the times the K-vertex radius is
    these fractions of R_K(T) (and at the end); calibration_cells, calibration_triangle_cells:
    R/d of the calibration runs; combinations, pore_groups: the verification points (see
    :mod:`toughcal.calibration.pipeline`); fluid_cells: R_ref(T)/d of the fluid-driven runs,
    fluid_case_cells: (case, R_ref(T)/d) pairs that override it for one case.
    """

    name: str
    square_cells: float
    triangle_cells: float
    calibration_cells: float
    calibration_triangle_cells: float
    combinations: tuple[dict[str, float], ...]
    pore_groups: tuple[float, ...]
    fluid_cells: float
    domain_factor: float = 2.5
    snapshot_radii: tuple[float, ...] = (0.4, 0.7)
    fluid_cases: tuple[str, ...] = CASES
    fluid_case_cells: tuple[tuple[str, float], ...] = ()
    layered_band_cells: float | None = None
    layered_contrasts: tuple[str, ...] = ("toughness", "stress")

    def fluid_cells_for(self, case: str) -> float:
        """R_ref(T)/d of the fluid-driven runs of ``case``."""
        return dict(self.fluid_case_cells).get(case, self.fluid_cells)

    @classmethod
    def quick(cls) -> StudyPlan:
        """Under a minute on two cores: R/d 20 on squares, 12 on triangles, one combination."""
        return cls._calibrated_as_run(
            "quick",
            square_cells=20.0,
            triangle_cells=12.0,
            combinations=1,
            fluid_cells=10.0,
            # The toughness contrast only: the LEFM reference of the stress contrast does not
            # converge on this coarse grid (d = 2 m; it does at d = 1 m, the full plan).
            layered_band_cells=5.0,
            layered_contrasts=("toughness",),
        )

    @classmethod
    def full(cls) -> StudyPlan:
        """What ``make demo`` runs: R/d 40 on squares (all four windows), 20 on triangles; the
        relation verified for two parameter sets a decade or more apart in E', K_Ic and Q0; the
        paper's three fluid-driven cases at 25 elements across the Dontsov radius with a = 1,
        the calibrated and the corrected strengths. (The viscosity case's radius error is the
        lubrication discretisation at the viscous tip, first order in d/R: +3.25 % at 25
        elements across with the calibrated strength, +2.88 % at 36; its 3 % bound is checked
        at 36 by the acceptance tier, tests/test_fluid_resolution.py, not here: at 36 the two
        runs take 170 s each, over half of this study.)"""
        return cls._calibrated_as_run(
            "full",
            square_cells=40.0,
            triangle_cells=20.0,
            combinations=2,
            fluid_cells=25.0,
            layered_band_cells=10.0,
        )

    @classmethod
    def _calibrated_as_run(
        cls,
        name: str,
        square_cells: float,
        triangle_cells: float,
        *,
        combinations: int,
        fluid_cells: float,
        **options: Any,
    ) -> StudyPlan:
        """A plan whose calibration runs have the R/d of its toughness-dominated runs, verified
        for the first ``combinations`` parameter sets with one pore group."""
        return cls(
            name=name,
            square_cells=square_cells,
            triangle_cells=triangle_cells,
            calibration_cells=square_cells,
            calibration_triangle_cells=triangle_cells,
            combinations=COMBINATIONS[:combinations],
            pore_groups=(1.0,),
            fluid_cells=fluid_cells,
            **options,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "square_cells": self.square_cells,
            "triangle_cells": self.triangle_cells,
            "calibration_cells": self.calibration_cells,
            "calibration_triangle_cells": self.calibration_triangle_cells,
            "combinations": [dict(c) for c in self.combinations],
            "pore_groups": list(self.pore_groups),
            "fluid_cells": self.fluid_cells,
            "domain_factor": self.domain_factor,
            "snapshot_radii": list(self.snapshot_radii),
            "fluid_cases": list(self.fluid_cases),
            "fluid_case_cells": {case: cells for case, cells in self.fluid_case_cells},
            "layered_band_cells": self.layered_band_cells,
            "layered_contrasts": list(self.layered_contrasts),
        }


@dataclass(frozen=True)
class Piece:
    """One unit of work of the study (see the module docstring)."""

    name: str
    label: str
    kind: str
    parameters: dict[str, Any]
    depends: tuple[str, ...] = ()
    estimate: float = 1.0
    available: bool = True
    note: str = ""
    inline: bool = False
    short_note: str = ""
    group: str = ""
    tags: dict[str, str] = field(default_factory=dict)


def _toughness_estimate(kind: str, cells: float, domain_factor: float) -> float:
    """Seconds, fitted to the full study's pieces on the 2-core development machine (square:
    wall ~ N^2 with N broken cells, 6.5-12.6 s at R = 40 d; triangles: dense operator assembly
    ~ n^2 with n cells, then growth, 2.0-3.1 s at R = 20 d)."""
    broken = math.pi * cells**2
    if kind == "square":
        return 0.3 + 3.2e-7 * broken**2
    total = (domain_factor * cells) ** 2
    return 0.3 + 1.8e-7 * total**2 + 7e-7 * broken**2


def _fluid_estimate(cells: float) -> float:
    """Seconds of a fluid-driven run with ``cells`` elements across the final Dontsov radius,
    fitted to the full study's runs on the development machine: 121.9 s for its nine runs at
    25 across (mean 13.5 s, with the near-field preconditioner; 21-34 s with the dense LU
    before it, BENCHMARKS.md), and the viscosity case at 36 across, 40 s in the acceptance
    tier against 11 s at 25 across (`benchmarks/results/hydraulic.md`): the exponent 3.5."""
    return 1.0 + 12.5 * (cells / 25.0) ** 3.5


#: How labels name the strength rules.
_RULE_WORDS = {"uniform": "a = 1", "calibrated": "calibrated", "corrected": "corrected"}


def _availability(
    rule: str,
    correction: tuple[bool, str],
    model: tuple[bool, str] = (True, ""),
    model_words: str = "",
) -> tuple[bool, str, str]:
    """(available, note, short note) of a model run with strength ``rule``: the model must be
    in this version (``model``: available, reason; ``model_words``: its short note), and the
    corrected strength also needs the geometric correction (``correction``)."""
    if not model[0]:
        return False, model[1], model_words
    if rule == "corrected" and not correction[0]:
        return False, correction[1], "needs the geometric correction"
    return True, "", ""


#: Strength rules of the fluid-driven runs (the paper's Section 2 comparison: a = 1 against the
#: reference solutions, then the calibrated and the corrected strengths on the same set-up).
_FLUID_STRENGTH_RULES = ("uniform", "calibrated", "corrected")
#: The paper's fracture plane (its Section 2, Fig. 1): a 200 m x 200 m square about the
#: injection point. The fluid-driven runs use it as their mesh (the built-in cases already carry
#: its 20 MPa confining stress, 10 MPa pore pressure and nu = 0.3).
PAPER_DOMAIN_SIZE = 200.0
#: Mesh width over the final radius of the calibration runs (the calibration points' default
#: ``domain_cells``), for their estimates.
_CALIBRATION_DOMAIN_FACTOR = 2.3


@dataclass(frozen=True)
class _Layout:
    """What the pieces of one study are laid out from: the plan, and where the calibrated pieces
    get their relation (``RELATION_PACKAGED`` or ``RELATION_FROM_STUDY``)."""

    plan: StudyPlan
    relation_source: str

    @property
    def fit_dependency(self) -> tuple[str, ...]:
        """The piece that pieces using the relation wait for: the fit, if this study makes it."""
        return ("calibration-relation",) if self.relation_source == RELATION_FROM_STUDY else ()

    def depends(self, rule: str) -> tuple[str, ...]:
        """The pieces a model run with strength ``rule`` waits for (a = 1 needs no relation)."""
        return self.fit_dependency if rule != "uniform" else ()

    def growth_parameters(
        self, case: str, mesh: str, cells: float, rule: str, domain_size: float | None = None
    ) -> dict[str, Any]:
        """The parameters of a model run (toughness-dominated or fluid-driven); the mesh is
        ``domain_size`` (m) wide if given, else ``domain_factor`` reference radii."""
        extent = {} if domain_size is None else {"domain_size": domain_size}
        return {
            "case": case,
            "mesh": mesh,
            "cells": cells,
            "domain_factor": self.plan.domain_factor,
            **extent,
            "strength": rule,
            "strength_factor": 1.0,
            "relation": RELATION_PACKAGED if rule == "uniform" else self.relation_source,
            "snapshot_radii": list(self.plan.snapshot_radii),
        }


def study_pieces(
    plan: StudyPlan,
    *,
    relation_source: str,
    correction: tuple[bool, str],
    fluid: tuple[bool, str],
) -> list[Piece]:
    """The pieces of a study, in display order.

    relation_source: ``RELATION_PACKAGED`` (calibrated pieces use the relation shipped with the
    package) or ``RELATION_FROM_STUDY`` (none is shipped: they use the relation this study fits,
    and wait for it). correction and fluid: (available, reason if not) of the geometric
    correction and the fluid-driven model.
    """
    layout = _Layout(plan, relation_source)
    calibration = _calibration_plan(plan)
    fits = _calibration_fit_pieces(plan, calibration)
    return [
        _reference_piece(),
        *_toughness_pieces(layout, correction),
        # Calibration evidence: a = 1 runs per family (the fit), the relation, verification runs.
        *fits,
        _relation_piece(calibration, fits),
        *_verification_pieces(layout, calibration),
        # Before the fluid-driven runs (the longest pieces): the layered references start
        # early instead of running alone at the end.
        *_layered_pieces(layout, correction),
        *_fluid_pieces(layout, fluid, correction),
    ]


def _reference_piece() -> Piece:
    return Piece(
        name="reference",
        label="reference solutions (Dontsov 2016, M and K vertices), three cases",
        kind="reference",
        parameters={"cases": list(CASES), "series_points": 80, "profile_points": 61},
        estimate=0.5,
        inline=True,
        group="reference",
    )


def _toughness_pieces(layout: _Layout, correction: tuple[bool, str]) -> list[Piece]:
    """The toughness-dominated model on the paper's toughness case: every mesh family with every
    strength rule (the corrected one needs the geometric correction)."""
    return [
        _toughness_piece(layout, mesh, rule, correction)
        for mesh in STUDY_MESH_FAMILIES
        for rule in STUDY_STRENGTH_RULES
    ]


def _toughness_piece(layout: _Layout, mesh: str, rule: str, correction: tuple[bool, str]) -> Piece:
    plan = layout.plan
    cells = plan.square_cells if mesh == "square" else plan.triangle_cells
    available, note, short_note = _availability(rule, correction)
    return Piece(
        name=f"toughness-{mesh}-{rule}",
        label=f"toughness-dominated model, {mesh}, {_RULE_WORDS[rule]}",
        kind="toughness",
        parameters=layout.growth_parameters("toughness", mesh, cells, rule),
        depends=layout.depends(rule),
        estimate=_toughness_estimate(mesh, cells, plan.domain_factor),
        available=available,
        note=note,
        short_note=short_note,
        group="toughness",
        tags={"mesh": mesh, "strength": rule},
    )


def _calibration_plan(plan: StudyPlan) -> CalibrationPlan:
    return CalibrationPlan(
        final_radius_cells=plan.calibration_cells,
        families=STUDY_MESH_FAMILIES,
        seeds=(0,),
        combinations=plan.combinations,
        pore_groups=plan.pore_groups,
    )


def _at_plan_resolution(point: dict[str, Any], plan: StudyPlan) -> dict[str, Any]:
    """A calibration point at the plan's R/d for its mesh (triangles have their own)."""
    if point["mesh"] == "square":
        return point
    return {**point, "final_radius_cells": plan.calibration_triangle_cells}


def _calibration_point_piece(
    name: str, label: str, point: dict[str, Any], role: str, family: str, depends: tuple = ()
) -> Piece:
    """One run of the calibration (``role``: ``fit`` or ``verify``) on a ``family`` mesh."""
    return Piece(
        name=name,
        label=label,
        kind="calibration-point",
        parameters=point,
        depends=depends,
        # By the point's mesh: the geometric factor's run ("corrected" family) is on squares.
        estimate=_toughness_estimate(
            point["mesh"], point["final_radius_cells"], _CALIBRATION_DOMAIN_FACTOR
        ),
        group="calibration",
        tags={"role": role, "mesh": family},
    )


def _calibration_fit_pieces(plan: StudyPlan, calibration: CalibrationPlan) -> list[Piece]:
    """The runs the relation is fitted to: a = 1 per mesh family, the geometric factor's."""
    pieces = []
    for point in fit_points(calibration):
        family = fit_family(point)
        point = _at_plan_resolution(point, plan)
        what = "geometric factor" if family == "corrected" else "a = 1"
        label = (
            f"calibration: {what} run on {point['mesh']} to R = {point['final_radius_cells']:g} d"
        )
        pieces.append(
            _calibration_point_piece(f"calibration-fit-{family}", label, point, "fit", family)
        )
    return pieces


def _relation_piece(calibration: CalibrationPlan, fits: list[Piece]) -> Piece:
    return Piece(
        name="calibration-relation",
        label="calibration: fit a(d/r) per mesh family",
        kind="relation",
        parameters={
            "minimum_scaled_radius": calibration.minimum_scaled_radius,
            "windows": [list(window) for window in calibration.windows],
        },
        depends=tuple(piece.name for piece in fits),
        estimate=0.2,
        inline=True,
        group="calibration",
    )


def _verification_pieces(layout: _Layout, calibration: CalibrationPlan) -> list[Piece]:
    """The runs that check the relation, each named by the point's stable key: a changed plan
    re-uses the points it keeps."""
    pieces = []
    for point in verification_points(calibration, layout.relation_source):
        family = point["mesh"]
        point = _at_plan_resolution(point, layout.plan)
        name = f"calibration-verify-{family}-{point_key(point)[:8]}"
        label = _verification_label(point, family)
        pieces.append(
            _calibration_point_piece(
                name, label, point, "verify", family, depends=layout.fit_dependency
            )
        )
    return pieces


def _verification_label(point: dict[str, Any], family: str) -> str:
    convention = point.get("ahead_pressure", "fracture")
    if point.get("strength_convention") == "fracture" and convention == "pore":
        convention = "pore convention with the fracture relation (naive)"
    else:
        convention += " convention"
    label = f"calibration: verify, {family}, {convention}"
    if "plane_strain_modulus" in point:
        label += f", E' {point['plane_strain_modulus']:.3g}, d {point['element_size']:g} m"
    return label


def _fluid_pieces(
    layout: _Layout, fluid: tuple[bool, str], correction: tuple[bool, str]
) -> list[Piece]:
    """The fluid-driven model on the plan's cases, on the paper's 200 m x 200 m plane (it needs
    the fluid-driven model; the corrected strength also needs the geometric correction)."""
    return [
        _fluid_piece(layout, case, rule, fluid, correction)
        for case in layout.plan.fluid_cases
        for rule in _FLUID_STRENGTH_RULES
    ]


def _fluid_piece(
    layout: _Layout,
    case: str,
    rule: str,
    fluid: tuple[bool, str],
    correction: tuple[bool, str],
) -> Piece:
    cells = layout.plan.fluid_cells_for(case)
    available, note, short_note = _availability(
        rule, correction, fluid, "needs the fluid-driven model"
    )
    return Piece(
        name=f"fluid-{case}-{rule}",
        label=f"fluid-driven model, {case} case, {_RULE_WORDS[rule]}",
        kind="fluid",
        parameters=layout.growth_parameters(case, "square", cells, rule, PAPER_DOMAIN_SIZE),
        depends=layout.depends(rule),
        estimate=_fluid_estimate(cells),
        available=available,
        note=note,
        short_note=short_note,
        group="fluid",
        tags={"case": case, "strength": rule},
    )


# ------------------------------------------------------------------------------- layered rock
#: The layered-rock section (issue 16 item 6): a band |y| < H about the injection point, the
#: toughness contrast (K_Ic twice as large outside the band) and the stress contrast (sigma0
#: larger outside by the K-vertex net pressure at radius H, p = K_Ic pi^(1/2) / (2 H^(1/2))).
LAYERED_CONTRASTS = ("toughness", "stress")
#: Strength rules of the layered runs, in the order of the report's columns.
LAYERED_STRENGTH_RULES = ("uniform", "calibrated", "corrected")
#: Half-height H of the band (m), the band's toughness (Pa m^1/2) and confining stress (Pa).
_BAND_HALF_HEIGHT = 10.0
_BAND_TOUGHNESS = 1.0e6
_BAND_STRESS = 5.0e6
#: The rock and fluid of both contrasts: a small viscosity (the uniform-pressure model does not
#: see it; tau ~ 1e13 for the fluid-driven model) at a constant rate.
_LAYERED_ROCK = {
    "plane_strain_modulus": 20e9,
    "poisson_ratio": 0.25,
    "scaled_viscosity": 1e-6,
    "injection_rate": 1e-3,
}


def layered_stress_step(half_height: float = _BAND_HALF_HEIGHT) -> float:
    """The stress contrast (Pa): the K-vertex net pressure of a penny of radius ``half_height``
    in the band's toughness, K_Ic pi^(1/2) / (2 H^(1/2))."""
    return _BAND_TOUGHNESS * math.sqrt(math.pi) / (2.0 * math.sqrt(half_height))


def layered_case(contrast: str) -> dict[str, Any]:
    """The case of one contrast: ``parameters`` (flat case parameters, ``toughcal.cases``),
    ``layers`` (the ``[[layers]]`` tables), the final ``time`` (s), the growth runs' square
    ``domain_size`` (m) and the LEFM reference's ``reference_domain`` (m, x and y) and
    ``first_volume`` (m^3) and ``steps`` (volumes, geometric to the final volume). The final
    volume 0.5 m^3 takes the reference to a length/height of 3.7 (toughness contrast) and 2.9
    (stress contrast: the fracture grows 1.5 m into the stiffer layers on each side, and the
    LEFM reference does not converge at every volume beyond, e.g. at 0.536 m^3 of a series to
    0.75 m^3 on a 110 m x 40 m grid). ``seconds``: wall seconds of its pieces at d = 1 m in the
    full study on the development machine, for the estimates (the reference scales about as
    d^-3, a run as d^-4).
    """
    band = {"lower": -_BAND_HALF_HEIGHT, "upper": _BAND_HALF_HEIGHT}
    # The contrasts differ in the rock outside the band (parameters) and in it (layers), the
    # reference's grid height and its CPU seconds.
    if contrast == "toughness":
        outside = {"toughness": 2.0 * _BAND_TOUGHNESS, "confining_stress": _BAND_STRESS}
        inside, height, reference_seconds = {"toughness": _BAND_TOUGHNESS}, 32.0, 10.0
    elif contrast == "stress":
        stress = _BAND_STRESS + layered_stress_step()
        outside = {"toughness": _BAND_TOUGHNESS, "confining_stress": stress}
        inside, height, reference_seconds = {"confining_stress": _BAND_STRESS}, 40.0, 20.0
    else:
        raise ValueError(f"unknown layered contrast {contrast!r}")
    return {
        "parameters": {**_LAYERED_ROCK, **outside, "time": 500.0},
        "layers": [{**band, **inside}],
        "domain_size": 100.0,
        "reference_domain": [100.0, height],
        "first_volume": 0.01,
        "steps": 30,
        "seconds": {
            "reference": reference_seconds,
            "uniform": 2.0,
            "calibrated": 2.8,
            "corrected": 6.0,
        },
    }


def _layered_pieces(layout: _Layout, correction: tuple[bool, str]) -> list[Piece]:
    """The layered-rock section: per contrast the LEFM reference (``toughcal planar``) and the
    toughness-dominated model on square grids with each strength rule, compared with it."""
    cells = layout.plan.layered_band_cells
    if cells is None:
        return []
    element_size = _BAND_HALF_HEIGHT / cells
    pieces = []
    for contrast in layout.plan.layered_contrasts:
        case = layered_case(contrast)
        reference = f"layered-{contrast}-reference"
        seconds = case.pop("seconds")
        pieces.append(
            Piece(
                name=reference,
                label=f"layered rock, {contrast} contrast: LEFM reference (toughcal planar)",
                kind="layered-reference",
                parameters={
                    "contrast": contrast,
                    **case,
                    "element_size": element_size,
                },
                estimate=0.5 + seconds["reference"] * element_size**-3,
                group="layered",
                tags={"contrast": contrast},
            )
        )
        for rule in LAYERED_STRENGTH_RULES:
            available, note, short_note = _availability(rule, correction)
            pieces.append(
                Piece(
                    name=f"layered-{contrast}-{rule}",
                    label=f"layered rock, {contrast} contrast: toughness-dominated model, "
                    f"square, {_RULE_WORDS[rule]}",
                    kind="layered",
                    parameters={
                        "contrast": contrast,
                        **case,
                        "mesh": "square",
                        "element_size": element_size,
                        "strength": rule,
                        "relation": (
                            RELATION_PACKAGED if rule == "uniform" else layout.relation_source
                        ),
                        "reference": reference,
                    },
                    depends=(reference, *layout.depends(rule)),
                    estimate=0.3 + seconds[rule] * element_size**-4,
                    available=available,
                    note=note,
                    short_note=short_note,
                    group="layered",
                    tags={"contrast": contrast, "strength": rule},
                )
            )
    return pieces
