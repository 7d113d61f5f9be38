"""``toughcal strength --mesh FILE``: per-element strengths for a user's fracture-plane mesh.

Reads the mesh (:func:`~toughcal.mesh.files.read_fracture_mesh`), checks that the
injection point lies in one of its elements, computes the per-element strength (``corrected``,
the default: the calibrated factor times the geometric correction; or ``calibrated``), and
writes the CSV, the VTU and the 3DEC script (:func:`~toughcal.export.outputs.
write_strength_outputs`), all or nothing.

The injection point is ``X,Y`` in the mesh's own plane coordinates (for a mesh made in 2-D, its
x and y; for a mesh imported in 3-D, the local frame of the fitted plane), or ``X,Y,Z`` in
global coordinates for a mesh in 3-D (the point must lie on the plane, within 1e-3 d).
"""

from __future__ import annotations

import math

import numpy as np

from toughcal.export.outputs import output_paths, write_strength_outputs
from toughcal.mesh.files import read_fracture_mesh
from toughcal.strength.correction import containing_cell, distance_from_injection, geometric_factor
from toughcal.strength.rules import strength_field
from toughcal.validation import InputError

__all__ = ["write_mesh_strengths", "parse_injection_point", "mesh_strength_document"]


def parse_injection_point(text, mesh) -> tuple[float, float]:
    """In-plane coordinates of ``X,Y`` (plane coordinates) or ``X,Y,Z`` (global, 3-D meshes)."""
    parts = str(text).split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise InputError(
            "injection_point", text, "must be X,Y (plane coordinates) or X,Y,Z (global, m)"
        )
    if len(values) == 2:
        return values[0], values[1]
    if mesh.transform is None:
        if abs(values[2]) > 1e-3 * mesh.element_size:
            raise InputError(
                "injection_point", text, "must have Z = 0 for a mesh made in 2-D (or give X,Y)"
            )
        return values[0], values[1]
    point = np.asarray(values)
    height = float((point - mesh.transform.origin) @ mesh.transform.normal)
    if abs(height) > 1e-3 * mesh.element_size:
        raise InputError(
            "injection_point",
            text,
            "must lie on the fracture plane (within 1e-3 d)",
            f"it is {height:.6g} m off the plane",
        )
    local = mesh.transform.to_local(point.reshape(1, 3))[0]
    return float(local[0]), float(local[1])


def mesh_strength_document(mesh, ids, point, rock, rule, ahead_pressure, relation):
    """(strength, geometric factor, distance, summary) for a mesh and an injection point."""
    cell = containing_cell(mesh, point)
    strength = strength_field(
        mesh, rock, point, ahead_pressure, corrected=rule == "corrected", relation=relation
    )
    factor = geometric_factor(mesh, point) if rule == "corrected" else np.ones(mesh.n_cells)
    distance = distance_from_injection(mesh, point)
    summary = {
        "elements": mesh.n_cells,
        "element_size": mesh.element_size,
        "injection_point": list(point),
        "injection_element": int(ids[cell]),
        "rule": rule,
        "ahead_pressure": ahead_pressure,
        "toughness": rock.toughness,
        "tensile_strength_min": float(np.min(strength)),
        "tensile_strength_median": float(np.median(strength)),
        "tensile_strength_max": float(np.max(strength)),
        "geometric_factor_min": float(np.min(factor)),
        "geometric_factor_max": float(np.max(factor)),
        "plane_in_3d": mesh.transform is not None,
    }
    return strength, factor, distance, summary


def write_mesh_strengths(
    mesh_path, output, injection_point, rock, rule: str, ahead_pressure: str, relation
) -> dict:
    """Read a user's mesh, compute its per-element strengths and write the CSV, the VTU and the
    3DEC script (all or nothing); return the summary (with ``outputs``: the paths written).

    ``injection_point`` is the text ``X,Y`` or ``X,Y,Z`` (parsed against the mesh);
    ``rock`` has ``toughness``, ``confining_stress`` and ``pore_pressure`` (Pa); ``rule`` is
    ``corrected`` or ``calibrated``. A negative strength (pore convention) is refused before
    anything is written.
    """
    if not output:
        raise InputError("output", None, "is required with --mesh FILE: give --output FILE.csv")
    paths = output_paths(output)
    mesh, ids = read_fracture_mesh(mesh_path)
    point = parse_injection_point(injection_point, mesh)
    strength, factor, distance, summary = mesh_strength_document(
        mesh, ids, point, rock, rule, ahead_pressure, relation
    )
    if summary["tensile_strength_min"] < 0:
        raise InputError(
            "tensile_strength",
            f"{summary['tensile_strength_min']:.4g} Pa",
            "is negative for some elements in the pore convention: a code that cannot take a "
            "negative strength cannot honour K_Ic with it; use --ahead-pressure fracture "
            "(nothing written)",
        )
    write_strength_outputs(
        mesh,
        strength,
        paths["csv"],
        geometric_factor=factor,
        distance=distance,
        element_ids=ids,
        injection_point=point,
        rule=rule,
        toughness=rock.toughness,
    )
    summary["outputs"] = {key: str(path) for key, path in paths.items()}
    return summary
