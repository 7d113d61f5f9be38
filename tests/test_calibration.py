"""The calibration: the strength scaling law, the relation and its CLI (docs/physics.md section
5)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from toughcal.calibration.fit import window_centring_factors
from toughcal.calibration.pipeline import constant_factor_errors
from toughcal.calibration.points import growth_point
from toughcal.cli import main
from toughcal.strength.relation import FamilyRelation, LinearFactor, StrengthRelation, load_relation

TOUGHNESS = 0.94e6


def test_uniform_factor_rescales_time_exactly():
    """Fracture convention: multiplying every strength by lambda leaves the break sequence and
    scales every event time by lambda (the criterion p (s + 1) >= sigma_t is homogeneous in p).
    Exact up to round-off: 1e-12 relative."""
    first = growth_point({"final_radius_cells": 12.0})
    second = growth_point({"final_radius_cells": 12.0, "strength_factor": 0.8})
    assert first["events"] == second["events"]
    np.testing.assert_allclose(
        np.asarray(second["levels"]["ratio"]),
        np.asarray(first["levels"]["ratio"]) * 0.8 ** (-0.4),
        rtol=1e-12,
    )
    # ...so the windows' errors at a = 0.8 follow from the a = 1 run without re-running it.
    levels = {key: np.asarray(value) for key, value in first["levels"].items()}
    predicted = constant_factor_errors(levels, 0.8, ((10.0, 12.0),))
    measured = [
        np.mean(
            np.asarray(second["levels"]["ratio"])[
                (levels["scaled_radius"] >= 10) & (levels["scaled_radius"] < 12)
            ]
        )
        - 1
    ]
    np.testing.assert_allclose(predicted, measured, rtol=1e-10)


def test_window_centring_factor_centres_the_window():
    """The factor from the scaling law, used in a new run, centres that window's mean radius on
    the K vertex to round-off (1e-9 of the radius)."""
    run = growth_point({"final_radius_cells": 12.0})
    levels = {key: np.asarray(value) for key, value in run["levels"].items()}
    factor = window_centring_factors(levels["scaled_radius"], levels["ratio"], 1.0, ((8.0, 12.0),))[
        0
    ]
    centred = growth_point({"final_radius_cells": 12.0, "strength_factor": factor})
    ratio = np.asarray(centred["levels"]["ratio"])
    inside = (levels["scaled_radius"] >= 8) & (levels["scaled_radius"] < 12)
    assert abs(np.mean(ratio[inside]) - 1.0) < 1e-9


def _relation(limit=0.8, slope=0.6, pressure=1.04):
    family = FamilyRelation("square", LinearFactor(limit, slope), LinearFactor(pressure, -0.3), {})
    return StrengthRelation(families={"square": family}, provenance={"command": "test"})


def test_relation_formulas_and_round_trip():
    relation = _relation()
    d, r = 2.0, 50.0
    fracture = relation.tensile_strength("square", TOUGHNESS, d, r)
    assert fracture == pytest.approx(0.8 * (1 + 0.6 * d / r) * TOUGHNESS / math.sqrt(d), rel=1e-14)
    pore = relation.tensile_strength("square", TOUGHNESS, d, r, "pore", 20e6, 10e6)
    net = 1.04 * (1 - 0.3 * d / r) * TOUGHNESS * math.sqrt(math.pi / (4 * r))
    assert pore == pytest.approx(fracture - 10e6 - net, rel=1e-14)
    again = StrengthRelation.from_dict(json.loads(json.dumps(relation.as_dict())))
    assert again.tensile_strength("square", TOUGHNESS, d, r) == fracture


def test_packaged_relation_is_complete_and_fitted():
    """The shipped relation covers every mesh family, came from a calibrate run (provenance),
    and its square-grid limit lies between the straight-front value 1/sqrt(2) and 1: the
    staircase front raises a above the plane-strain limit, and a = 1 is known to be too strong."""
    relation = load_relation()
    assert set(relation.families) >= {"square", "perturbed", "triangles", "polygons", "corrected"}
    assert "toughcal calibrate" in relation.provenance["command"]
    limit = relation.family("square").strength.limit
    assert 1 / math.sqrt(2) < limit < 1.0
    assert relation.provenance["verification"]["square"]


def test_packaged_relation_reproduces_a_fresh_run():
    """Re-derive the square-grid factor in the 10-15 window from one a = 1 run here: the packaged
    relation (fitted over R/d 8-40 with ~1 % level scatter) must agree within 1 %, i.e. 0.4 % in
    radius; that is what the fit's residuals allow over a 5-d window."""
    run = growth_point({"final_radius_cells": 15.0})
    levels = {key: np.asarray(value) for key, value in run["levels"].items()}
    measured = window_centring_factors(
        levels["scaled_distance"], levels["ratio"], 1.0, ((10, 15),)
    )[0]
    relation = load_relation()
    inside = (levels["scaled_distance"] >= 10) & (levels["scaled_distance"] < 15)
    predicted = float(
        np.mean(relation.strength_factor("square", 1.0, levels["scaled_distance"][inside]))
    )
    assert predicted == pytest.approx(measured, rel=0.01)


def test_calibrated_strength_centres_the_radius_on_square_grids():
    """Acceptance of the calibration issue at test size: with the packaged relation the radius is
    within 1 % of the K vertex in the 10-15 and 15-20 windows, for two parameter sets two
    decades apart (the dimensionless model is the same, so the errors agree to round-off)."""
    first = growth_point({"final_radius_cells": 20.0, "strength": "calibrated"})
    second = growth_point(
        {
            "final_radius_cells": 20.0,
            "strength": "calibrated",
            "plane_strain_modulus": 50e9,
            "toughness": 9.4e6,
            "injection_rate": 0.1,
            "element_size": 3.0,
        }
    )
    for run in (first, second):
        for window in run["windows"][:2]:
            assert abs(window["mean"]) < 0.01
    np.testing.assert_allclose(
        [w["mean"] for w in first["windows"][:2]],
        [w["mean"] for w in second["windows"][:2]],
        rtol=1e-8,
    )


@pytest.mark.parametrize("group", [0.5, 5.0])
def test_pore_convention_relation_centres_the_radius(group):
    """Pore convention: the honest strength sigma_t - (sigma0 - p_pore) - p_c(r) reproduces the
    fracture-convention criterion at the break, so the radius is centred whatever
    G = (sigma0 - p_pore) sqrt(d)/K_Ic; 1 % as for the fracture convention."""
    run = growth_point(
        {
            "final_radius_cells": 20.0,
            "strength": "calibrated",
            "ahead_pressure": "pore",
            "confining_stress": group * TOUGHNESS,
        }
    )
    for window in run["windows"][:2]:
        assert abs(window["mean"]) < 0.01


def test_strength_cli_prints_the_interface_fields(capsys):
    code = main(
        [
            "strength",
            "--toughness",
            "0.94e6",
            "--element-size",
            "2",
            "--fracture-radius",
            "40",
            "--json",
        ]
    )
    assert code == 0
    document = json.loads(capsys.readouterr().out)
    for name in ("tensile_strength", "strength_factor", "radius_error_band"):
        assert name in document
    relation = load_relation()
    expected = relation.strength_factor("square", 2.0, 40.0) * 0.94e6 / math.sqrt(2.0)
    assert document["tensile_strength"] == pytest.approx(float(expected), rel=1e-12)
    low, high = document["radius_error_band"]
    assert low < 0 < high


def test_strength_cli_says_so_when_the_honest_strength_is_negative(capsys):
    """The paper's set-up in the pore convention: about -9 MPa (docs/physics.md section 4)."""
    code = main(
        [
            "strength",
            "--case",
            "toughness",
            "--element-size",
            "2",
            "--ahead-pressure",
            "pore",
            "--json",
        ]
    )
    captured = capsys.readouterr()
    assert code == 2
    assert "negative" in captured.err
    assert -10.5e6 < json.loads(captured.out)["tensile_strength"] < -8.5e6


@pytest.mark.parametrize(
    "arguments",
    [
        ["strength", "--element-size", "2"],
        ["strength", "--toughness", "0.94e6"],
        ["strength", "--toughness", "-1", "--element-size", "2"],
        ["strength", "--toughness", "1e6", "--element-size", "2", "--fracture-radius", "5"],
        ["strength", "--toughness", "1e6", "--element-size", "2", "--mesh", "hexagons"],
    ],
)
def test_strength_cli_bad_input_exits_2_with_one_line(arguments, capsys):
    assert main(arguments) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("toughcal: error:") and "\n" not in error
