"""Front measures for any shape and the comparison with a reference footprint history."""

from __future__ import annotations

import json

import numpy as np
import pytest

import toughcal
from toughcal.cli import main
from toughcal.growth.footprint import (
    FOOTPRINT_FIELDS,
    ReferenceFootprint,
    compare_footprint,
    event_extents,
    footprint_errors_by_window,
    footprint_measures,
    footprint_outline,
    read_reference_footprint,
    reference_from_history,
)
from toughcal.validation import InputError


@pytest.fixture(scope="module")
def history():
    case = toughcal.build_case(toughcal.builtin_case_parameters("toughness"), "toughness")
    spec = toughcal.ToughnessRunSpec(mesh=toughcal.MeshSpec(kind="square", element_size=4.0))
    return toughcal.run_toughness(case, spec)


def _polygon_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1])))


def test_extents_come_from_the_vertices_of_broken_cells(history):
    """On a square grid of side d the extents are whole multiples of d from the grid's edges,
    half a cell beyond the outermost broken centroids (exact: the vertices are grid points)."""
    measures = footprint_measures(history)
    broken = history.broken_mask()
    centroids = history.centroids[broken]
    d = history.element_size
    assert measures["x_min"] == pytest.approx(centroids[:, 0].min() - d / 2, abs=1e-9)
    assert measures["x_max"] == pytest.approx(centroids[:, 0].max() + d / 2, abs=1e-9)
    assert measures["y_min"] == pytest.approx(centroids[:, 1].min() - d / 2, abs=1e-9)
    assert measures["y_max"] == pytest.approx(centroids[:, 1].max() + d / 2, abs=1e-9)
    assert measures["length"] == pytest.approx(measures["x_max"] - measures["x_min"])
    assert measures["area"] == pytest.approx(history.areas[broken].sum(), rel=1e-12)
    assert measures["equivalent_radius"] == pytest.approx(history.final_equivalent_radius)


def test_event_extents_never_shrink(history):
    extents = event_extents(history)
    assert np.all(np.diff(extents["length"]) >= 0) and np.all(np.diff(extents["height"]) >= 0)
    assert np.all(np.diff(extents["area"]) >= 0)


def test_the_outline_encloses_exactly_the_broken_area(history):
    """The outline is made of cell edges, so the area it encloses is the broken area to
    round-off (1e-9 relative), for the final state and an early one."""
    for event in (None, history.n_events // 3):
        loops = footprint_outline(history, event)
        assert len(loops) == 1
        broken = history.areas[history.broken_mask(event)].sum()
        assert _polygon_area(loops[0]) == pytest.approx(broken, rel=1e-9)


def test_a_history_compared_with_its_own_footprint_has_no_error(history):
    """Self-consistency: at its own event volumes the reference is the model's footprint, so
    every error is zero (to round-off) and the mismatch vanishes."""
    reference = reference_from_history(history)
    errors = compare_footprint(history, reference)
    for name in ("area_error", "length_error", "height_error"):
        assert abs(errors[name]) < 1e-12, name
    assert errors["footprint_mismatch"] < 1e-12
    # Window means average compare_footprint over the break events in the window (the events
    # inside a cascade have fewer broken cells than the level's last one, so they are not 0).
    rows = footprint_errors_by_window(history, reference, ((0.5, 1.5),))
    events = range(1, history.n_events + 1)
    expected = [compare_footprint(history, reference, event)["area_error"] for event in events]
    assert rows[0]["count"] == history.n_events
    assert rows[0]["area_error"] == pytest.approx(np.mean(expected), rel=1e-12)


def test_a_larger_reference_gives_the_expected_errors(history):
    """A reference scaled by 1.1 in x: length error 1/1.1 - 1, height error 0, area error
    1/1.1 - 1, and a mismatch of about the missing tenth (cells, so within one row of cells)."""
    reference = reference_from_history(history)
    scaled = ReferenceFootprint(
        volume=reference.volume,
        area=reference.area * 1.1,
        x_min=reference.x_min * 1.1,
        x_max=reference.x_max * 1.1,
        y_min=reference.y_min,
        y_max=reference.y_max,
        outline_points=reference.outline_points * np.array([1.1, 1.0]),
        outline_offsets=reference.outline_offsets,
    )
    errors = compare_footprint(history, scaled)
    assert errors["length_error"] == pytest.approx(1 / 1.1 - 1, abs=1e-12)
    assert errors["height_error"] == pytest.approx(0.0, abs=1e-12)
    assert errors["area_error"] == pytest.approx(1 / 1.1 - 1, abs=1e-12)
    # Symmetric difference: the ring between the two outlines, 0.1/1.1 of the reference area,
    # sampled at cell centroids (a row of cells along the sides: 2 d H / A ~ 0.1 here).
    assert errors["footprint_mismatch"] == pytest.approx(0.1 / 1.1, abs=0.1)


def test_reference_file_round_trip_and_refusals(history, tmp_path):
    reference = reference_from_history(history)
    path = reference.save(tmp_path / "reference.npz")
    again = read_reference_footprint(path)
    assert np.array_equal(again.outline_points, reference.outline_points)
    with pytest.raises(InputError, match="volume"):
        reference.at(float(reference.volume[-1]) * 2)
    np.savez(tmp_path / "bad.npz", volume=np.array([1.0, 2.0]))
    with pytest.raises(InputError, match="missing"):
        read_reference_footprint(tmp_path / "bad.npz")
    with pytest.raises(InputError, match="increasing"):
        ReferenceFootprint(
            volume=np.array([2.0, 1.0]),
            area=np.ones(2),
            x_min=np.ones(2),
            x_max=np.ones(2),
            y_min=np.ones(2),
            y_max=np.ones(2),
            outline_points=np.zeros((0, 2)),
            outline_offsets=np.zeros(3, dtype=np.int64),
        )


def test_grow_json_has_the_front_measures_and_the_reference_errors(history, tmp_path, capsys):
    reference = reference_from_history(history).save(tmp_path / "reference.npz")
    arguments = ["grow", "--case", "toughness", "--element-size", "4", "--json", "--quiet"]
    assert main([*arguments, "--reference-footprint", str(reference)]) == 0
    summary = json.loads(capsys.readouterr().out)
    for name in FOOTPRINT_FIELDS:
        assert summary[name] == pytest.approx(footprint_measures(history)[name])
    # The same run as the one the reference came from: no error.
    assert abs(summary["length_error"]) < 1e-12 and summary["footprint_mismatch"] < 1e-12
    assert main([*arguments, "--reference-footprint", str(tmp_path / "missing.npz")]) == 2
    assert "reference_footprint" in capsys.readouterr().err
