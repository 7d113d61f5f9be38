"""The import contract (tests/import_contract.py) holds and catches planted breaks."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from import_contract import violations

SOURCE = Path(__file__).resolve().parents[1] / "src"


def test_the_package_keeps_its_import_contract():
    problems = violations(SOURCE)
    assert problems == [], "\n".join(problems)


@pytest.fixture
def planted(tmp_path):
    """A copy of the package to plant violations in; returns (root, plant(module, line))."""
    shutil.copytree(SOURCE / "toughcal", tmp_path / "toughcal")

    def plant(module: str, line: str, *, local: bool = False) -> None:
        path = tmp_path / (module.replace(".", "/") + ".py")
        if not path.exists():
            path = tmp_path / module.replace(".", "/") / "__init__.py"
        text = path.read_text()
        if local:
            text += f"\n\ndef _planted():\n    {line}\n"
        else:
            text += f"\n{line}\n"
        path.write_text(text)

    return tmp_path, plant


@pytest.mark.parametrize(
    ("module", "line", "local", "message"),
    [
        ("toughcal.mesh.core", "from toughcal.cli.common import print_json", False, "higher"),
        ("toughcal.mesh.core", "from toughcal.growth import history", True, "function-local"),
        ("toughcal.report.html", "from toughcal.export import outputs", False, "sibling"),
        ("toughcal.growth.toughness", "from toughcal.study.plan import _Piece", False, "private"),
        ("toughcal.growth.runner", "from toughcal.elasticity import _compiled", False, "private"),
        ("toughcal.strength.rules", "import toughcal", False, "package root"),
        ("toughcal.validation", "from toughcal.materials import Rock", False, "higher"),
    ],
)
def test_a_planted_violation_is_caught(planted, module, line, local, message):
    root, plant = planted
    assert violations(root) == []
    plant(module, line, local=local)
    found = violations(root)
    assert any(message in problem for problem in found), found


def test_a_planted_cycle_is_caught(planted):
    """A cycle within one layer package (allowed by the layer rule) is still refused."""
    root, plant = planted
    plant("toughcal.growth.history", "from toughcal.growth import toughness")
    found = violations(root)
    assert any(
        problem.startswith("import cycle") and "toughcal.growth.history" in problem
        for problem in found
    ), found


def test_every_public_name_resolves():
    """Each name of ``toughcal.__all__`` loads from the module the public API says."""
    import toughcal

    assert [name for name in toughcal.__all__ if not hasattr(toughcal, name)] == []
    with pytest.raises(AttributeError):
        toughcal.not_a_public_name  # noqa: B018


def test_a_subcommand_loads_only_its_own_module():
    """``toughcal grow`` imports the grow subcommand, not the calibration pipeline, the study
    or the other subcommands (start-up time, docs/architecture.md); the top-level help and a
    misspelt name load them all, so that argparse can list them."""
    import subprocess
    import sys

    from toughcal.cli import SUBCOMMANDS, requested_subcommands

    assert requested_subcommands(["grow", "--fluid", "--json"]) == ("grow",)
    assert requested_subcommands(["--help"]) == SUBCOMMANDS
    assert requested_subcommands(["grwo"]) == SUBCOMMANDS
    probe = (
        "import sys; from toughcal.cli import main; code = main(['grow', '--help']);"
        "print(sorted(m for m in sys.modules if m.startswith(('toughcal.cli.', 'toughcal.study',"
        " 'toughcal.calibration.pipeline'))))"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    ).stdout.splitlines()[-1]
    assert "'toughcal.cli.grow'" in loaded
    for absent in ("calibrate", "study", "report", "planar", "radial", "strength"):
        assert f"'toughcal.cli.{absent}'" not in loaded
    assert "toughcal.study" not in loaded and "toughcal.calibration.pipeline" not in loaded


@pytest.mark.parametrize(
    "arguments",
    [
        "'--case', 'toughness', '--element-size', '4', '--domain-size', '48', '--final-radius',"
        " '12', '--time', '1e9'",
        "'--fluid', '--case', 'viscosity', '--element-size', '8', '--time', '60'",
    ],
    ids=["toughness", "fluid"],
)
def test_a_grid_run_loads_neither_numba_nor_matplotlib(arguments):
    """numba (0.3 s) and matplotlib (0.4 s) load on first use: a kernel's first call
    (toughcal._runtime.numba_module), the first figure (toughcal.report.canvas), a reference
    footprint's polygon test. A toughness run on a square grid without --output needs none of
    them, nor does a fluid-driven one (its numba kernel builds the stale cells' tip block,
    which grids do without), so their start-up must not pay for them."""
    import subprocess
    import sys

    probe = (
        "import sys, io, contextlib; from toughcal.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    main(['grow', {arguments}, '--json', '--quiet'])\n"
        "print(sorted(m for m in ('numba', 'matplotlib') if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[]"
