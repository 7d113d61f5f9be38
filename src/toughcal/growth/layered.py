"""Layered rock and injection schedules in the runs of both growth models (docs/layers.md).

What the runners (:mod:`.runner`, :mod:`.hydraulic_runner`) share for a heterogeneous rock or
a varying rate: the run's per-element rock (:func:`run_rock_field`: the case's layers, the run's
``--rock-field`` CSV or Python values), its strengths (:func:`run_strength`), the reference
stress sigma0 at the injection point against which net pressures are reported
(:func:`reference_stress`), the volume-equivalent time that sizes the default mesh
(:func:`sizing_time`), and whether the reference solutions (K vertex, Dontsov) still describe the
run (:func:`references_defined`: a uniform rock and a rate that has not changed).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from toughcal.materials import LAYER_VALUES, Case, InjectionSchedule, RockField
from toughcal.strength.rock import rock_field
from toughcal.strength.rules import STRENGTH_RULES, element_strength
from toughcal.validation import InputError

__all__ = [
    "run_rock_field",
    "run_strength",
    "check_one_strength_source",
    "toughness_sources",
    "csv_header",
    "reference_stress",
    "injection_cell",
    "case_at_injection",
    "check_schedule_start",
    "injection_schedule",
    "sizing_time",
    "layered_metadata",
    "references_defined",
]


def run_rock_field(mesh, case: Case, spec, rock=None) -> RockField | None:
    """The per-element rock of a run, or None for a homogeneous rock given no other way.

    From the case's layers, the spec's ``rock_field`` CSV path and ``rock``: a ready
    :class:`~toughcal.materials.RockField` for the mesh, or a mapping of ``toughness``,
    ``confining_stress``, ``leak_off`` to numbers, arrays per element or callables of the
    element positions (:func:`toughcal.strength.rock.rock_field`).
    """
    path = getattr(spec, "rock_field", None)
    check_one_strength_source(case, spec, rock)
    if isinstance(rock, RockField):
        if path is not None:
            raise InputError(
                "rock", "RockField", "give either a RockField or a rock-field CSV, not both"
            )
        if rock.n_cells != mesh.n_cells:
            raise InputError(
                "rock", rock.n_cells, f"must have one value per element ({mesh.n_cells})"
            )
        return rock
    if case.layers is None and path is None and not rock:
        return None
    values = dict(rock or {})
    if not isinstance(rock, Mapping | type(None)):
        raise InputError("rock", type(rock).__name__, "must be a RockField or a mapping")
    unknown = sorted(set(values) - set(LAYER_VALUES))
    if unknown:
        raise InputError("rock", unknown[0], f"must be among {', '.join(LAYER_VALUES)}")
    return rock_field(mesh, case, path=path, **values)


def toughness_sources(case: Case, spec, rock=None) -> list[str]:
    """Where a run's per-element toughness comes from: ``[[layers]] toughness``, ``--rock-field
    FILE`` (a CSV with a toughness column) and Python values; empty for the ``[rock]`` one."""
    sources = []
    if case.layers is not None and case.layers.sets("toughness"):
        sources.append("[[layers]] toughness")
    path = getattr(spec, "rock_field", None)
    if path is not None and "toughness" in csv_header(path):
        sources.append(f"--rock-field {path} (its toughness column)")
    if isinstance(rock, RockField) and not rock.is_uniform("toughness"):
        sources.append("a RockField toughness")
    if isinstance(rock, Mapping) and rock.get("toughness") is not None:
        sources.append("a Python toughness")
    return sources


def csv_header(path) -> list[str]:
    """The column names of a CSV's first line (empty if it cannot be read: the reader of the
    file reports that)."""
    try:
        with open(path, newline="") as handle:
            first = handle.readline()
    except (OSError, UnicodeDecodeError):
        return []
    return [name.strip() for name in first.split(",")]


def check_one_strength_source(case: Case, spec, rock=None) -> None:
    """A strength field (``--strength-field``) and a per-element toughness are two sources of
    strengths: refused together (InputError naming both)."""
    if spec.strength.rule != "field":
        return
    sources = toughness_sources(case, spec, rock)
    if sources:
        raise InputError(
            "strength_field",
            spec.strength.field_path,
            f"cannot be combined with a rock-field toughness ({'; '.join(sources)}): "
            "--strength-field gives the strengths, so give one source of strengths",
        )


def run_strength(mesh, case: Case, spec, field: RockField | None) -> np.ndarray:
    """The run's strengths: the strength rule, with each element's own rock if there is a
    per-element rock (:func:`toughcal.strength.rules.element_strength`)."""
    if field is None:
        return STRENGTH_RULES[spec.strength.rule](mesh, case, spec.strength, spec)
    return element_strength(mesh, case, spec.strength, spec, field)


def injection_cell(mesh, injection_point) -> int:
    """The element whose centroid is nearest the injection point."""
    offsets = np.asarray(mesh.centroids, dtype=float) - np.asarray(injection_point, dtype=float)
    return int(np.argmin(np.hypot(offsets[:, 0], offsets[:, 1])))


def reference_stress(mesh, field: RockField | None, injection_point, default: float) -> float:
    """sigma0 at the injection point (:func:`injection_cell`), against which the net pressures
    of a run are reported; ``default`` without a per-element rock."""
    if field is None:
        return float(default)
    if field.is_uniform("confining_stress"):
        return float(field.confining_stress[0])
    return float(field.confining_stress[injection_cell(mesh, injection_point)])


def case_at_injection(case: Case, mesh, field: RockField | None, injection_point) -> Case:
    """The homogeneous case with the rock of the injection point's element (the case itself
    without a per-element rock): the radial reference that starts a fluid-driven run."""
    if field is None:
        return case
    cell = injection_cell(mesh, injection_point)
    rock = replace(
        case.rock,
        toughness=float(field.toughness[cell]),
        confining_stress=float(field.confining_stress[cell]),
    )
    fluid = replace(case.fluid, leak_off=float(field.leak_off[cell]))
    local = replace(case, rock=rock, fluid=fluid, layers=None)
    return case if local == replace(case, layers=None) else local


def check_schedule_start(case: Case, initial_time: float) -> None:
    """The fluid-driven model starts from the radial reference at the first rate: a schedule
    must start with a positive rate that lasts beyond the initial state's time."""
    schedule = injection_schedule(case)
    if schedule is None:
        return
    if not schedule.rates[0] > 0.0:
        raise InputError(
            "schedule[0] rate",
            schedule.rates[0],
            "must be > 0 for the fluid-driven model (it starts from the radial reference "
            "solution at the first rate)",
        )
    if not initial_time < schedule.change_time:
        raise InputError(
            "schedule[1] time",
            schedule.change_time,
            f"must be later than the initial state's time {initial_time:.6g} s (the first rate "
            "must last beyond it)",
        )


def injection_schedule(case: Case) -> InjectionSchedule | None:
    """The case's schedule if its rate varies, None for a constant rate."""
    return None if case.injection.is_constant else case.injection.schedule


def sizing_time(case: Case) -> float:
    """The time at which a constant rate Q0 (the schedule's first positive rate) injects the
    final volume V(T): the time of the reference radius that sizes the default mesh (the final
    time itself for a constant rate)."""
    if case.injection.is_constant:
        return case.time
    volume = float(case.injection.volume(case.time))
    if not volume > 0.0:
        raise InputError(
            "time", case.time, "must be later than the start of the schedule's first positive rate"
        )
    return volume / case.injection.injection_rate


def layered_metadata(field: RockField | None, spec, reference: float) -> dict[str, Any]:
    """What a history records of its per-element rock (nothing without one)."""
    if field is None:
        return {}
    return {
        "uniform_rock": field.is_uniform(),
        "rock_field": getattr(spec, "rock_field", None),
        "reference_confining_stress": reference,
        "toughness_range": [float(field.toughness.min()), float(field.toughness.max())],
        "confining_stress_range": [
            float(field.confining_stress.min()),
            float(field.confining_stress.max()),
        ],
        "leak_off_range": [float(field.leak_off.min()), float(field.leak_off.max())],
    }


def references_defined(history, case: Case) -> bool:
    """True if the radial reference solutions describe the run: a uniform rock and an injection
    rate that has not changed by the history's final time."""
    if not history.metadata.get("uniform_rock", True):
        return False
    return case.injection.is_constant or history.final_time < case.injection.schedule.change_time
