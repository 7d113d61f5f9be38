"""The ``toughcal`` command line: parse, call the library, print.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``,
which adds its parser and sets ``handler`` to one function ``(args) -> int``. :func:`main` is
what the console script calls and what tests call in-process.

A command line that names its subcommand loads only that module (``toughcal grow ...`` does not
import the calibration pipeline, the study or the report writer): each module imports its part
of the library at its top, and a process pays only for the part it runs. The top-level help, a
bad subcommand name and ``--version`` load them all.
"""

from __future__ import annotations

import os
import signal
import sys


def _interrupted_while_loading(signum, frame):  # pragma: no cover - exercised in a subprocess
    """Ctrl-C while the modules load (the first seconds): nothing is written yet, so one line
    and exit 130 at once. A KeyboardInterrupt raised inside an extension module's import can
    otherwise end the interpreter by the signal itself (exit -2) after any handler has run."""
    sys.stderr.write("toughcal: interrupted\n")
    sys.stderr.flush()
    os._exit(130)


class _Loading:
    """While modules load: Ctrl-C gives one line and exit 130 (see above), and a
    KeyboardInterrupt that still surfaces does the same."""

    def __enter__(self):
        try:  # only the main thread may set handlers; an embedding application keeps its own
            self.previous = signal.signal(signal.SIGINT, _interrupted_while_loading)
        except ValueError:  # pragma: no cover - called from another thread
            self.previous = None
        return self

    def __exit__(self, kind, value, traceback):
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
        if kind is not None and issubclass(kind, KeyboardInterrupt):
            sys.stderr.write("toughcal: interrupted\n")
            raise SystemExit(130) from None
        return False


with _Loading():
    import argparse
    import importlib
    import re
    from collections.abc import Sequence

    from toughcal._version import __version__
    from toughcal.cli.common import RecordingStore, apply_case_sections
    from toughcal.validation import InputError, SolverError

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: Subcommand modules of this package (``toughcal.cli.<name>``), in the order ``toughcal --help``
#: lists them. One module a subcommand, each with ``register(subparsers)``; they never import
#: each other.
SUBCOMMANDS = ("radial", "grow", "strength", "calibrate", "study", "report", "planar")


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line, exit code 2, like every other bad input.

    Negative numbers in scientific notation (``--leak-off -1e-5``) and ``-inf`` are taken as
    values, not as flags, so that they reach the validation that names the parameter and its
    range.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # Every plain flag remembers that it was given, for the refusal of conflicting flags.
        self.register("action", None, RecordingStore)
        self.register("action", "store", RecordingStore)
        self._negative_number_matcher = re.compile(
            r"^-((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
        )

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"toughcal: error: {_parameter_message(message)}\n")


_ARGPARSE_MESSAGES = (
    (
        re.compile(r"^argument (--[\w-]+)[^:]*: invalid (float|int) value: (.*)$"),
        lambda flag, kind, value: (
            f"{_dest(flag)} = {value}: must be " + ("a number" if kind == "float" else "an integer")
        ),
    ),
    (
        re.compile(r"^argument (--[\w-]+)[^:]*: invalid choice: (.*) \(choose from (.*)\)$"),
        lambda flag, value, choices: f"{_dest(flag)} = {value}: must be one of {choices}",
    ),
    (
        re.compile(r"^argument (--[\w-]+)[^:]*: expected one argument$"),
        lambda flag: f"{_dest(flag)} = None: needs a value ({flag} VALUE)",
    ),
)


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def _parameter_message(message: str) -> str:
    """argparse's messages in the form of every other bad input: parameter = value: accepted."""
    for pattern, rewrite in _ARGPARSE_MESSAGES:
        match = pattern.match(message)
        if match:
            return rewrite(*match.groups())
    return message


def requested_subcommands(argv: Sequence[str]) -> tuple[str, ...]:
    """The subcommand modules a command line needs: its own when its first word names one, else
    all of them (the top-level help, a misspelt name, ``--version``, nothing)."""
    first = next((word for word in argv if not word.startswith("-")), None)
    return (first,) if first in SUBCOMMANDS else SUBCOMMANDS


def build_parser(subcommands: Sequence[str] = SUBCOMMANDS) -> argparse.ArgumentParser:
    """The parser with the named subcommands (default: all), their modules imported here."""
    parser = _Parser(
        prog="toughcal",
        description="Calibrate the tensile strength of distinct-element-like fracture models "
        "to a target fracture toughness.",
    )

    parser.add_argument("--version", action="version", version=f"toughcal {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    with _Loading():
        modules = [importlib.import_module(f"{__name__}.{name}") for name in subcommands]
    for module in modules:
        module.register(subparsers)
    return parser


def _subcommand_parser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The parser of one subcommand (argparse has no public accessor)."""
    for action in parser._subparsers._group_actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]
    raise LookupError(command)  # pragma: no cover - build_parser always adds them


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit code (0 success, 2 bad input, 1 numerical failure, 130
    interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(requested_subcommands(argv))
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0)
    except InputError as error:  # raised by a flag's own parsing action
        print(f"toughcal: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("toughcal: interrupted", file=sys.stderr)
        return 130
    if getattr(args, "handler", None) is None:
        parser.print_help()
        return 2
    try:
        apply_case_sections(args, _subcommand_parser(parser, args.command))
        return int(args.handler(args) or 0)
    except InputError as error:
        print(f"toughcal: error: {error}", file=sys.stderr)
        return 2
    except SolverError as error:
        print(f"toughcal: solver failed: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("toughcal: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
