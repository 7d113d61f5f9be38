"""Careless input gets a message that names the parameter and its range (issue 18 item 7)."""

from __future__ import annotations

import os

import pytest

from toughcal.cli import main


def _error(capsys) -> str:
    return capsys.readouterr().err


def test_minus_infinity_reaches_the_check_that_names_the_parameter(capsys):
    """argparse took "-inf" for a flag ("expected one argument"); now it is a value."""
    code = main(["grow", "--case", "toughness", "--toughness", "-inf", "--json"])
    assert code == 2
    assert "toughness = -inf" in _error(capsys)


@pytest.mark.parametrize("command", ["calibrate", "study"])
@pytest.mark.parametrize("workers", ["-1", str(4 * (os.cpu_count() or 1) + 1)])
def test_workers_are_bounded_by_four_per_cpu(command, workers, tmp_path, capsys):
    assert main([command, "--workers", workers, "--output", str(tmp_path / "out")]) == 2
    error = _error(capsys)
    assert f"workers = {workers}" in error and f"[0, {4 * (os.cpu_count() or 1)}]" in error
    assert not (tmp_path / "out").exists()


def test_an_element_larger_than_the_fracture_names_element_size(capsys):
    assert main(["grow", "--case", "toughness", "--element-size", "1e300", "--json"]) == 2
    error = _error(capsys)
    assert "element_size = 1e+300" in error and "R/d >= 3" in error


def test_a_csv_with_a_byte_order_mark_is_read(tmp_path, capsys):
    """A spreadsheet's UTF-8 CSV starts with a byte-order mark; the header must still read as
    element_id (before: "missing element_id")."""
    path = tmp_path / "mesh.csv"
    rows = ["element_id,x,y,area,x1,y1,x2,y2,x3,y3,x4,y4"]
    element = 0
    for i in range(-10, 11):
        for j in range(-10, 11):
            x0, y0 = i - 0.5, j - 0.5
            rows.append(
                f"{element},{i},{j},1,{x0},{y0},{x0 + 1},{y0},{x0 + 1},{y0 + 1},{x0},{y0 + 1}"
            )
            element += 1
    path.write_bytes(b"\xef\xbb\xbf" + ("\n".join(rows) + "\n").encode())
    output = tmp_path / "strength.csv"
    code = main(["strength", "--toughness", "1e6", "--mesh", str(path), "--output", str(output)])
    assert code == 0, _error(capsys)
    assert output.exists()


@pytest.mark.parametrize(
    ("arguments", "names"),
    [
        (["--time", "100", "--final-time", "200"], ("time", "--final-time")),
        (["--strength", "calibrated", "--strength-factor", "0.8"], ("strength_factor",)),
        (["--fluid", "--response", "direct"], ("response", "--fluid")),
        (["--fluid", "--batch-tolerance", "1e-3"], ("batch_tolerance", "--fluid")),
    ],
)
def test_conflicting_or_unused_grow_flags_are_refused_naming_both(arguments, names, capsys):
    """Issue 18 item 4: each was accepted silently (the second flag ignored, or recorded in the
    history while unused); now exit 2 before any work, naming both inputs."""
    assert main(["grow", "--case", "toughness", "--element-size", "4", *arguments]) == 2
    error = _error(capsys)
    for name in names:
        assert name in error


def test_domain_size_with_a_mesh_file_is_refused(tmp_path, capsys):
    path = tmp_path / "mesh.vtu"
    import meshio

    meshio.write(
        path,
        meshio.Mesh(
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [("triangle", [[0, 1, 2]])]
        ),
    )
    assert main(["grow", "--case", "toughness", "--mesh", str(path), "--domain-size", "50"]) == 2
    assert "domain_size" in _error(capsys)


def test_strength_output_without_a_mesh_file_is_refused(tmp_path, capsys):
    """Before: exit 0 and nothing written."""
    output = tmp_path / "s.csv"
    code = main(["strength", "--toughness", "1e6", "--element-size", "2", "--output", str(output)])
    assert code == 2
    assert "output" in _error(capsys) and not output.exists()


@pytest.mark.parametrize(
    "arguments",
    [
        ["grow", "--case", "toughness", "--element-size", "4", "--output", "{file}"],
        ["grow", "--fluid", "--case", "toughness", "--element-size", "4", "--output", "{file}"],
        ["study", "--output", "{file}"],
        ["calibrate", "--quick", "--output", "{file}"],
        ["report", "{history}", "--output", "{file}"],
        ["strength", "--case", "toughness", "--mesh", "{mesh}", "--output", "{directory}"],
        ["study", "--output", "/proc/toughcal-test"],
        ["calibrate", "--quick", "--output", "{directory}/out", "--store", "/proc/x/s.sqlite"],
    ],
)
def test_bad_output_paths_are_refused_before_any_work(arguments, tmp_path, capsys):
    """Issue 18 item 2: an output that is an existing file (or, for a file output, a
    directory), or that cannot be written, is refused at once with exit 2, naming it (before:
    the whole run, then a FileExistsError traceback)."""
    existing = tmp_path / "existing"
    existing.write_text("not a directory")
    values = {
        "file": str(existing),
        "directory": str(tmp_path),
        "history": str(tmp_path),
        "mesh": str(tmp_path / "missing.csv"),
    }
    filled = [argument.format(**values) for argument in arguments]
    assert main(filled) == 2
    error = _error(capsys)
    assert "output" in error or "store" in error
    assert "Traceback" not in error


def test_an_output_folder_holds_one_run(tmp_path, capsys):
    """Issue 18 item 3: a new run into DIR first removes the previous run's files (and the
    temporaries of a killed one), so a run killed early never sits beside an older summary;
    a second run into a folder that a live run holds is refused."""
    import fcntl

    output = tmp_path / "run"
    output.mkdir()
    for name in ("summary.json", "figure.png", ".history.npz.abc123.tmp"):
        (output / name).write_text("from an earlier run")
    with open(output / ".toughcal-run.lock", "a+") as held:  # a live run holds the folder
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        arguments = ["grow", "--case", "toughness", "--element-size", "8", "--output"]
        assert main([*arguments, str(output), "--quiet"]) == 2
        assert "another running" in _error(capsys)
        assert (output / "summary.json").read_text() == "from an earlier run"
    assert main([*arguments, str(output), "--quiet"]) == 0
    assert not (output / ".history.npz.abc123.tmp").exists()
    assert (output / "summary.json").read_text() != "from an earlier run"
