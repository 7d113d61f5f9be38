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


def _quad_mesh(path, *, hole: bool = False, tilt: float = 0.0, shift: float = 0.0) -> None:
    """A 21 x 21 grid of unit squares centred on the origin, written with meshio: ``hole``
    leaves out the 2 x 2 cells around the origin (the injection point), ``tilt`` puts it on
    the plane z = tilt x, ``shift`` moves it along global x (so that (0, 0) is off the mesh)."""
    import meshio
    import numpy as np

    n = 21
    ticks = np.arange(n + 1) - n / 2
    x, y = np.meshgrid(ticks, ticks, indexing="ij")
    points = np.c_[x.ravel() + shift, y.ravel(), tilt * x.ravel()]
    cells = []
    for i in range(n):
        for j in range(n):
            centre = (ticks[i] + 0.5, ticks[j] + 0.5)
            if hole and abs(centre[0]) < 1.5 and abs(centre[1]) < 1.5:
                continue
            first = i * (n + 1) + j
            cells.append([first, first + n + 1, first + n + 2, first + 1])
    meshio.write(path, meshio.Mesh(points, [("quad", np.array(cells))]))


@pytest.mark.parametrize("fluid", [False, True])
def test_a_hole_at_the_injection_point_is_named_as_such(fluid, tmp_path, capsys):
    """Issue 18 item 7: a mesh file with a hole where the fracture starts said
    "domain_size = 'mesh': must be larger than the initial broken disc"; domain_size is not even
    an input with a mesh file. Now: injection_point, in a hole of the mesh, and the file."""
    path = tmp_path / "hole.vtu"
    _quad_mesh(path, hole=True)
    arguments = ["grow", "--case", "toughness", "--mesh", str(path), "--json"]
    assert main(arguments + (["--fluid"] if fluid else [])) == 2
    error = _error(capsys)
    assert "injection_point = (0.0, 0.0)" in error and "in a hole of the mesh" in error
    assert str(path) in error and "domain_size" not in error


def test_a_tilted_plane_off_the_injection_point_shows_plain_numbers(tmp_path, capsys):
    """Issue 18 item 7: the message showed ``(np.float64(0.0), np.float64(0.0))``; now plain
    numbers, the word outside and the extent of the cells in the plane's coordinates."""
    path = tmp_path / "tilted.vtu"
    _quad_mesh(path, tilt=0.5, shift=500.0)
    assert main(["grow", "--case", "toughness", "--mesh", str(path), "--json"]) == 2
    error = _error(capsys)
    assert "np.float64" not in error and "injection_point = (0.0, 0.0)" in error
    assert "outside the mesh" in error and "cells span x [" in error


def test_input_errors_show_numpy_values_as_plain_numbers():
    import numpy as np

    from toughcal.validation import InputError

    error = InputError("point", (np.float64(0.0), np.int64(3)), "must be inside")
    assert str(error) == "point = (0.0, 3): must be inside"
    assert str(InputError("x", np.array([1.5, 2.0]), "bad")) == "x = [1.5, 2.0]: bad"


_INTERRUPT_DURING_IMPORTS = """
import sys
class Interrupt:  # Ctrl-C exactly while the growth modules load
    def find_spec(self, name, path=None, target=None):
        if name == "toughcal.growth.runner":
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupt())
from toughcal.cli import main  # what the console script does
sys.exit(main(["grow", "--case", "toughness"]))
"""


def test_ctrl_c_while_the_modules_load_prints_one_line():
    """Issue 18 item 7: a Ctrl-C in the first second (during the imports) printed a
    traceback; now one line and exit 130. Deterministic: the interrupt is raised by an import
    hook at a fixed module."""
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-c", _INTERRUPT_DURING_IMPORTS],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 130
    assert result.stderr == "toughcal: interrupted\n"


@pytest.mark.parametrize("delay", [0.2, 1.0])
def test_a_real_ctrl_c_in_the_first_second_exits_130_without_a_traceback(delay, tmp_path):
    """The same with a real SIGINT to the console script, early in its life: the imports
    take about 0.6 s here and the run (d = 0.5 m) about 9 s, so 0.2 s lands in the imports and
    1.0 s in the set-up or the growth (the default d = 2.09 m run now ends within 0.9 s, before
    the later signal)."""
    import signal
    import subprocess
    import sys
    import time

    from process_helpers import default_sigint

    process = subprocess.Popen(
        [sys.executable, "-m", "toughcal", "grow", "--case", "toughness", "--element-size", "0.5"]
        + ["--quiet", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        preexec_fn=default_sigint,
    )
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    _, error = process.communicate(timeout=120)
    assert process.returncode == 130, error
    assert "Traceback" not in error and error.count("\n") == 1, error


_TOUGHNESS_CASE = """
[rock]
plane_strain_modulus = 5e9
scaled_toughness = 3e6
[fluid]
scaled_viscosity = 0.01
[injection]
injection_rate = 0.01
time = 300
"""


def _grow_json(capsys, *arguments):
    import json

    code = main(["grow", "--json", "--quiet", *arguments])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out), captured.err


def test_case_file_mesh_and_strength_sections_are_read_and_flags_win(tmp_path, capsys):
    """Issue 18 item 4: ``[mesh] element_size = 8`` was ignored. Now [mesh] and [strength] set
    the flags of the same names; a flag given on the command line wins."""
    case = tmp_path / "case.toml"
    case.write_text(_TOUGHNESS_CASE + "[mesh]\nelement_size = 8\n[strength]\nfactor = 0.9\n")
    from_file, _ = _grow_json(capsys, "--case", str(case))
    flags, _ = _grow_json(
        capsys, "--case", "toughness", "--time", "300", "--element-size", "8",
        "--strength-factor", "0.9",
    )  # fmt: skip
    default_factor, _ = _grow_json(capsys, "--case", str(case), "--strength-factor", "1")
    assert from_file["element_size"] == 8.0
    # The same deterministic run either way: equal to the last bit.
    assert from_file["equivalent_radius"] == flags["equivalent_radius"]
    # and the factor was used: a = 1 instead of 0.9 breaks later, so the radius differs.
    assert default_factor["equivalent_radius"] != from_file["equivalent_radius"]
    finer, _ = _grow_json(capsys, "--case", str(case), "--element-size", "6")
    assert finer["element_size"] == 6.0


def test_a_case_file_mesh_path_is_relative_to_the_case_file(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "project"
    folder.mkdir()
    _quad_mesh(folder / "plane.vtu")
    case = folder / "case.toml"
    case.write_text(_TOUGHNESS_CASE + '[mesh]\nkind = "plane.vtu"\n')
    monkeypatch.chdir(tmp_path)  # not the case file's folder
    document, _ = _grow_json(capsys, "--case", str(case))
    assert document["element_size"] == pytest.approx(1.0, rel=1e-12)  # the unit-square mesh


@pytest.mark.parametrize(
    ("section", "key", "accepted"),
    [
        ("mesh", "element_sise = 8", "element_size"),
        ("strength", "strength_factor = 0.8", "factor"),
        ("mesh", 'element_size = "8"', "must be a number"),
        ("strength", 'rule = "uniformm"', "must be one of uniform, calibrated, corrected"),
        ("mesh", "injection_point = [1.0]", "[X, Y]"),
    ],
)
def test_unknown_or_malformed_case_file_model_keys_are_refused(
    section, key, accepted, tmp_path, capsys
):
    """Issue 18 item 4: any key was accepted in [mesh] and [strength]. Now an unknown key or a
    value its flag would refuse is exit 2, naming the file, the section and the key."""
    case = tmp_path / "case.toml"
    case.write_text(_TOUGHNESS_CASE + f"[{section}]\n{key}\n")
    assert main(["grow", "--case", str(case), "--json"]) == 2
    error = _error(capsys)
    assert str(case) in error and f"[{section}] {key.split(' =')[0]}" in error
    assert accepted in error and "Traceback" not in error


def test_conflicting_case_file_strength_keys_are_refused_naming_the_file(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(_TOUGHNESS_CASE + '[strength]\nrule = "calibrated"\nfactor = 0.8\n')
    assert main(["grow", "--case", str(case), "--json"]) == 2
    error = _error(capsys)
    assert "strength_factor" in error and f"[strength] factor of {case}" in error


def test_a_mesh_in_the_wrong_units_is_refused(tmp_path, capsys):
    """Issue 18 item 6: a mesh of 1e12 m cells gave radius errors of 1e10 and strengths of
    0.3 Pa with no word. Now R/d < 3 is refused for a mesh file too, naming it and its d."""
    import meshio

    path = tmp_path / "plane.vtu"
    _quad_mesh(path)
    mesh = meshio.read(path)
    meshio.write(path, meshio.Mesh(1e12 * mesh.points, mesh.cells))
    for model in ([], ["--fluid"]):
        assert main(["grow", "--case", "toughness", "--mesh", str(path), *model]) == 2
        error = _error(capsys)
        assert str(path) in error and "d = 1e+12 m" in error and "length unit" in error


def test_an_element_larger_than_the_fracture_is_refused_in_the_fluid_model(capsys):
    assert main(["grow", "--fluid", "--case", "toughness", "--element-size", "1e300"]) == 2
    error = _error(capsys)
    assert "element_size = 1e+300" in error and "R/d >= 3" in error


def test_a_coarse_fracture_is_warned_about(capsys):
    """Issue 18 item 6: R/d between 3 and 8 runs, with a warning naming R/d (here the K-vertex
    radius 25.79 m at 300 s over d = 4 m: 6.45); R/d = 12.9 gives none."""
    _, warned = _grow_json(capsys, "--case", "toughness", "--time", "300", "--element-size", "4")
    assert "warning: the fracture will be resolved by R/d = 6.45" in warned
    assert "R/d >= 8" in warned
    _, quiet = _grow_json(capsys, "--case", "toughness", "--time", "300", "--element-size", "2")
    assert "resolved by" not in quiet


@pytest.mark.parametrize("mesh_file", [False, True])
def test_a_fracture_that_would_outgrow_the_mesh_is_warned_about(mesh_file, tmp_path, capsys):
    """The final reference radius (25.79 m) beyond the mesh (a 40 m wide grid: 18 m from the
    source to its edge cells; the 21 m wide mesh file: 10 m) is warned about before the run
    ends at the boundary."""
    if mesh_file:
        path = tmp_path / "plane.vtu"
        _quad_mesh(path)
        mesh = ["--mesh", str(path)]
    else:
        mesh = ["--element-size", "4", "--domain-size", "40"]
    _, error = _grow_json(capsys, "--case", "toughness", "--time", "300", *mesh)
    assert "warning: the fracture would outgrow the mesh" in error
    assert ("enlarge --domain-size" in error) != mesh_file


def _export(tmp_path, capsys, *arguments):
    import json

    path = tmp_path / "plane.vtu"
    _quad_mesh(path)
    output = tmp_path / "out" / "s.csv"
    code = main(
        ["strength", "--case", "toughness", "--mesh", str(path), "--output", str(output)]
        + ["--json", *arguments]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return path, output, json.loads(captured.out)


@pytest.mark.parametrize("centring", [False, True])
def test_strength_exports_leave_out_the_centring_term_unless_asked(centring, tmp_path, capsys):
    """Issue 18 item 8: ``toughcal strength --mesh`` wrote the uniform-pressure model's centring
    term c(r) into the strengths for a user's code (0.68 at 3 d). Now it is off unless
    ``--centring``, and every file says which rule and options wrote it."""
    import json

    import numpy as np

    from toughcal.cases import build_case, builtin_case_parameters
    from toughcal.mesh.files import read_fracture_mesh
    from toughcal.strength.correction import corrected_strength
    from toughcal.strength.files import read_strength_field

    path, output, summary = _export(tmp_path, capsys, *(["--centring"] if centring else []))
    mesh, _ = read_fracture_mesh(path)
    rock = build_case(builtin_case_parameters("toughness")).rock
    # The CSV is read back as grow --strength-field reads it (the provenance lines are
    # comments): the strengths are the rule's to 1e-12 (written with repr, so in fact exact).
    written = read_strength_field(output, mesh)
    expected = corrected_strength(mesh, rock, (0.0, 0.0), centring=centring)
    np.testing.assert_allclose(written, expected, rtol=1e-12)
    other = corrected_strength(mesh, rock, (0.0, 0.0), centring=not centring)
    assert np.max(np.abs(written / other - 1.0)) > 0.05  # c(r) weakens the source cells by ~30 %
    assert summary["centring"] is centring
    state = "on" if centring else "off"
    line = f"centring term c(r) of the uniform-pressure model: {state}"
    texts = {
        "vtu": output.with_suffix(".vtu").read_text(errors="replace")[:2000],
        "script": (output.parent / "s_3dec.py").read_text(),
    }
    for name, text in texts.items():
        assert line in text, name
        assert "rule: corrected" in text and "ahead pressure: fracture" in text, name
    compile(texts["script"], "s_3dec.py", "exec")
    # The CSV stays a plain table (csv.DictReader, np.loadtxt, spreadsheets); its provenance
    # is the JSON written with it.
    provenance = json.loads((output.parent / "s_provenance.json").read_text())
    assert provenance["rule"] == "corrected" and provenance["centring"] is centring
    assert summary["outputs"]["provenance"] == str(output.parent / "s_provenance.json")
    assert np.loadtxt(output, delimiter=",", skiprows=1).shape[0] == mesh.n_cells


@pytest.mark.parametrize(
    "arguments",
    [
        ["--strength", "calibrated", "--centring"],
        ["--centring", "--rock-field", "{rock}"],
    ],
)
def test_strength_centring_where_it_is_not_used_is_refused(arguments, tmp_path, capsys):
    path = tmp_path / "plane.vtu"
    _quad_mesh(path)
    rock = tmp_path / "rock.csv"
    rows = ["element_id,x,y,toughness"]
    rows += [f"{j},{-10 + j // 21},{-10 + j % 21},{1e6 * (1 + (j % 2))}" for j in range(441)]
    rock.write_text("\n".join(rows) + "\n")
    filled = [argument.format(rock=rock) for argument in arguments]
    output = tmp_path / "s.csv"
    base = ["strength", "--case", "toughness", "--mesh", str(path), "--output", str(output)]
    assert main(base + filled) == 2
    error = _error(capsys)
    assert error.startswith("toughcal: error: centring = '--centring with") and not output.exists()
    assert main(["strength", "--toughness", "1e6", "--element-size", "2", "--centring"]) == 2
    assert "centring = '--centring with --mesh square'" in _error(capsys)


def test_grow_centring_is_on_for_uniform_pressure_and_off_for_the_fluid_model(capsys):
    """The uniform-pressure model's corrected strength keeps c(r) by default (it needs the
    anchor); --no-centring leaves it out (another run); the fluid-driven model has it off, and
    --centring with --fluid or with another rule is refused (not used)."""
    from toughcal.cli import build_parser
    from toughcal.cli.grow_fluid import hydraulic_spec_from_args

    common = ["--case", "toughness", "--time", "300", "--element-size", "2"]
    runs = {
        option: _grow_json(capsys, *common, "--strength", "corrected", *option)[0]
        for option in ((), ("--centring",), ("--no-centring",))
    }
    assert runs[()]["equivalent_radius"] == runs[("--centring",)]["equivalent_radius"]
    assert runs[()]["equivalent_radius"] != runs[("--no-centring",)]["equivalent_radius"]
    args = build_parser().parse_args(["grow", "--fluid", *common, "--strength", "corrected"])
    assert hydraulic_spec_from_args(args, 300.0).strength.centring is False
    for refused in (["--fluid", "--strength", "corrected", "--centring"], ["--centring"]):
        assert main(["grow", *common, *refused]) == 2
        assert "centring" in _error(capsys)
