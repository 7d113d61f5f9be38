"""The README's examples run (meshio-style): its ``python`` blocks are executed and the
``toughcal`` lines of its ``sh`` blocks go through ``toughcal.cli.main``, in a temporary
directory, in order. A block right after ``<!-- test: skip ... -->`` is shown only (the comment
says which test runs it instead). Blocks in other languages (``console``, none) are not run.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from toughcal.cli import main

README = Path(__file__).resolve().parent.parent / "README.md"
_BLOCK = re.compile(r"(<!-- test: skip[^>]*-->\s*\n)?```(\w*)\n(.*?)```", re.DOTALL)


def readme_blocks() -> list[tuple[str, str]]:
    """(language, code) of the README's runnable blocks, in order."""
    blocks = []
    for match in _BLOCK.finditer(README.read_text()):
        skipped, language, code = match.groups()
        if skipped or language not in ("python", "sh"):
            continue
        blocks.append((language, code))
    return blocks


def _commands(code: str) -> list[list[str]]:
    """The ``toughcal`` command lines of a shell block (continuation lines joined, comments
    dropped)."""
    text = code.replace("\\\n", " ")
    commands = []
    for line in text.splitlines():
        words = shlex.split(line, comments=True)
        if words and words[0] == "toughcal":
            commands.append(words[1:])
    return commands


def test_readme_has_runnable_examples():
    languages = [language for language, _ in readme_blocks()]
    assert "python" in languages and "sh" in languages


def test_readme_examples_run(tmp_path, monkeypatch, capsys):
    """Every example runs without error (exit code 0) in one directory and, for the python
    blocks, one namespace (as in a session), so that later examples may use what earlier ones
    made."""
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "readme"}
    for index, (language, code) in enumerate(readme_blocks()):
        if language == "python":
            exec(compile(code, f"README.md block {index}", "exec"), namespace)  # noqa: S102
        else:
            for arguments in _commands(code):
                code_returned = main(arguments)
                assert code_returned == 0, (arguments, capsys.readouterr().err)


@pytest.mark.parametrize(
    "code, expected",
    [
        (
            "toughcal grow --case toughness \\\n  --json  # comment\nls\n",
            [["grow", "--case", "toughness", "--json"]],
        ),
        ("# only a comment\n", []),
    ],
)
def test_shell_block_parsing(code, expected):
    assert _commands(code) == expected
