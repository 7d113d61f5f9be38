"""Property-based tests: physics over the parameter space, and generated bad inputs.

Two kinds of property (hypothesis; profiles in conftest.py, example counts scaled by
``property_helpers.examples``):

* Physics: the reference solutions (K and M vertices, Dontsov with and without leak-off) and the
  tensile-strength growth model, over eight decades of each parameter around the paper's cases
  and over the whole supported range, return finite, physically ordered results, or an
  InputError naming the range they support.
* Fuzzing: generated case files (TOML), strength fields (CSV), mesh files and command lines,
  mostly malformed, go through ``toughcal.cli.main`` in-process. Every one must end with exit code
  0 (valid: strict JSON, finite numbers) or 2 (one line naming the parameter), never a traceback.
  The count of generated inputs is asserted per test and printed at the end of the session.
"""

from __future__ import annotations

import contextlib
import functools
import io
import itertools
import json
import math
import string
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from property_helpers import examples, record
from toughcal.cli import main

# --------------------------------------------------------------------------------------------
# Running the CLI in-process


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``toughcal.cli.main(argv)`` with stdout and stderr captured: (code, out, err).

    Any exception escaping ``main`` (a traceback for a user) propagates and fails the test.
    """
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _finite_numbers(document, path: str = "") -> None:
    """Every number in a JSON document is finite (strict JSON already refuses NaN/inf)."""
    if isinstance(document, dict):
        for key, value in document.items():
            _finite_numbers(value, f"{path}.{key}")
    elif isinstance(document, list):
        for index, value in enumerate(document):
            _finite_numbers(value, f"{path}[{index}]")
    elif isinstance(document, float):
        assert math.isfinite(document), path


def assert_clean_outcome(code: int, out: str, err: str, *, json_output: bool) -> str:
    """Exit 0 with valid output, or exit 2 with one line naming a parameter; never anything else.

    Returns "accepted" or "rejected".
    """
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1, err
        # `toughcal strength` refuses a negative pore-convention strength with its own note.
        assert lines[0].startswith(("toughcal: error: ", "toughcal: the honest tensile")), err
        assert "Traceback" not in err
        return "rejected"
    assert code == 0, (code, err)
    for line in err.splitlines():  # warnings only (e.g. the fracture reached the boundary)
        assert line.startswith("toughcal: warning: "), err
    if json_output:
        document = json.loads(out)
        _finite_numbers(document)
    return "accepted"


# --------------------------------------------------------------------------------------------
# Generated text: TOML values and documents

_BARE_KEY = set(string.ascii_letters + string.digits + "_-")


def _toml_key(key: str) -> str:
    return key if key and set(key) <= _BARE_KEY else json.dumps(key)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return value.isoformat()  # dates and times


def toml_text(document: dict) -> str:
    """A TOML document: top-level scalars first, then one [table] per dictionary."""
    lines = [
        f"{_toml_key(k)} = {_toml_value(v)}" for k, v in document.items() if not isinstance(v, dict)
    ]
    for name, table in document.items():
        if isinstance(table, dict):
            lines.append(f"[{_toml_key(name)}]")
            lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


#: The paper's toughness case as a case file (docs/physics.md section 1).
VALID_CASE = {
    "name": "fuzz",
    "rock": {
        "plane_strain_modulus": 5e9,
        "poisson_ratio": 0.3,
        "scaled_toughness": 3e6,
        "confining_stress": 20e6,
        "pore_pressure": 10e6,
    },
    "fluid": {"scaled_viscosity": 0.01, "leak_off": 0.0},
    "injection": {"injection_rate": 0.01, "time": 1000.0},
}
CASE_KEYS = {
    "rock": [
        "youngs_modulus",
        "plane_strain_modulus",
        "poisson_ratio",
        "toughness",
        "scaled_toughness",
        "confining_stress",
        "pore_pressure",
    ],
    "fluid": ["viscosity", "scaled_viscosity", "leak_off"],
    "injection": ["injection_rate", "time"],
}
ALL_KEYS = [key for keys in CASE_KEYS.values() for key in keys]
SECTION_NAMES = ["rock", "fluid", "injection", "mesh", "strength", "name", "Rock", "extra", ""]

# Leak-off values are drawn from a short list: every new positive value builds a Dontsov table
# (about 0.4 s), and the list keeps the cache warm. Everything else is drawn freely.
_LEAK_OFF_VALUES = [0.0, 1e-5, -1e-5, 1e-12, 1e3, float("nan"), "1e-5", True]

_odd_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e12, max_value=1e12),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(["1e400", "-1", "0", "nan", "5e9", "", " 3e6 ", "0x10", "1_000"]),
    st.datetimes(allow_imaginary=False),
    st.dates(),
    st.times(),
)
_physical = st.floats(min_value=-12, max_value=12).map(lambda e: 10.0**e)
toml_values = st.one_of(
    _physical,
    _odd_scalars,
    st.lists(_odd_scalars, max_size=3),
    st.dictionaries(st.sampled_from(["a", "time", "x y"]), _odd_scalars, max_size=2),
)


@st.composite
def case_documents(draw) -> dict:
    """A case document edited from the valid one: values replaced, keys dropped, moved, added,
    sections renamed or replaced by scalars."""
    document = json.loads(json.dumps(VALID_CASE))
    for _ in range(draw(st.integers(0, 4))):
        operation = draw(
            st.sampled_from(
                [
                    "replace",
                    "replace",
                    "replace",
                    "drop",
                    "move",
                    "add",
                    "section",
                    "scalar",
                    "pair",
                    "leak_off",
                ]
            )
        )
        section = draw(st.sampled_from(["rock", "fluid", "injection"]))
        table = document.get(section)
        if not isinstance(table, dict):
            continue
        if operation == "replace" and table:
            key = draw(st.sampled_from(sorted(table)))
            table[key] = draw(toml_values)
        elif operation == "drop" and table:
            table.pop(draw(st.sampled_from(sorted(table))))
        elif operation == "move" and table:
            key = draw(st.sampled_from(sorted(table)))
            other = draw(st.sampled_from(["rock", "fluid", "injection", "mesh", "strength"]))
            target = document.setdefault(other, {})
            if isinstance(target, dict):
                target[key] = table.pop(key)
        elif operation == "add":
            key = draw(st.one_of(st.sampled_from(ALL_KEYS), st.text(min_size=1, max_size=8)))
            table[key] = draw(toml_values)
        elif operation == "section":
            name = draw(st.sampled_from(SECTION_NAMES))
            document[name] = {draw(st.sampled_from(ALL_KEYS)): draw(toml_values)}
        elif operation == "scalar":
            document[draw(st.sampled_from(SECTION_NAMES))] = draw(_odd_scalars)
        elif operation == "pair":  # direct and scaled forms together, maybe inconsistent
            direct, scaled = draw(
                st.sampled_from(
                    [
                        ("youngs_modulus", "plane_strain_modulus"),
                        ("toughness", "scaled_toughness"),
                        ("viscosity", "scaled_viscosity"),
                    ]
                )
            )
            home = "fluid" if direct == "viscosity" else "rock"
            document.setdefault(home, {})
            if isinstance(document[home], dict):
                document[home][direct] = draw(_physical)
                document[home][scaled] = draw(_physical)
        elif operation == "leak_off":
            document.setdefault("fluid", {})
            if isinstance(document["fluid"], dict):
                document["fluid"]["leak_off"] = draw(st.sampled_from(_LEAK_OFF_VALUES))
    return document


_TEXT_NOISE = st.text(
    alphabet=st.sampled_from(list("[]{}=\"'#.,\n\t :-+eE0123456789_xn\\")), min_size=1, max_size=6
)


@st.composite
def mutated_text(draw, text: str) -> str:
    """``text`` with a few random insertions, deletions, truncations and duplicated lines."""
    for _ in range(draw(st.integers(1, 4))):
        operation = draw(st.sampled_from(["insert", "delete", "truncate", "duplicate"]))
        if not text:
            text = draw(_TEXT_NOISE)
            continue
        position = draw(st.integers(0, len(text) - 1))
        if operation == "insert":
            text = text[:position] + draw(_TEXT_NOISE) + text[position:]
        elif operation == "delete":
            text = text[:position] + text[position + draw(st.integers(1, 8)) :]
        elif operation == "truncate":
            text = text[:position]
        else:
            lines = text.splitlines()
            index = draw(st.integers(0, max(len(lines) - 1, 0)))
            text = "\n".join(lines[: index + 1] + lines[index:]) + "\n"
    return text


garbage_bytes = st.one_of(
    st.binary(max_size=200),
    st.text(max_size=200).map(lambda text: text.encode("utf-8", "surrogatepass")),
    st.sampled_from(
        [
            b"",
            b"\x00\x00",
            b"\xff\xfe[rock]",
            b"[rock]\nyoungs_modulus = \x00",
            "[rock]\nyoungs_modulus = 5e9 # \u00e9\u6f22".encode(),
            b'element_id,x,y,area,tensile_strength\n"' + b"9" * 200_000,
        ]
    ),
)


def _write(directory: Path, name: str, content: bytes | str) -> Path:
    path = directory / name
    path.write_bytes(
        content.encode("utf-8", "surrogatepass") if isinstance(content, str) else content
    )
    return path


# --------------------------------------------------------------------------------------------
# Fuzz: TOML case files through `toughcal radial --case FILE --json`

TOML_QUOTA = 600


def test_generated_case_files_never_give_a_traceback(tmp_path):
    """Case documents edited from a valid one, mutated TOML text and raw bytes: `toughcal radial
    --case FILE --json` exits 0 with finite JSON or 2 with one line naming the parameter."""
    outcomes = {"accepted": 0, "rejected": 0}
    valid_text = toml_text(VALID_CASE)
    contents = st.one_of(
        case_documents().map(toml_text),
        case_documents().map(toml_text),
        mutated_text(valid_text),
        garbage_bytes,
    )

    @settings(max_examples=examples(TOML_QUOTA))
    @given(content=contents)
    def check(content):
        path = _write(tmp_path, "case.toml", content)
        outcome = assert_clean_outcome(
            *run_cli(["radial", "--case", str(path), "--json"]), json_output=True
        )
        outcomes[outcome] += 1

    check()
    total = sum(outcomes.values())
    record("TOML case files", total)
    assert total >= examples(TOML_QUOTA)
    # The generator reaches both sides: valid documents are solved, broken ones refused.
    assert outcomes["accepted"] >= 0.05 * total and outcomes["rejected"] >= 0.3 * total, outcomes


# --------------------------------------------------------------------------------------------
# Fuzz: strength CSV files through `toughcal grow --strength-field FILE`

#: A small grow run (11 x 11 cells of 4 m; ~30 ms): what the strength field must fit. At 60 s
#: R = 13.5 m, R/d = 3.4 (below R/d = 3 a run is refused).
SMALL_GROW = [
    "grow",
    "--case",
    "toughness",
    "--element-size",
    "4",
    "--domain-size",
    "40",
    "--time",
    "60",
    "--json",
    "--quiet",
]
CSV_QUOTA = 500


def _small_grow_mesh():
    from toughcal.cases import build_case, builtin_case_parameters
    from toughcal.growth.runner import ToughnessRunSpec, resolve_run_spec
    from toughcal.mesh.factory import MeshSpec, build_mesh

    case = build_case({**builtin_case_parameters("toughness"), "time": 60.0})
    spec = resolve_run_spec(
        case, ToughnessRunSpec(mesh=MeshSpec(kind="square", element_size=4.0, domain_size=40.0))
    )
    return case, build_mesh(spec.mesh)


_csv_tokens = st.one_of(
    st.sampled_from(
        [
            "",
            "nan",
            "inf",
            "-inf",
            "1e400",
            "-1",
            "0",
            "abc",
            "1,2",
            '"',
            "0x1f",
            "1e-400",
            "12.5",
            " 7 ",
            "1_0",
            "\x00",
            "\u00e9",
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**20), 10**20).map(str),
    st.text(max_size=6),
)


@st.composite
def strength_csv_texts(draw, valid_text: str) -> str:
    """A strength CSV edited from a valid one, row by row (cells replaced, rows dropped,
    duplicated or shuffled, columns dropped, swapped or added, the header edited)."""
    rows = [line.split(",") for line in valid_text.splitlines()]
    for _ in range(draw(st.integers(1, 4))):
        operation = draw(
            st.sampled_from(
                [
                    "cell",
                    "cell",
                    "cell",
                    "drop_row",
                    "duplicate_row",
                    "swap_rows",
                    "drop_column",
                    "swap_columns",
                    "add_column",
                    "header",
                    "blank",
                    "shift",
                ]
            )
        )
        row = draw(st.integers(0, len(rows) - 1)) if rows else 0
        if not rows:
            rows = [[draw(_csv_tokens)]]
        elif operation == "cell" and rows[row]:
            column = draw(st.integers(0, len(rows[row]) - 1))
            rows[row][column] = draw(_csv_tokens)
        elif operation == "drop_row":
            rows.pop(row)
        elif operation == "duplicate_row":
            rows.insert(row, list(rows[row]))
        elif operation == "swap_rows":
            other = draw(st.integers(0, len(rows) - 1))
            rows[row], rows[other] = rows[other], rows[row]
        elif operation == "drop_column" and rows[0]:
            column = draw(st.integers(0, len(rows[0]) - 1))
            rows = [[cell for index, cell in enumerate(r) if index != column] for r in rows]
        elif operation == "swap_columns" and len(rows[0]) > 1:
            a, b = draw(st.integers(0, len(rows[0]) - 1)), draw(st.integers(0, len(rows[0]) - 1))
            rows = [r[:] for r in rows]
            for r in rows:
                if max(a, b) < len(r):
                    r[a], r[b] = r[b], r[a]
        elif operation == "add_column":
            rows = [r + [draw(_csv_tokens)] for r in rows]
        elif operation == "header":
            rows[0] = draw(
                st.lists(
                    st.sampled_from(
                        ["element_id", "x", "y", "area", "tensile_strength", "id", "", " x "]
                    ),
                    max_size=7,
                )
            )
        elif operation == "blank":
            rows.insert(row, [])
        elif operation == "shift":  # a small change of a position or an area
            if row > 0 and len(rows[row]) >= 4:
                column = draw(st.integers(1, 3))
                try:
                    value = float(rows[row][column])
                except ValueError:
                    continue
                rows[row][column] = repr(value * (1 + draw(st.floats(-1e-2, 1e-2))) + 1e-9)
    return "\n".join(",".join(r) for r in rows) + "\n"


def test_generated_strength_fields_never_give_a_traceback(tmp_path):
    """Strength CSVs edited from a valid one, mutated text and raw bytes: `toughcal grow
    --strength-field FILE` runs (valid field) or exits 2 naming the file, line and column."""
    from toughcal.strength.files import strength_csv_text
    from toughcal.strength.rules import uniform_strength

    case, mesh = _small_grow_mesh()
    strength = uniform_strength(mesh, case.rock.toughness, 1.0)
    valid_text = strength_csv_text(mesh, strength)
    outcomes = {"accepted": 0, "rejected": 0}
    contents = st.one_of(
        strength_csv_texts(valid_text),
        strength_csv_texts(valid_text),
        strength_csv_texts(valid_text),
        mutated_text(valid_text),
        garbage_bytes,
    )
    code, out, err = run_cli([*SMALL_GROW])
    reference = json.loads(out)

    @settings(max_examples=examples(CSV_QUOTA))
    @given(content=contents)
    def check(content):
        path = _write(tmp_path, "field.csv", content)
        code, out, err = run_cli([*SMALL_GROW, "--strength-field", str(path)])
        outcome = assert_clean_outcome(code, out, err, json_output=True)
        outcomes[outcome] += 1
        if outcome == "rejected":
            assert "strength_field" in err, err  # the message names the file
        elif content == valid_text:  # the field of the uniform rule gives the rule's run
            assert json.loads(out)["broken_elements"] == reference["broken_elements"]

    check()
    total = sum(outcomes.values())
    record("strength CSV files", total)
    assert total >= examples(CSV_QUOTA)
    assert outcomes["accepted"] >= 0.02 * total and outcomes["rejected"] >= 0.3 * total, outcomes


# --------------------------------------------------------------------------------------------
# Fuzz: mesh files through `toughcal grow --mesh FILE`

MESH_QUOTA = 300
MESH_GROW = ["grow", "--case", "toughness", "--time", "30", "--json", "--quiet"]


def _obj_text(points: np.ndarray, faces: list[list[int]]) -> str:
    """Wavefront OBJ (1-based face indices), the simplest text format meshio reads."""
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in points]
    lines += ["f " + " ".join(str(index + 1) for index in face) for face in faces]
    return "\n".join(lines) + "\n"


def _valid_mesh_arrays():
    _, mesh = _small_grow_mesh()
    points = np.column_stack([mesh.vertices, np.zeros(mesh.n_vertices)])
    return points, [list(row) for row in mesh.cells]


_coordinates = st.one_of(
    st.floats(-60.0, 60.0),
    st.sampled_from([0.0, float("nan"), float("inf"), 1e300, -1e60, 1e-300, 22.0]),
)


@st.composite
def mesh_files(draw, points: np.ndarray, faces: list[list[int]]) -> tuple[str, bytes]:
    """(suffix, content): the valid grid edited (vertices moved, made non-finite, lifted out
    of plane; faces dropped, duplicated, reversed, re-indexed out of range, shortened), written
    as OBJ or by meshio as VTU/VTK with some cells of other types; or garbage bytes."""
    kind = draw(st.sampled_from(["obj", "obj", "obj", "meshio", "garbage", "text"]))
    if kind == "garbage":
        return draw(st.sampled_from([".obj", ".vtu", ".vtk", ".msh", ".stl", ".csv"])), draw(
            garbage_bytes
        )
    points = points.copy()
    faces = [list(face) for face in faces]
    for _ in range(draw(st.integers(0, 4))):
        operation = draw(
            st.sampled_from(
                [
                    "move",
                    "move",
                    "lift",
                    "drop",
                    "duplicate",
                    "reverse",
                    "index",
                    "shorten",
                    "scale",
                    "add_point",
                ]
            )
        )
        if operation == "move":
            index = draw(st.integers(0, len(points) - 1))
            points[index, draw(st.integers(0, 1))] = draw(_coordinates)
        elif operation == "lift":
            points[draw(st.integers(0, len(points) - 1)), 2] = draw(st.floats(-5.0, 5.0))
        elif operation == "drop" and len(faces) > 1:
            faces.pop(draw(st.integers(0, len(faces) - 1)))
        elif operation == "duplicate":
            faces.append(list(faces[draw(st.integers(0, len(faces) - 1))]))
        elif operation == "reverse":
            index = draw(st.integers(0, len(faces) - 1))
            faces[index] = faces[index][::-1]
        elif operation == "index":
            face = faces[draw(st.integers(0, len(faces) - 1))]
            face[draw(st.integers(0, len(face) - 1))] = draw(st.integers(-3, len(points) + 3))
        elif operation == "shorten":
            index = draw(st.integers(0, len(faces) - 1))
            faces[index] = faces[index][: draw(st.integers(1, 3))]
        elif operation == "scale":
            with np.errstate(over="ignore"):  # 1e300 * 1e60 -> inf: refused by the reader
                points = points * draw(st.sampled_from([1e-60, 1e-3, 1e3, 1e60, -1.0]))
        else:
            points = np.vstack([points, [draw(_coordinates), draw(_coordinates), 0.0]])
    if kind == "obj":
        return ".obj", _obj_text(points, faces).encode()
    if kind == "text":
        return ".obj", draw(mutated_text(_obj_text(points, faces))).encode("utf-8", "surrogatepass")
    import meshio

    blocks = []
    quads = [face for face in faces if len(face) == 4 and all(0 <= i < len(points) for i in face)]
    if quads:
        blocks.append(("quad", np.array(quads)))
    extra = draw(st.sampled_from([None, "line", "triangle", "tetra", "vertex"]))
    if extra is not None:
        size = {"line": 2, "triangle": 3, "tetra": 4, "vertex": 1}[extra]
        blocks.append((extra, np.arange(size).reshape(1, size) % max(len(points), 1)))
    suffix = draw(st.sampled_from([".vtu", ".vtk"]))
    buffer = io.BytesIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            meshio.write_points_cells(buffer, points, blocks, file_format=suffix[1:])
        except Exception:  # meshio refuses some arrays; then the file is what it wrote so far
            pass
    return suffix, buffer.getvalue()


def _csv_mesh_text(points: np.ndarray, faces: list[list[int]]) -> str:
    """The element-table CSV layout of toughcal.mesh.files (2-D corners)."""
    lines = ["element_id,x,y,area," + ",".join(f"x{k},y{k}" for k in range(1, 5))]
    for index, face in enumerate(faces):
        corners = points[face, :2]
        x, y = corners[:, 0], corners[:, 1]
        cross = x * np.roll(y, -1) - np.roll(x, -1) * y
        area = 0.5 * cross.sum()
        cx = ((x + np.roll(x, -1)) * cross).sum() / (6 * area)
        cy = ((y + np.roll(y, -1)) * cross).sum() / (6 * area)
        values = [index, cx, cy, area, *corners.ravel()]
        lines.append(",".join(repr(float(v)) if i else str(v) for i, v in enumerate(values)))
    return "\n".join(lines) + "\n"


def test_generated_mesh_files_never_give_a_traceback(tmp_path):
    """Mesh files edited from a valid grid (OBJ, VTU, VTK, toughcal's element-table CSV) and
    garbage: `toughcal grow --mesh FILE` runs (valid mesh) or exits 2 naming the mesh file,
    cell or vertex; one in four goes through `toughcal strength --mesh FILE` (the export)."""
    points, faces = _valid_mesh_arrays()
    csv_text = _csv_mesh_text(points, faces)
    outcomes = {"accepted": 0, "rejected": 0}
    files = st.one_of(
        mesh_files(points, faces),
        mesh_files(points, faces),
        strength_csv_texts(csv_text).map(lambda text: (".csv", text.encode())),
    )
    export = [
        "strength",
        "--case",
        "toughness",
        "--strength",
        "calibrated",
        "--json",
        "--output",
        str(tmp_path / "out" / "strength.csv"),
    ]

    @settings(max_examples=examples(MESH_QUOTA))
    @given(file=files, through_export=st.integers(0, 3).map(lambda draw: draw == 0))
    def check(file, through_export):
        suffix, content = file
        path = _write(tmp_path, f"mesh{suffix}", content)
        command = (
            [*export, "--mesh", str(path)] if through_export else [*MESH_GROW, "--mesh", str(path)]
        )
        code, out, err = run_cli(command)
        outcomes[assert_clean_outcome(code, out, err, json_output=True)] += 1

    check()
    total = sum(outcomes.values())
    record("mesh files", total)
    assert total >= examples(MESH_QUOTA)
    assert outcomes["accepted"] >= 0.02 * total and outcomes["rejected"] >= 0.3 * total, outcomes


# --------------------------------------------------------------------------------------------
# Fuzz: command lines of radial, grow and strength

COMMAND_LINE_QUOTA = 400
_BAD_TOKENS = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "abc",
    "",
    "1e400",
    "1e-60",
    "1e60",
    "-0",
    "1,2",
    "0x10",
    "--json",
]
_CASE_TOKENS = {
    "--case": ["toughness", "viscosity", "transition", "paper", "/nonexistent.toml"],
    "--youngs-modulus": ["5e9", "1e101"],
    "--plane-strain-modulus": ["5e9", "2e10"],
    "--poisson-ratio": ["0.3", "0.5", "-1", "0.4999", "-0.99"],
    "--toughness": ["1e6", "1e-101"],
    "--scaled-toughness": ["3e6", "1e7"],
    "--viscosity": ["1e-3", "1e3"],
    "--scaled-viscosity": ["0.01", "0.2"],
    "--leak-off": ["0", "1e-5", "-1e-5"],
    "--injection-rate": ["0.01", "1e-5"],
    "--time": ["30", "10", "1e-30", "1e101"],
    "--confining-stress": ["20e6", "0", "1e9"],
    "--pore-pressure": ["10e6", "0", "30e6"],
}
_GROW_TOKENS = {
    **_CASE_TOKENS,
    "--final-time": ["30", "5"],
    "--final-radius": ["10", "0.1", "1e60"],
    "--ahead-pressure": ["fracture", "pore", "both"],
    "--mesh": ["square", "rotated", "perturbed", "triangles", "polygons", "hexagons"],
    "--element-size": ["4", "6"],
    "--domain-size": ["40", "60", "20"],
    "--rotation": ["30", "720"],
    "--perturbation": ["0.1", "0.5"],
    "--seed": ["0", "3", "-2", "1.5"],
    "--injection-point": ["0,0", "4,4", "1;2", "nan,0", "0,1e60", "100,100", "1,2,3"],
    "--strength": ["uniform", "calibrated", "corrected", "none"],
    "--strength-factor": ["0.9", "1.2"],
    "--strength-field": ["/nonexistent.csv"],
    "--response": ["auto", "direct", "iterative", "sparse"],
}
_RADIAL_TOKENS = {**_CASE_TOKENS, "--times": ["10,100", "0,1", "a,b", "1e101", ",", "5,5"]}
_STRENGTH_TOKENS = {
    **_CASE_TOKENS,
    "--element-size": ["2", "0.5"],
    "--fracture-radius": ["40", "1", "1e60"],
    "--mesh": ["square", "triangles", "polygons", "perturbed", "hexagons"],
    "--ahead-pressure": ["fracture", "pore"],
    "--strength": ["calibrated", "corrected"],
    "--relation": ["/nonexistent.json"],
}
COMMANDS = {
    "radial": (["radial", "--case", "toughness", "--json"], _RADIAL_TOKENS),
    "grow": ([*SMALL_GROW], _GROW_TOKENS),
    "strength": (
        ["strength", "--case", "toughness", "--element-size", "2", "--json"],
        _STRENGTH_TOKENS,
    ),
}


@st.composite
def command_lines(draw) -> list[str]:
    """A subcommand's small valid command line with one to four flags set to values that are
    valid, malformed or out of range."""
    command = draw(st.sampled_from(sorted(COMMANDS)))
    base, tokens = COMMANDS[command]
    argv = list(base)
    for flag in draw(st.lists(st.sampled_from(sorted(tokens)), min_size=1, max_size=4)):
        value = draw(st.one_of(st.sampled_from(tokens[flag]), st.sampled_from(_BAD_TOKENS)))
        argv += [flag, value] if not value.startswith("--") else [flag]
    return argv


def test_generated_command_lines_never_give_a_traceback():
    """Flags of `radial`, `grow` and `strength` with valid, malformed and out-of-range values:
    exit 0 with finite JSON, or 2 with one line."""
    outcomes = {"accepted": 0, "rejected": 0}

    @settings(max_examples=examples(COMMAND_LINE_QUOTA))
    @given(argv=command_lines())
    def check(argv):
        outcomes[assert_clean_outcome(*run_cli(argv), json_output=True)] += 1

    check()
    total = sum(outcomes.values())
    record("command lines", total)
    assert total >= examples(COMMAND_LINE_QUOTA)
    assert outcomes["accepted"] >= 0.05 * total and outcomes["rejected"] >= 0.3 * total, outcomes


# --------------------------------------------------------------------------------------------
# Physics: the reference solutions over the parameter space

#: The paper's toughness case (docs/physics.md section 1): the centre of the eight decades.
PAPER = {
    "plane_strain_modulus": 5e9,
    "scaled_toughness": 3e6,
    "scaled_viscosity": 0.01,
    "injection_rate": 0.01,
    "time": 1000.0,
}


def _decades(centre: float, half_width: float = 4.0):
    """Log-uniform values over ``2 * half_width`` decades around ``centre``."""
    return st.floats(-half_width, half_width).map(lambda exponent: centre * 10.0**exponent)


def _times(centre: float = 1000.0):
    """Three distinct increasing times within eight decades of ``centre``."""
    return (
        st.lists(_decades(centre), min_size=3, max_size=3, unique=True)
        .map(sorted)
        .filter(lambda t: t[1] > t[0] * (1 + 1e-9) and t[2] > t[1] * (1 + 1e-9))
    )


def _case(parameters: dict):
    from toughcal.cases import build_case

    return build_case({"poisson_ratio": 0.0, **parameters})


@functools.cache
def _graded_rule(nodes: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre on rho = 1 - (1 - u)^2, graded to the tip where w ~ (1 - rho)^delta."""
    x, weights = np.polynomial.legendre.leggauss(nodes)
    u = 0.5 * (x + 1.0)
    return 1.0 - (1.0 - u) ** 2, 0.5 * weights * 2.0 * (1.0 - u)


def _stored_volume(solution, times: np.ndarray) -> np.ndarray:
    """2 pi R^2 Int_0^1 w(rho) rho drho (quadrature error ~1e-14 for these profiles)."""
    rho, weights = _graded_rule()
    profile = solution.opening(times, rho)
    return 2.0 * math.pi * solution.radius(times) ** 2 * (profile @ (weights * rho))


def _check_solution(
    solution, times: np.ndarray, *, efficiency_one: bool, alpha_range, volume_tolerance: float
) -> None:
    """Finite, positive, increasing; opening profile >= 0, non-increasing, 0 at the front;
    volume balance V = eta Q0 t."""
    state = solution.state(times)
    for name in (
        "radius",
        "opening_at_injection",
        "net_pressure_at_injection",
        "front_velocity",
        "efficiency",
        "alpha",
    ):
        values = getattr(state, name)
        assert np.all(np.isfinite(values)) and np.all(values > 0), (name, values)
    assert np.all(np.diff(state.radius) > 0)  # the fracture grows
    assert np.all(np.diff(state.opening_at_injection) > 0)  # and opens at the well
    assert np.all(state.efficiency <= 1.0 + 1e-12)
    if efficiency_one:
        np.testing.assert_allclose(state.efficiency, 1.0, rtol=1e-12)
    else:
        assert np.all(np.diff(state.efficiency) <= 1e-12)  # leak-off only takes fluid away
    low, high = alpha_range
    assert np.all(state.alpha >= low - 1e-9) and np.all(state.alpha <= high + 1e-9), state.alpha
    rho = np.linspace(0.0, 1.0, 101)
    profile = solution.opening(times, rho)
    assert np.all(np.isfinite(profile)) and np.all(profile >= 0.0)
    assert np.all(np.diff(profile, axis=1) <= 1e-12 * profile[:, :1])  # widest at the well
    assert np.all(profile[:, -1] == 0.0)  # closed at the front
    np.testing.assert_allclose(profile[:, 0], state.opening_at_injection, rtol=1e-12)
    balance = _stored_volume(solution, times) / (state.efficiency * solution.injection_rate * times)
    assert np.all(np.abs(balance - 1.0) < volume_tolerance), balance - 1.0


@settings(max_examples=examples(150))
@given(
    modulus=_decades(PAPER["plane_strain_modulus"]),
    toughness=_decades(PAPER["scaled_toughness"]),
    viscosity=_decades(PAPER["scaled_viscosity"]),
    rate=_decades(PAPER["injection_rate"]),
    times=_times(),
)
def test_reference_solutions_are_finite_and_ordered_over_eight_decades(
    modulus, toughness, viscosity, rate, times
):
    """K and M vertices and Dontsov (no leak-off), E', K', mu', Q0 and t each over eight decades
    around the paper's toughness case.

    Volume balance (2 pi R^2 Int w rho drho = Q0 t): K vertex and Dontsov are exact identities
    of their profiles, checked to 1e-10 (quadrature ~1e-14); the M vertex's published
    coefficients have four digits, so 5e-4 (measured 1.05e-4). Dontsov lies below both vertex
    radii (each vertex neglects one of the two dissipations, so its fracture runs further:
    R <= min(R_M, R_K) to 1e-9) and above half of the smaller (measured minimum 0.92 over
    tau = 1e-40..1e40); it is within 0.1% of the K vertex for tau >= 1e9 and of 0.6944 L_m for
    tau <= 1e-9 (docs/physics.md section 6), and alpha = d ln R / d ln t stays in [2/5, 4/9].
    """
    from toughcal.materials import dimensionless_time
    from toughcal.reference.radial import DontsovSolution, KVertex, MVertex

    case = _case(
        {
            "plane_strain_modulus": modulus,
            "scaled_toughness": toughness,
            "scaled_viscosity": viscosity,
            "injection_rate": rate,
            "time": times[-1],
        }
    )
    t = np.asarray(times)
    k_vertex, m_vertex, dontsov = KVertex(case), MVertex(case), DontsovSolution(case)
    _check_solution(
        k_vertex, t, efficiency_one=True, alpha_range=(0.4, 0.4), volume_tolerance=1e-10
    )
    _check_solution(
        m_vertex, t, efficiency_one=True, alpha_range=(4 / 9, 4 / 9), volume_tolerance=5e-4
    )
    _check_solution(
        dontsov, t, efficiency_one=True, alpha_range=(0.4, 4 / 9), volume_tolerance=1e-10
    )
    radius, r_k, r_m = dontsov.radius(t), k_vertex.radius(t), m_vertex.radius(t)
    smaller = np.minimum(r_k, r_m)
    assert np.all(radius <= smaller * (1 + 1e-9))
    assert np.all(radius >= 0.5 * smaller)
    for index, time in enumerate(t):
        tau = dimensionless_time(case, float(time))
        if tau >= 1e9:
            assert abs(radius[index] / r_k[index] - 1) < 1e-3
        if tau <= 1e-9:
            assert abs(radius[index] / (r_m[index] * 0.6944 / 0.6955) - 1) < 1e-3


@settings(max_examples=examples(30))
@given(
    modulus=_decades(PAPER["plane_strain_modulus"]),
    toughness=_decades(PAPER["scaled_toughness"]),
    viscosity=_decades(PAPER["scaled_viscosity"]),
    rate=_decades(PAPER["injection_rate"]),
    leak_off=_decades(1e-5),
    times=_times(),
)
def test_dontsov_with_leak_off_is_finite_and_ordered_or_names_its_range(
    modulus, toughness, viscosity, rate, leak_off, times
):
    """Dontsov with Carter leak-off, every parameter (C' too) over eight decades: either an
    InputError naming leak_off and the phi range the solver supports, or a solution that is
    finite and ordered (efficiency in (0, 1], non-increasing; alpha in [1/4, 4/9]; volume
    balance V = eta Q0 t to 1e-10, an identity of the profile and the leak-off volume), below
    the three vertex radii (M, K and the leak-off vertex, each of which neglects a sink of
    energy or fluid: R <= min(R_M, R_K, R~) to 1e-9) and above half of the smallest (measured
    minimum 0.72)."""
    from toughcal.reference.radial import (
        DontsovSolution,
        KVertex,
        MVertex,
        leak_off_vertex_radius,
    )
    from toughcal.validation import InputError

    case = _case(
        {
            "plane_strain_modulus": modulus,
            "scaled_toughness": toughness,
            "scaled_viscosity": viscosity,
            "injection_rate": rate,
            "time": times[-1],
            "leak_off": leak_off / 2,
        }
    )
    try:
        dontsov = DontsovSolution(case)
    except InputError as error:
        assert error.parameter == "leak_off" and "1e-130..1e130" in str(error)
        return
    t = np.asarray(times)
    _check_solution(
        dontsov, t, efficiency_one=False, alpha_range=(0.25, 4 / 9), volume_tolerance=1e-10
    )
    smallest = np.minimum.reduce(
        [KVertex(case).radius(t), MVertex(case).radius(t), leak_off_vertex_radius(case, t)]
    )
    radius = dontsov.radius(t)
    assert np.all(radius <= smallest * (1 + 1e-9)) and np.all(radius >= 0.5 * smallest)


_inside = st.floats(-100.0, 100.0).map(lambda exponent: 10.0**exponent)
_anywhere = st.one_of(  # three in four draws inside the supported range, the rest at its edges
    _inside,
    _inside,
    _inside,
    st.sampled_from([1e-100, 1e100, 9.99e-101, 1.01e100, 5e-324, 1.7e308, 1e-120, 1e120]),
)


@settings(max_examples=examples(300))
@given(modulus=_anywhere, toughness=_anywhere, viscosity=_anywhere, rate=_anywhere, time=_anywhere)
def test_reference_solutions_cover_the_supported_range_or_name_it(
    modulus, toughness, viscosity, rate, time
):
    """Anywhere in (and just beyond) the supported 1e-100..1e100 of every parameter: the three
    solutions give finite positive radius, opening, pressure and velocity with R_D <=
    min(R_M, R_K), or an InputError naming the parameter and the range."""
    from toughcal.reference.radial import DontsovSolution, KVertex, MVertex
    from toughcal.validation import InputError

    try:
        case = _case(
            {
                "plane_strain_modulus": modulus,
                "scaled_toughness": toughness,
                "scaled_viscosity": viscosity,
                "injection_rate": rate,
                "time": time,
            }
        )
        solutions = [KVertex(case), MVertex(case), DontsovSolution(case)]
    except InputError as error:
        text = str(error)
        assert error.parameter in (
            "plane_strain_modulus",
            "scaled_toughness",
            "toughness",
            "scaled_viscosity",
            "viscosity",
            "injection_rate",
            "time",
        )
        assert "[1e-100, 1e+100]" in text or "finite" in text or "> 0" in text, text
        supported = all(
            1e-100 <= value <= 1e100 for value in (modulus, toughness, viscosity, rate, time)
        )
        assert not supported or "finite" in text or "> 0" in text, text
        return
    times = np.array([time * 1e-3, time, time * 1e3])  # evaluation beyond the case's time too
    states = [solution.state(times) for solution in solutions]
    for state in states:
        for name in (
            "radius",
            "opening_at_injection",
            "net_pressure_at_injection",
            "front_velocity",
        ):
            value = getattr(state, name)
            assert np.all(np.isfinite(value)) and np.all(value > 0), (name, value)
    k_state, m_state, dontsov_state = states
    assert np.all(dontsov_state.radius <= np.minimum(k_state.radius, m_state.radius) * (1 + 1e-9))
    assert np.all(np.diff(dontsov_state.radius) > 0)


# --------------------------------------------------------------------------------------------
# Physics: the tensile-strength growth model over the parameter space


@functools.cache
def _dimensionless_growth(resolution: int) -> tuple[int, float, float]:
    """(broken cells, R_eq/R_K, p_net/p_K) of the paper's toughness case at t = 1000 s with
    d = R_K(t)/resolution: the numbers every scaled case must reproduce."""
    summary = _growth_summary(PAPER, resolution, "fracture")[1]
    return (
        summary["broken_elements"],
        summary["equivalent_radius"] / summary["reference_radius"],
        summary["net_pressure"] / summary["reference_net_pressure"],
    )


def _growth_summary(parameters: dict, resolution: int, convention: str, **rock):
    from toughcal.growth.runner import ToughnessRunSpec, run_toughness, toughness_summary
    from toughcal.mesh.factory import MeshSpec
    from toughcal.reference.radial import KVertex

    case = _case({**parameters, **rock})
    element_size = float(KVertex(case).radius(case.time)) / resolution
    spec = ToughnessRunSpec(
        mesh=MeshSpec(kind="square", element_size=element_size), ahead_pressure=convention
    )
    history = run_toughness(case, spec)
    return history, toughness_summary(history, case)


def _check_history(history) -> None:
    """A growth history is finite and ordered: events in time, volume = Q0 t, the broken set
    only grows, breaks at positive net pressure, openings >= 0 and only where broken."""
    for name in (
        "event_volume",
        "event_time",
        "event_net_pressure",
        "event_net_pressure_after",
        "break_net_pressure",
        "snapshot_openings",
        "tensile_strength",
    ):
        assert np.all(np.isfinite(getattr(history, name))), name
    assert np.all(np.diff(history.event_time) >= 0.0)
    assert np.all(np.diff(history.event_broken_count) > 0)
    assert np.all(np.diff(history.event_equivalent_radius()) > 0)
    assert np.all(history.event_net_pressure[1:] > 0.0)
    # A break lowers the pressure at the same volume (the fracture got more compliant).
    assert np.all(
        history.event_net_pressure_after[1:] <= history.event_net_pressure[1:] * (1 + 1e-9)
    )
    assert history.final_net_pressure > 0 and math.isfinite(history.final_equivalent_radius)
    openings = history.snapshot_openings[-1]
    broken = history.broken_mask()
    assert np.all(openings[broken] > 0.0) and np.all(openings[~broken] == 0.0)


@settings(max_examples=examples(80))
@given(
    modulus=_decades(PAPER["plane_strain_modulus"]),
    toughness=_decades(PAPER["scaled_toughness"]),
    rate=_decades(PAPER["injection_rate"]),
    time=_decades(PAPER["time"]),
    resolution=st.sampled_from([6, 8, 10]),
)
def test_growth_is_finite_ordered_and_scale_free_over_eight_decades(
    modulus, toughness, rate, time, resolution
):
    """The uniform-pressure tensile-strength model (a = 1, fracture convention), E', K', Q0 and t
    each over eight decades, d = R_K(t)/resolution: a finite, ordered history, and the same
    dimensionless result as the paper's case. The model has no length or pressure scale of its
    own (sigma_t = K_Ic/sqrt(d), C ~ E'/d), so the broken cell count must be equal and R/R_K and
    p/p_K agree to 1e-9 (round-off only; the 1e-9 tie tolerance keeps ties together)."""
    parameters = {
        "plane_strain_modulus": modulus,
        "scaled_toughness": toughness,
        "scaled_viscosity": 0.01,
        "injection_rate": rate,
        "time": time,
    }
    history, summary = _growth_summary(parameters, resolution, "fracture")
    _check_history(history)
    assert history.status == "final_time"
    count, radius_ratio, pressure_ratio = _dimensionless_growth(resolution)
    assert summary["broken_elements"] == count
    assert summary["equivalent_radius"] / summary["reference_radius"] == pytest.approx(
        radius_ratio, rel=1e-9
    )
    assert summary["net_pressure"] / summary["reference_net_pressure"] == pytest.approx(
        pressure_ratio, rel=1e-9
    )


@settings(max_examples=examples(50))
@given(
    modulus=_decades(PAPER["plane_strain_modulus"]),
    toughness=_decades(PAPER["scaled_toughness"]),
    rate=_decades(PAPER["injection_rate"]),
    confining=_decades(20e6),
    pore_fraction=st.floats(0.0, 1.0),
    resolution=st.sampled_from([6, 8]),
)
def test_growth_in_the_pore_convention_is_finite_and_ordered(
    modulus, toughness, rate, confining, pore_fraction, resolution
):
    """The pore convention brings in sigma0 - p_pore (eight decades of sigma0, p_pore anywhere
    below it): the history stays finite and ordered, and the first break comes no earlier than
    in the fracture convention: from the same initial disc, cell j breaks at p = (sigma_t +
    sigma0 - p_pore)/s_j instead of sigma_t/(s_j + 1), never less (s_j > 0)."""
    parameters = {
        "plane_strain_modulus": modulus,
        "scaled_toughness": toughness,
        "scaled_viscosity": 0.01,
        "injection_rate": rate,
        "time": 1000.0,
    }
    rock = {"confining_stress": confining, "pore_pressure": pore_fraction * confining}
    pore, pore_summary = _growth_summary(parameters, resolution, "pore", **rock)
    _check_history(pore)
    assert pore.status in ("final_time", "boundary")
    fracture, _ = _growth_summary(parameters, resolution, "fracture", **rock)
    if pore.n_events:
        assert pore.event_volume[1] >= fracture.event_volume[1] * (1 - 1e-12)


@settings(max_examples=examples(60))
@given(modulus=_inside, toughness=_inside, rate=_inside, time=_inside)
def test_growth_over_the_supported_range_is_scale_free_or_names_the_length_range(
    modulus, toughness, rate, time
):
    """E', K', Q0 and t anywhere in the reference's 1e-100..1e100: the run reproduces the
    paper's dimensionless result, or the fracture is too large or too small for a mesh and an
    InputError names the length and the range meshes support (1e-50..1e50 m)."""
    from toughcal.validation import InputError

    parameters = {
        "plane_strain_modulus": modulus,
        "scaled_toughness": toughness,
        "scaled_viscosity": 1.0,
        "injection_rate": rate,
        "time": time,
    }
    try:
        history, summary = _growth_summary(parameters, 8, "fracture")
    except InputError as error:
        assert error.parameter in (
            "element_size",
            "domain_size",
            "mesh.vertices",
            "mesh element size",
        ), str(error)
        assert "1e-50, 1e+50" in str(error) or "1e+50" in str(error), str(error)
        return
    _check_history(history)
    assert summary["broken_elements"] == _dimensionless_growth(8)[0]


# --------------------------------------------------------------------------------------------
# Fuzz: the Python API's constructors and reference-solution methods

API_QUOTA = 1000
_ODD_ARGUMENTS = st.one_of(
    st.sampled_from(
        [
            None,
            True,
            "abc",
            "1.5",
            [1, 2],
            (1,),
            {"a": 1},
            float("nan"),
            float("inf"),
            -1,
            0,
            1e300,
            -1e-300,
            2**70,
            np.float32(1.0),
            np.array([1.0, 2.0]),
            np.array(3.0),
            np.array(["a", "b"]),
            object(),
            1j,
            b"x",
            (0.0, float("nan")),
            [[0.0, 1.0]],
            "",
            "square",
            "fracture",
        ]
    ),
    st.text(max_size=5),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
)


def _api_calls():
    """name -> (callable, valid keyword arguments): the public constructors and builders."""
    from toughcal.growth.runner import StrengthSpec, ToughnessRunSpec
    from toughcal.growth.toughness import ToughnessGrowthSettings
    from toughcal.materials import Case, Fluid, Injection, Rock
    from toughcal.mesh import square_grid
    from toughcal.mesh.builders import perturbed_grid, rotated_grid
    from toughcal.mesh.core import GridInfo, Mesh, PlaneTransform
    from toughcal.mesh.factory import MeshSpec
    from toughcal.mesh.unstructured import triangle_mesh, voronoi_mesh

    case, _ = _small_grow_mesh()
    return {
        "Rock": (
            Rock,
            dict(
                youngs_modulus=5e9,
                toughness=1e6,
                poisson_ratio=0.3,
                confining_stress=1e6,
                pore_pressure=0.0,
            ),
        ),
        "Fluid": (Fluid, dict(viscosity=1e-3, leak_off=0.0)),
        "Injection": (Injection, dict(injection_rate=0.01)),
        "Case": (
            Case,
            dict(rock=case.rock, fluid=case.fluid, injection=case.injection, time=10.0, name="x"),
        ),
        "MeshSpec": (
            MeshSpec,
            dict(
                kind="square",
                element_size=1.0,
                domain_size=10.0,
                rotation=0.0,
                perturbation=0.1,
                seed=0,
            ),
        ),
        "StrengthSpec": (
            StrengthSpec,
            dict(rule="uniform", factor=1.0, field_path=None, relation_path=None, convention=None),
        ),
        "ToughnessRunSpec": (
            ToughnessRunSpec,
            dict(
                mesh=MeshSpec(),
                strength=StrengthSpec(),
                ahead_pressure="fracture",
                injection_point=(0.0, 0.0),
                final_radius=None,
                snapshot_times=(),
                response="auto",
            ),
        ),
        "ToughnessGrowthSettings": (
            ToughnessGrowthSettings,
            dict(
                injection_rate=0.01,
                final_time=10.0,
                final_radius=None,
                ahead_pressure="fracture",
                confining_stress=0.0,
                pore_pressure=0.0,
                injection_point=(0.0, 0.0),
                initial_radius=None,
                snapshot_times=(),
                tie_tolerance=1e-9,
                max_events=10,
            ),
        ),
        "GridInfo": (GridInfo, dict(shape=(3, 3), spacing=1.0, origin=(0.0, 0.0), rotation=0.0)),
        "PlaneTransform": (PlaneTransform, dict(origin=np.zeros(3), basis=np.eye(3)[:, :2])),
        "square_grid": (square_grid, dict(element_size=1.0, domain_size=9.0, center=(0.0, 0.0))),
        "rotated_grid": (
            rotated_grid,
            dict(element_size=1.0, domain_size=9.0, rotation=0.3, center=(0.0, 0.0)),
        ),
        "perturbed_grid": (
            perturbed_grid,
            dict(element_size=1.0, domain_size=9.0, fraction=0.1, seed=0, center=(0.0, 0.0)),
        ),
        "triangle_mesh": (
            triangle_mesh,
            dict(
                element_size=1.0,
                domain_size=9.0,
                center=(0.0, 0.0),
                seed=0,
                jitter=0.1,
                backend="delaunay",
            ),
        ),
        "voronoi_mesh": (
            voronoi_mesh,
            dict(element_size=1.0, domain_size=9.0, center=(0.0, 0.0), seed=0, jitter=0.1),
        ),
        "Mesh": (
            Mesh,
            dict(
                vertices=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
                cells=np.array([[0, 1, 2, 3]]),
                kind="imported",
            ),
        ),
    }


def test_generated_api_arguments_give_input_errors_only():
    """Every public constructor and mesh builder with one argument replaced by a value of the
    wrong type, shape or range, and the reference solutions' methods with odd times and rho:
    the call succeeds or raises InputError, never another exception."""
    from toughcal.reference.radial import DontsovSolution, KVertex, MVertex
    from toughcal.validation import InputError

    calls = _api_calls()
    case, _ = _small_grow_mesh()
    solutions = [KVertex(case), MVertex(case), DontsovSolution(case)]
    outcomes = {"accepted": 0, "rejected": 0}

    @settings(max_examples=examples(API_QUOTA))
    @given(name=st.sampled_from(sorted(calls) + ["reference"]), data=st.data())
    def check(name, data):
        value = data.draw(_ODD_ARGUMENTS, label="value")
        if name == "reference":
            solution = data.draw(st.sampled_from(solutions), label="solution")
            method = data.draw(
                st.sampled_from(
                    ["radius", "state", "efficiency", "opening", "net_pressure", "front_velocity"]
                )
            )
            arguments = (
                [value]
                if method not in ("opening", "net_pressure")
                else data.draw(st.sampled_from([[value, 0.5], [10.0, value]]))
            )
            call = lambda: getattr(solution, method)(*arguments)  # noqa: E731
        else:
            function, keywords = calls[name]
            key = data.draw(st.sampled_from(sorted(keywords)), label="argument")
            call = lambda: function(**{**keywords, key: value})  # noqa: E731
        try:
            call()
            outcomes["accepted"] += 1
        except InputError:
            outcomes["rejected"] += 1

    check()
    total = sum(outcomes.values())
    record("API arguments", total)
    assert total >= examples(API_QUOTA)
    assert outcomes["accepted"] >= 0.05 * total and outcomes["rejected"] >= 0.3 * total, outcomes


# --------------------------------------------------------------------------------------------
# Fuzz: what `toughcal report` reads (sweep tables and stores, histories)

REPORT_QUOTA = 300


@pytest.fixture(scope="module")
def report_inputs(tmp_path_factory):
    """A tiny finished sweep (two growth points) as a store and its CSV export, and a history."""
    from toughcal.calibration.store import SweepStore
    from toughcal.calibration.sweep import ParameterGrid, run_sweep

    directory = tmp_path_factory.mktemp("report-inputs")
    grid = ParameterGrid(
        {"mesh": ["square"], "final_radius_cells": [12.0], "element_size": [1.0, 2.0]}
    )
    run_sweep(
        grid,
        "toughcal.calibration.points:growth_point",
        directory / "sweep.sqlite",
        workers=0,
        progress=False,
    )
    with SweepStore(directory / "sweep.sqlite", readonly=True) as store:
        store.to_csv(directory / "sweep.csv")
    code, _, _ = run_cli([*SMALL_GROW, "--output", str(directory / "run")])
    assert code == 0
    return {
        "csv": (directory / "sweep.csv").read_text(),
        "sqlite": (directory / "sweep.sqlite").read_bytes(),
        "npz": (directory / "run" / "history.npz").read_bytes(),
    }


@st.composite
def damaged_bytes(draw, data: bytes) -> bytes:
    """``data`` truncated, with bytes flipped or a block overwritten."""
    data = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        operation = draw(st.sampled_from(["truncate", "flip", "flip", "block"]))
        if not data:
            break
        position = draw(st.integers(0, len(data) - 1))
        if operation == "truncate":
            del data[position:]
        elif operation == "flip":
            data[position] ^= draw(st.integers(1, 255))
        else:
            data[position : position + 64] = draw(st.binary(min_size=1, max_size=64))
    return bytes(data)


def test_generated_report_inputs_give_records_or_input_errors(tmp_path, report_inputs):
    """Sweep CSV exports edited row by row and as text, damaged sweep stores and damaged
    histories: the readers behind `toughcal report` return records / a history, or raise
    InputError; a damaged file through `toughcal report` itself is exit 2."""
    from toughcal.growth.history import load_history
    from toughcal.report.files import read_sweep_records
    from toughcal.validation import InputError

    outcomes = {"accepted": 0, "rejected": 0}
    inputs = st.one_of(
        strength_csv_texts(report_inputs["csv"]).map(lambda text: (".csv", text.encode())),
        mutated_text(report_inputs["csv"]).map(
            lambda text: (".csv", text.encode("utf-8", "surrogatepass"))
        ),
        damaged_bytes(report_inputs["sqlite"]).map(lambda data: (".sqlite", data)),
        damaged_bytes(report_inputs["npz"]).map(lambda data: (".npz", data)),
        garbage_bytes.flatmap(
            lambda data: st.sampled_from(
                [(".csv", data), (".npz", data), (".sqlite", data), (".parquet", data)]
            )
        ),
    )

    cases = itertools.count()

    @settings(max_examples=examples(REPORT_QUOTA))
    @given(file=inputs)
    def check(file):
        suffix, content = file
        directory = tmp_path / f"case{next(cases)}"  # a store leaves -wal/-shm files beside it
        directory.mkdir()
        path = _write(directory, f"input{suffix}", content)
        try:
            if suffix == ".npz":
                load_history(path)
            else:
                read_sweep_records(path)
            outcomes["accepted"] += 1
        except InputError:
            outcomes["rejected"] += 1

    check()
    total = sum(outcomes.values())
    record("report inputs", total)
    assert total >= examples(REPORT_QUOTA)
    assert outcomes["accepted"] >= 0.05 * total and outcomes["rejected"] >= 0.3 * total, outcomes
    for suffix in (".npz", ".csv", ".sqlite"):
        path = _write(tmp_path, f"damaged{suffix}", b"PK\x03\x04 not what it says")
        code, out, err = run_cli(["report", str(path), "--output", str(tmp_path / "report")])
        assert assert_clean_outcome(code, out, err, json_output=False) == "rejected"
