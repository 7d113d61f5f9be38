"""``toughcal grow`` in-process: interface fields, outputs, strength rules, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import toughcal.cli.grow as grow_command
from process_helpers import default_sigint
from toughcal.cli import main
from toughcal.growth.history import GrowthHistory

FIELDS = (
    "time",
    "equivalent_radius",
    "reference_radius",
    "k_vertex_radius",
    "radius_error",
    "circularity",
    "net_pressure",
    "broken_elements",
    "element_size",
)
SMALL = ["--case", "toughness", "--element-size", "4", "--time", "300"]


def _grow(capsys, *arguments):
    code = main(["grow", *SMALL, "--json", *arguments])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code == 0 else captured.err)


def test_json_has_the_interface_fields_and_the_k_vertex_reference(capsys):
    code, document = _grow(capsys)
    assert code == 0
    for name in FIELDS:
        assert name in document
    # K vertex at t = 300 s for the paper's toughness case: 0.8546 (E' Q0 t/K')^(2/5).
    expected = 0.8546 * (5e9 * 0.01 * 300 / 3e6) ** 0.4
    assert document["k_vertex_radius"] == pytest.approx(expected, rel=1e-4)
    assert document["radius_error"] == pytest.approx(
        document["equivalent_radius"] / document["reference_radius"] - 1, rel=1e-12
    )


def test_outputs_are_written_and_reload(tmp_path, capsys):
    code, document = _grow(capsys, "--output", str(tmp_path))
    assert code == 0
    history = GrowthHistory.load(tmp_path / "history.npz")
    assert history.final_equivalent_radius == pytest.approx(document["equivalent_radius"])
    assert (
        json.loads((tmp_path / "summary.json").read_text())["broken_elements"]
        == document["broken_elements"]
    )
    assert (tmp_path / "figure.png").stat().st_size > 10_000


def test_the_drift_and_the_shape_are_those_of_the_broken_cells(tmp_path, capsys):
    """``drift`` and ``centroid_circularity`` of the JSON, recomputed here from the saved
    history's cells: the area-weighted centre of the broken cells, its distance from the
    injection point in element sizes, and the 16-sector min/max radius about that centre (the
    same sums in another order: 1e-12). On the square grid the growth is symmetric about the
    injection point: no drift, and both circularities agree."""
    code, document = _grow(capsys, "--mesh", "triangles", "--output", str(tmp_path))
    assert code == 0
    history = GrowthHistory.load(tmp_path / "history.npz")
    broken = history.break_event >= 0
    weights = history.areas[broken]
    centre = (history.centroids[broken] * weights[:, None]).sum(axis=0) / weights.sum()
    offset = centre - history.injection_point
    assert document["drift"] == pytest.approx(np.hypot(*offset) / history.element_size, rel=1e-12)
    assert document["drift"] > 0.1  # the triangles' front is not symmetric about the source
    relative = history.centroids[broken] - centre
    distance = np.hypot(relative[:, 0], relative[:, 1])
    sector = np.mod(np.arctan2(relative[:, 1], relative[:, 0]), 2 * np.pi) / (2 * np.pi) * 16
    radii = np.zeros(16)
    np.maximum.at(radii, np.minimum(sector.astype(int), 15), distance)
    assert document["centroid_circularity"] == pytest.approx(radii.min() / radii.max(), rel=1e-12)
    code, square = _grow(capsys)
    assert code == 0
    assert square["drift"] < 1e-12
    assert square["centroid_circularity"] == pytest.approx(square["circularity"], rel=1e-12)


def test_calibrated_strength_brings_the_radius_to_the_k_vertex(capsys):
    """The paper's toughness case at d = 2 m to t = 1000 s (R ~ 21 d): a = 1 misses by ~ -8.7 %,
    the calibrated relation is within 1.5 % (the final time falls anywhere on a staircase step,
    whose half-height at R = 21 d is ~1.5 %: the band of the verification table)."""
    arguments = ["grow", "--case", "toughness", "--element-size", "2", "--json"]
    assert main(arguments) == 0
    uniform = json.loads(capsys.readouterr().out)
    assert main([*arguments, "--strength", "calibrated"]) == 0
    calibrated = json.loads(capsys.readouterr().out)
    assert uniform["radius_error"] < -0.05
    assert abs(calibrated["radius_error"]) < 0.015


def test_strength_field_round_trip(tmp_path, capsys):
    """A per-element field written for the mesh and read back gives the same run as the rule."""
    from toughcal.mesh import square_grid
    from toughcal.strength.files import write_strength_csv
    from toughcal.strength.rules import uniform_strength

    code, reference = _grow(capsys, "--strength-factor", "0.9", "--domain-size", "100")
    mesh = square_grid(4.0, 100.0)
    toughness = 3e6 / np.sqrt(32 / np.pi)  # the built-in case's K' = 3e6
    path = write_strength_csv(tmp_path / "field.csv", mesh, uniform_strength(mesh, toughness, 0.9))
    code, document = _grow(capsys, "--strength-field", str(path), "--domain-size", "100")
    assert code == 0
    assert document["equivalent_radius"] == reference["equivalent_radius"]


@pytest.mark.parametrize(
    "arguments, parameter",
    [
        (["--element-size", "-1"], "element_size"),
        (["--mesh", "hexagons"], "mesh"),
        (["--injection-point", "1;2"], "injection_point"),
        (["--strength-factor", "0"], "strength_factor"),
        (["--domain-size", "10"], "domain_size"),
        (["--strength-field", "/nonexistent.csv"], "strength_field"),
        (["--final-radius", "nan"], "final_radius"),
    ],
)
def test_bad_input_exits_2_naming_the_parameter(arguments, parameter, capsys):
    code = main(["grow", *SMALL, *arguments])
    error = capsys.readouterr().err.strip()
    assert code == 2
    assert parameter in error and "\n" not in error and "Traceback" not in error


def test_a_signal_after_the_run_finished_waits_for_its_outputs(tmp_path, monkeypatch, capsys):
    """Ctrl-C while a finished run writes its summary and outputs (the seconds after the last
    event) used to end the process at once and lose the finished run. Now the signal waits:
    the outputs are complete (the history's status is the run's own, not "interrupted"), and
    the exit status is the signal's (130)."""
    summarise = grow_command.toughness_summary

    def interrupted_summary(history, case):
        os.kill(os.getpid(), signal.SIGINT)  # delivered while the summary is computed
        return summarise(history, case)

    monkeypatch.setattr(grow_command, "toughness_summary", interrupted_summary)
    output = tmp_path / "run"
    assert main(["grow", *SMALL, "--output", str(output), "--quiet"]) == 130
    assert "outputs are complete" in capsys.readouterr().err
    history = GrowthHistory.load(output / "history.npz")
    assert history.status == "final_time" and history.n_events > 0
    summary = json.loads((output / "summary.json").read_text())
    assert summary["status"] == "final_time"
    assert (output / "figure.png").stat().st_size > 0


def test_ctrl_c_keeps_the_history_so_far_and_says_where(tmp_path):
    """SIGINT to a real ``toughcal grow`` process: exit 130, a loadable history on disk, and the
    path on stderr."""
    output = tmp_path / "run"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "toughcal",
            "grow",
            "--case",
            "toughness",
            "--element-size",
            "0.4",
            "--output",
            str(output),
            "--quiet",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    # Set-up and some events, well before the end: this run takes about 25 s (at d = 0.7 m it
    # took 5 s and could end before the signal).
    time.sleep(6.0)
    process.send_signal(signal.SIGINT)
    _, error = process.communicate(timeout=120)
    assert process.returncode == 130, error
    history = GrowthHistory.load(output / "history.npz")
    assert history.status == "interrupted"
    assert history.n_events > 0
    assert str(output / "history.npz") in error
    assert os.path.getsize(output / "summary.json") > 0
