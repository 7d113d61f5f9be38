"""``toughcal radial`` in-process (issue 2 interface and acceptance)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from toughcal.cases import build_case, builtin_case_parameters
from toughcal.cli import main
from toughcal.reference.radial import DontsovSolution, KVertex, MVertex

PAPER = {
    "viscosity": ("0.1216", "viscosity"),
    "transition": ("217.5", "transition"),
    "toughness": ("1.782e+06", "toughness"),
}
FIELDS = (
    "radius",
    "opening_at_injection",
    "net_pressure_at_injection",
    "efficiency",
)


def run_json(capsys, *argv):
    code = main(["radial", *argv, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_cases_json(capsys, name):
    document = run_json(capsys, "--case", name)
    tau_text, practical = PAPER[name]
    # Acceptance: tau to 4 digits, strict regime transition, practical as the paper reads it.
    assert f"{document['tau']:.4g}" == tau_text
    assert document["regime"] == "transition"
    assert document["practical_regime"] == practical
    for key in ("tau", "regime", "practical_regime", *FIELDS, "vertices"):
        assert key in document
    # The numbers are the library's (same solve, so equal to rounding).
    case = build_case(builtin_case_parameters(name), name)
    for key, solution in (("dontsov", DontsovSolution(case)),):
        assert key == document["solution"]
        state = solution.state(1000.0)
        assert document["radius"] == pytest.approx(float(state.radius[0]), rel=1e-12)
        assert document["net_pressure_at_injection"] == pytest.approx(
            float(solution.net_pressure(1000.0, 0.1)), rel=1e-12
        )
    for label, solution in (("M", MVertex(case)), ("K", KVertex(case))):
        vertex = document["vertices"][label]
        for key in FIELDS:
            assert key in vertex
        assert vertex["radius"] == pytest.approx(float(solution.radius(1000.0)), rel=1e-14)
        assert vertex["efficiency"] == 1.0
    assert document["efficiency"] == 1.0
    assert document["time"] == 1000.0


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_cases_table(capsys, name):
    assert main(["radial", "--case", name]) == 0
    out = capsys.readouterr().out
    tau_text, practical = PAPER[name]
    assert tau_text in out
    assert "transition" in out and practical in out
    for heading in ("Dontsov (2016)", "M vertex", "K vertex", "radius R", "efficiency"):
        assert heading in out


def test_series(capsys, tmp_path):
    document = run_json(capsys, "--case", "transition", "--times", "1000,10,100")
    series = document["series"]
    assert [row["time"] for row in series] == [10.0, 100.0, 1000.0]
    radii = [row["radius"] for row in series]
    assert radii == sorted(radii)
    assert series[-1]["radius"] == pytest.approx(document["radius"], rel=1e-14)
    assert {"M", "K"} == set(series[0]["vertices"])
    assert main(["radial", "--case", "transition", "--times", "10,100"]) == 0
    out = capsys.readouterr().out
    assert "series" in out


def test_series_without_time_uses_the_last(capsys):
    parameters = builtin_case_parameters("viscosity")
    argv = [
        "--plane-strain-modulus", str(parameters["plane_strain_modulus"]),
        "--scaled-viscosity", str(parameters["scaled_viscosity"]),
        "--scaled-toughness", str(parameters["scaled_toughness"]),
        "--injection-rate", str(parameters["injection_rate"]),
        "--times", "10,1000",
    ]  # fmt: skip
    document = run_json(capsys, *argv)
    assert document["time"] == 1000.0
    assert f"{document['tau']:.4g}" == "0.1216"


def test_flags_override_case_and_case_file(capsys, tmp_path):
    # mu' 0.2 -> 0.01 turns the viscosity case into the transition case.
    document = run_json(capsys, "--case", "viscosity", "--scaled-viscosity", "0.01")
    assert f"{document['tau']:.4g}" == "217.5"
    path = tmp_path / "mine.toml"
    path.write_text(
        "[rock]\nyoungs_modulus = 4.55e9\npoisson_ratio = 0.3\ntoughness = 0.94e6\n"
        "[fluid]\nscaled_viscosity = 0.01\n[injection]\ninjection_rate = 0.01\ntime = 1000\n"
    )
    document = run_json(capsys, "--case", str(path))
    assert document["case"]["plane_strain_modulus"] == pytest.approx(5e9, rel=1e-12)
    assert document["case"]["name"] == str(path)
    assert document["practical_regime"] == "toughness"


def test_leak_off_case(capsys):
    document = run_json(capsys, "--case", "transition", "--leak-off", "1e-5")
    assert 0.0 < document["efficiency"] < 1.0
    assert document["leak_off_parameter"] > 0


def test_plot(capsys, tmp_path):
    path = tmp_path / "radial.png"
    assert main(["radial", "--case", "toughness", "--times", "10,1000", "--plot", str(path)]) == 0
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(path) in capsys.readouterr().out


FLAGS = {
    "--plane-strain-modulus": "20e9",
    "--scaled-viscosity": "0.2",
    "--scaled-toughness": "3e6",
    "--injection-rate": "0.01",
    "--time": "1000",
}


def flags(**changes):
    argv = []
    merged = {**FLAGS, **{f"--{k.replace('_', '-')}": v for k, v in changes.items()}}
    for flag, value in merged.items():
        if value is not None:
            argv += [flag, value]
    return argv


def test_flags_only(capsys):
    document = run_json(capsys, *flags())
    assert f"{document['tau']:.4g}" == "0.1216"


BAD = {
    "zero modulus": (flags(plane_strain_modulus="0"), "plane_strain_modulus"),
    "negative rate": (flags(injection_rate="-0.01"), "injection_rate"),
    "NaN viscosity": (flags(scaled_viscosity="nan"), "scaled_viscosity"),
    "inf toughness": (flags(scaled_toughness="inf"), "scaled_toughness"),
    "zero time": (flags(time="0"), "time"),
    "text value": (flags(time="soon"), "time"),
    "nu = 0.5": (flags(poisson_ratio="0.5"), "poisson_ratio"),
    "nu = -1": (flags(poisson_ratio="-1"), "poisson_ratio"),
    "nu = 0.7": (flags(poisson_ratio="0.7"), "poisson_ratio"),
    "missing rate": (flags(injection_rate=None), "injection_rate"),
    "missing toughness": (flags(scaled_toughness=None), "toughness"),
    "E and E' inconsistent": (flags(youngs_modulus="20e9"), "youngs_modulus"),
    "negative leak-off": (flags(leak_off="-1e-5"), "leak_off"),
    "negative confining stress": (flags(confining_stress="-1"), "confining_stress"),
    "unknown case": (["--case", "granite"], "case"),
    "times negative": (["--case", "viscosity", "--times", "1,-2"], "times"),
    "times text": (["--case", "viscosity", "--times", "a,b"], "times"),
    "times empty item": (["--case", "viscosity", "--times", "1,,2"], "times"),
    "times inf": (["--case", "viscosity", "--times", "inf"], "times"),
    "plot suffix": (["--case", "viscosity", "--plot", "radial.pdf"], "plot"),
    "plot directory": (["--case", "viscosity", "--plot", "/no/such/dir/r.png"], "plot"),
}


@pytest.mark.parametrize("label", sorted(BAD))
def test_bad_input_exits_2_with_one_line(capsys, label):
    argv, parameter = BAD[label]
    assert main(["radial", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err  # one line
    assert "Traceback" not in err
    assert err.startswith("toughcal: error:")
    assert parameter in err
    assert "must" in err or "required" in err  # the accepted range or the requirement


@pytest.mark.parametrize(
    ("text", "parameter"),
    [
        ("[rock\nyoungs_modulus = 1", "case"),
        ("[rock]\nyoungs_modulus = 'stiff'\n", "youngs_modulus"),
        ("[rock]\nmodulus = 1e10\n", "case"),
        ("[rock]\nyoungs_modulus = 1e10\nplane_strain_modulus = 5e10\n", "youngs_modulus"),
    ],
)
def test_bad_case_files(capsys, tmp_path, text, parameter):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    # The other parameters come as flags, so that the file's own fault is the only one.
    argv = ["radial", "--case", str(path)] + flags(plane_strain_modulus=None)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and parameter in err and "Traceback" not in err


def test_plot_cannot_be_written(capsys, tmp_path):
    target = tmp_path / "taken.png"
    target.mkdir()
    assert main(["radial", "--case", "viscosity", "--plot", str(target)]) == 2
    assert "plot" in capsys.readouterr().err


def test_json_is_strict(capsys):
    document = run_json(capsys, "--case", "toughness", "--times", "1,1000")
    text = json.dumps(document, allow_nan=False)  # no NaN/inf slipped through
    assert "NaN" not in text
    assert np.isfinite(document["transition_time"])
