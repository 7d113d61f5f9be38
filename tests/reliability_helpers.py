"""Helpers of tests/test_reliability.py that sweep worker processes must be able to import."""

from __future__ import annotations

import hashlib
from dataclasses import fields

import numpy as np


def history_digest(history) -> str:
    """SHA-256 of every array and value of a GrowthHistory (bit for bit; metadata aside)."""
    digest = hashlib.sha256()
    for item in fields(history):
        if item.name == "metadata":
            continue
        value = np.ascontiguousarray(np.asarray(getattr(history, item.name)))
        digest.update(item.name.encode())
        digest.update(str(value.dtype).encode() + str(value.shape).encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def digest_point(parameters: dict) -> dict:
    """A sweep point: one small toughness-dominated run on a mesh family; returns the digest of
    its whole history and a few of its numbers."""
    from toughcal.calibration.points import point_case
    from toughcal.growth.runner import ToughnessRunSpec, run_toughness
    from toughcal.mesh.factory import MeshSpec

    values = {
        "plane_strain_modulus": 5e9,
        "toughness": 0.94e6,
        "injection_rate": 0.01,
        "confining_stress": 0.0,
        "pore_pressure": 0.0,
        "element_size": 1.0,
        "final_radius_cells": parameters["final_radius_cells"],
    }
    case = point_case(values)
    radius = values["final_radius_cells"] * values["element_size"]
    spec = ToughnessRunSpec(
        mesh=MeshSpec(
            kind=parameters["mesh"],
            element_size=1.0,
            domain_size=2.4 * radius,
            seed=int(parameters["seed"]),
        ),
        final_radius=radius,
    )
    history = run_toughness(case, spec)
    return {
        "digest": history_digest(history),
        "events": history.n_events,
        "final_radius": history.final_equivalent_radius,
        "status": history.status,
    }
