"""Flags shared by every subcommand, and how they become a :class:`~toughcal.materials.Case`."""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import math
import os
import shlex
import signal
import sys
import tempfile
import time as clock
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from toughcal._io import to_jsonable
from toughcal._runtime import defer_signals, terminate_as_interrupt
from toughcal.cases import CASE_PARAMETERS, MODEL_SECTIONS, build_case, case_parameters
from toughcal.cli.progress import ProgressReporter
from toughcal.growth.footprint import footprint_summary, read_reference_footprint
from toughcal.growth.hydraulic_runner import HydraulicRunSpec, resolve_hydraulic_spec
from toughcal.growth.layered import sizing_time
from toughcal.growth.runner import StrengthSpec, ToughnessRunSpec, resolve_run_spec
from toughcal.growth.toughness import boundary_cells
from toughcal.materials import Case, InjectionSchedule
from toughcal.mesh.factory import MESH_FAMILIES, MeshSpec, build_mesh
from toughcal.reference.radial import DontsovSolution, KVertex
from toughcal.validation import InputError, check_positive

__all__ = [
    "GrowthCommand",
    "run_growth_command",
    "GROW_OUTPUT_FILES",
    "claim_output_directory",
    "check_output_path",
    "RecordingStore",
    "given",
    "record_option",
    "refuse_together",
    "add_case_arguments",
    "apply_case_sections",
    "option_source",
    "CentringFlag",
    "add_schedule_argument",
    "parse_schedule",
    "resolve_case",
    "print_json",
    "parse_point",
    "resolve_centring",
    "fracture_scale_warnings",
]

_HELP = {
    "youngs_modulus": "Young's modulus E (Pa)",
    "plane_strain_modulus": "plane-strain modulus E' = E/(1-nu^2) (Pa), instead of E",
    "poisson_ratio": "Poisson's ratio nu, in (-1, 0.5) (default 0.3)",
    "toughness": "mode I fracture toughness K_Ic (Pa m^1/2)",
    "scaled_toughness": "K' = (32/pi)^(1/2) K_Ic (Pa m^1/2), instead of K_Ic",
    "viscosity": "fluid dynamic viscosity mu (Pa s)",
    "scaled_viscosity": "mu' = 12 mu (Pa s), instead of mu",
    "leak_off": "Carter leak-off coefficient C_L (m/s^1/2, default 0)",
    "injection_rate": "injection rate Q0 (m^3/s)",
    "time": "injection time t (s)",
    "confining_stress": "confining (minimum) stress sigma0, compression positive (Pa)",
    "pore_pressure": "pore pressure, positive (Pa)",
}


def record_option(namespace: argparse.Namespace, option_string: str | None) -> None:
    """Remember that ``option_string`` was given (``namespace.given_options``), so that two
    flags that cannot go together are refused even when one of them has a default."""
    if option_string is not None:
        given = set(getattr(namespace, "given_options", ()) or ())
        given.add(option_string)
        namespace.given_options = given


def given(args: argparse.Namespace, option: str) -> bool:
    """Whether the flag ``option`` (e.g. ``"--time"``) was given on the command line."""
    return option in (getattr(args, "given_options", ()) or ())


def refuse_together(args: argparse.Namespace, first: str, second: str, why: str) -> None:
    """Exit 2 naming both flags when ``first`` and ``second`` were both given."""
    if given(args, first) and given(args, second):
        raise InputError(first.lstrip("-").replace("-", "_"), f"with {second}", why)


def option_source(args: argparse.Namespace, option: str) -> str:
    """How ``option`` was given, for messages: the flag itself, or the case file's key that set
    it (``[strength] factor of case.toml``, :func:`apply_case_sections`)."""
    return (getattr(args, "case_sources", None) or {}).get(option, option)


#: Flags whose value is a file path: a relative one in a case file is relative to that file.
_PATH_FLAGS = ("--mesh", "--strength-field", "--relation")


def apply_case_sections(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """Set the flags of ``parser`` (the subcommand's) that the ``--case`` file's ``[mesh]`` and
    ``[strength]`` sections give (:data:`toughcal.cases.MODEL_SECTIONS`) and the command line
    does not: the flags win. Each value is checked as its flag's (type, choices) and counts as
    given for the refusal of conflicting inputs, whose messages then name the file's key. A
    subcommand without a key's flag does not use it (as ``toughcal strength`` ignores
    ``[fluid]``)."""
    case = getattr(args, "case", None)
    if not case:
        return
    _, sections = case_parameters(case)
    options = parser._option_string_actions  # argparse keeps no public map of flags
    sources = dict(getattr(args, "case_sources", None) or {})
    for section, keys in MODEL_SECTIONS.items():
        for key, value in sections.get(section, {}).items():
            flag = keys[key]
            action = options.get(flag)
            if action is None or given(args, flag):
                continue
            where = f"{case}: [{section}] {key}"
            setattr(args, action.dest, _case_value(where, value, action, flag, Path(case).parent))
            record_option(args, flag)
            sources[flag] = f"[{section}] {key} of {case}"
    args.case_sources = sources


def _case_value(where: str, value, action: argparse.Action, flag: str, folder: Path):
    """A case file's value for the flag ``action``, checked as the flag would be."""

    def refuse(accepted: str):
        return InputError("case", f"{where} = {value!r}", f"{accepted} (as {flag})")

    if action.nargs == 0:  # an on/off flag
        if not isinstance(value, bool):
            raise refuse("must be true or false")
        return value
    if action.type is float or isinstance(action, _FloatFlag):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise refuse("must be a number")
        value = float(value)
    elif action.type is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise refuse("must be an integer")
    elif flag == "--injection-point" and isinstance(value, list):
        if len(value) not in (2, 3) or not all(
            isinstance(item, int | float) and not isinstance(item, bool) for item in value
        ):
            raise refuse("must be [X, Y] (m) or the text 'X,Y'")
        value = ",".join(repr(float(item)) for item in value)
    elif not isinstance(value, str):
        raise refuse("must be text")
    if action.choices is not None and value not in action.choices:
        raise refuse(f"must be one of {', '.join(map(str, action.choices))}")
    if flag in _PATH_FLAGS and not (flag == "--mesh" and value in MESH_FAMILIES):
        path = Path(value)
        value = str(path if path.is_absolute() else folder / path)
    return value


class CentringFlag(argparse.BooleanOptionalAction):
    """``--centring`` / ``--no-centring``, remembering that it was given (:func:`given`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        super().__call__(parser, namespace, values, option_string)
        if option_string is not None:
            record_option(namespace, "--centring")


class RecordingStore(argparse.Action):
    """argparse's ``store``, remembering the flag (:func:`record_option`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        record_option(namespace, option_string)


class _FloatFlag(argparse.Action):
    """Store a float, turning a malformed number into a message that names the flag."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            value = float(values)
        except ValueError:
            raise InputError(self.dest, values, "must be a number") from None
        setattr(namespace, self.dest, value)
        record_option(namespace, option_string)


#: The most worker processes a run may start: 4 per CPU (more only queue and use memory).
MAX_WORKERS_PER_CPU = 4


def add_subcommand(subparsers, name: str, summary: str, description: str, handler):
    """The parser of ``toughcal NAME`` (``summary``: its line in ``toughcal --help``), which
    runs ``handler(args)``; the line breaks of ``description`` are spaces (as argparse shows
    it)."""
    description = " ".join(description.split())
    parser = subparsers.add_parser(name, help=summary, description=description)
    parser.set_defaults(handler=handler)
    return parser


def add_output_directory(parser: argparse.ArgumentParser, default: str, help_text: str = ""):
    """``--output DIR`` with a default (help: a report directory unless ``help_text``)."""
    parser.add_argument(
        "--output",
        default=default,
        metavar="DIR",
        help=help_text or f"report directory (default {default})",
    )


def add_workers_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--workers N``: worker processes, default 2 (checked by :func:`check_workers`)."""
    parser.add_argument("--workers", type=int, default=2, metavar="N", help=help_text)


def add_switches(parser: argparse.ArgumentParser, switches: dict[str, str]) -> None:
    """On/off flags (``store_true``), in order: flag -> help."""
    for flag, help_text in switches.items():
        parser.add_argument(flag, action="store_true", help=help_text)


def command_line(name: str, fallback: str = "") -> str:
    """The command that runs ``toughcal NAME``, as given (recorded in the outputs), or
    ``fallback`` (default ``toughcal NAME``) when called otherwise (from Python)."""
    if sys.argv[1:2] == [name]:
        return "toughcal " + " ".join(shlex.quote(part) for part in sys.argv[1:])
    return fallback or f"toughcal {name}"


def interrupted_exit(interrupted) -> int:
    """Report an interrupted sweep or study (its message on stderr) and return its exit code,
    128 + the signal (``interrupted.signal_name``; SIGINT if unknown)."""
    print(f"toughcal: {interrupted}", file=sys.stderr)
    return 128 + int(getattr(signal, interrupted.signal_name, signal.SIGINT))


def check_workers(workers: int, meaning: str = "0: in this process") -> int:
    """``--workers``: an integer in [0, 4 x the CPU count]."""
    limit = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or not 0 <= workers <= limit:
        raise InputError(
            "workers", workers, f"must be an integer in [0, {limit}] (4 x the CPUs; {meaning})"
        )
    return workers


def add_case_arguments(parser: argparse.ArgumentParser, *, time_flag: bool = True) -> None:
    """Add ``--case`` and the physical flags of docs/physics.md section 1 to ``parser``."""
    group = parser.add_argument_group("case (flags override --case)")
    group.add_argument(
        "--case",
        metavar="NAME|FILE.toml",
        help="built-in case (viscosity, transition, toughness: the paper's) or a TOML case file",
    )
    for name, help_text in _HELP.items():
        if name == "time" and not time_flag:
            continue
        group.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            action=_FloatFlag,
            default=None,
            metavar="X",
            help=help_text,
        )


def add_schedule_argument(parser: argparse.ArgumentParser) -> None:
    """``--injection-schedule T0:Q0,T1:Q1,...`` (instead of --injection-rate)."""
    parser.add_argument(
        "--injection-schedule",
        dest="schedule",
        action=_ScheduleFlag,
        default=None,
        metavar="T0:Q0,T1:Q1,...",
        help="piecewise-constant injection rate: start time (s) : rate (m^3/s) pairs, the first "
        "at 0, rate 0 a shut-in (e.g. 0:0.01,600:0); instead of --injection-rate",
    )


class _ScheduleFlag(argparse.Action):
    """Store a parsed schedule; a malformed one is an InputError naming the flag."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, parse_schedule(values))


def parse_schedule(text: str) -> list[list[float]]:
    """``T0:Q0,T1:Q1,...`` -> [[T0, Q0], [T1, Q1], ...] (checked by InjectionSchedule)."""
    accepted = "must be start-time:rate pairs T0:Q0,T1:Q1,... (s, m^3/s), e.g. 0:0.01,600:0"
    rows = []
    for part in str(text).split(","):
        pieces = part.split(":")
        if len(pieces) != 2:
            raise InputError("injection_schedule", text, accepted)
        try:
            rows.append([float(pieces[0]), float(pieces[1])])
        except ValueError:
            raise InputError("injection_schedule", text, accepted) from None
    InjectionSchedule(rows)  # the checks, naming the row
    return rows


def resolve_case(args: argparse.Namespace, *, require_time: bool = True) -> Case:
    """Merge ``--case`` and the flags (flags win) into a validated case (with the case file's
    ``[[layers]]``)."""
    name = getattr(args, "case", None)
    parameters, sections = case_parameters(name)
    flagged = {
        key: getattr(args, key) for key in CASE_PARAMETERS if getattr(args, key, None) is not None
    }
    for key in flagged:
        # A flag replaces both the direct and the scaled form of its parameter in the case;
        # two flags for the same parameter (E and E') are kept, and checked for consistency.
        partner = _PARTNERS.get(key)
        if partner is not None and partner not in flagged:
            parameters.pop(partner, None)
    parameters.update(flagged)
    label = name if name else "custom"
    return build_case(
        parameters, name=str(label), require_time=require_time, layers=sections.get("layers")
    )


_PARTNERS = {
    "youngs_modulus": "plane_strain_modulus",
    "plane_strain_modulus": "youngs_modulus",
    "toughness": "scaled_toughness",
    "scaled_toughness": "toughness",
    "viscosity": "scaled_viscosity",
    "scaled_viscosity": "viscosity",
    "injection_rate": "schedule",
    "schedule": "injection_rate",
}


def parse_point(parameter: str, text: str) -> tuple[float, float]:
    """Parse ``X,Y`` into two finite floats."""
    parts = str(text).split(",")
    try:
        x, y = (float(part) for part in parts)
    except ValueError:
        raise InputError(parameter, text, "must be two numbers X,Y (m)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(parameter, text, "must be two finite numbers X,Y (m)")
    return x, y


def print_json(document: dict[str, Any]) -> None:
    """Print one strict JSON document; NaN or inf anywhere raises SolverError (exit 1)."""
    text = json.dumps(to_jsonable(document, strict=True), indent=2, allow_nan=False)
    sys.stdout.write(text + "\n")


def check_output_path(parameter: str, path, kind: str = "directory") -> Path | None:
    """An output path checked before any work (None stays None): a ``directory`` must not be
    an existing file, a ``file`` not an existing directory, and the nearest existing ancestor
    must be a directory this process can write into."""
    if path is None:
        return None
    path = Path(path)
    if kind == "directory" and path.exists() and not path.is_dir():
        raise InputError(parameter, str(path), "is an existing file: give a directory")
    if kind == "file" and path.is_dir():
        raise InputError(parameter, str(path), "is a directory: give a file name")
    ancestor = path if kind == "directory" and path.is_dir() else path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    try:  # a real probe: as root os.access says yes to read-only mounts and /proc
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as error:
        raise InputError(
            parameter, str(path), f"cannot be written: {ancestor} is not writable", str(error)
        ) from None
    return path


#: What one ``toughcal grow --output DIR`` run writes into DIR (both models).
GROW_OUTPUT_FILES = ("history.npz", "summary.json", "figure.png", "profiles.png")


@contextlib.contextmanager
def claim_output_directory(directory: Path | None, files: tuple[str, ...] = GROW_OUTPUT_FILES):
    """Hold ``directory`` for one run: an exclusive lock (``.toughcal-run.lock``, released by
    the kernel if the process dies), then the files of earlier runs (``files``) and the
    temporary files of killed ones are removed, so the folder never mixes two runs. A second
    run into a held folder is refused (exit 2). None: nothing to hold."""
    if directory is None:
        yield
        return
    created = not directory.exists()
    directory.mkdir(parents=True, exist_ok=True)
    lock_path = directory / ".toughcal-run.lock"
    lock = _exclusive_lock(lock_path, directory)
    try:
        for name in files:
            (directory / name).unlink(missing_ok=True)
        for stale in directory.glob(".*.tmp"):  # temporaries of a killed run's writes
            stale.unlink(missing_ok=True)
        yield
    finally:
        # Unlinked while still held: a run waiting on this inode sees it gone and retries.
        lock_path.unlink(missing_ok=True)
        fcntl.flock(lock.fileno(), fcntl.LOCK_UN)
        lock.close()
        if created:  # a run refused before writing anything leaves no folder behind
            with contextlib.suppress(OSError):
                directory.rmdir()  # only if empty


def _exclusive_lock(lock_path: Path, directory: Path):
    """The open, exclusively locked lock file (retried if another run removed it meanwhile)."""
    while True:
        lock = open(lock_path, "a+")  # noqa: SIM115 - held until the run ends
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            raise InputError(
                "output", str(directory), "is being written by another running toughcal run"
            ) from None
        try:
            same = os.stat(lock_path).st_ino == os.fstat(lock.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return lock
        lock.close()  # the holder unlinked it as it ended: lock the new file instead


@dataclass(frozen=True)
class GrowthCommand:
    """What differs between the two models' ``toughcal grow`` handlers: the progress label, the
    run ``run(case, spec, progress=, checkpoint=, checkpoint_interval=) -> history``, its
    ``summarise(history, case)`` and the outputs (``write_outputs``, ``print_table``)."""

    label: str
    run: Callable[..., Any]
    summarise: Callable[[Any, Case], dict[str, Any]]
    write_outputs: Callable[..., None]
    print_table: Callable[[dict[str, Any]], None]


def run_growth_command(args: argparse.Namespace, case: Case, spec, command: GrowthCommand) -> int:
    """One ``toughcal grow`` run of either model: checks its outputs before any work, holds the
    output folder, shows progress, turns SIGTERM into Ctrl-C, checkpoints, then ends it
    (:func:`finish_growth`)."""
    reference = reference_footprint_from_args(args)
    output = check_output_path("output", args.output)
    interval = check_positive("checkpoint_interval", args.checkpoint_interval, "s")
    # Shown once the run is under way (its first event), so that bad input is still one line.
    warnings = fracture_scale_warnings(case, spec)
    with claim_output_directory(output):
        reporter = ProgressReporter(command.label, enabled=not args.quiet and not args.json)
        started = clock.perf_counter()
        received: list[int] = []

        def progress(fraction, info=None) -> None:
            _print_warnings(warnings)
            reporter.update(fraction, info)

        with reporter, terminate_as_interrupt(received):
            history = command.run(
                case,
                spec,
                progress=progress,
                checkpoint=checkpoint_writer(output) if output is not None else None,
                checkpoint_interval=interval,
            )
        # The run is over: a Ctrl-C or SIGTERM from here on waits until its summary and
        # outputs are written (it would otherwise lose the finished run), then gives the exit
        # status of the signal.
        late: list[int] = []
        with defer_signals(late):
            _print_warnings(warnings)  # a run that ended before its first event
            summary = command.summarise(history, case)
            summary["wall_time"] = clock.perf_counter() - started
            status = finish_growth(
                args,
                output,
                history,
                summary,
                case,
                command.write_outputs,
                command.print_table,
                received,
                reference,
            )
        if late and status == 0:
            print(
                "toughcal: interrupted after the run finished; its outputs are complete",
                file=sys.stderr,
            )
            return 128 + late[0]
        return status


#: Elements across the final radius below which a run is refused (a few cells, not a fracture)
#: and below which it is warned about (the relation is calibrated for R/d >= 8).
REFUSED_CELLS_ACROSS_RADIUS = 3.0
WARNED_CELLS_ACROSS_RADIUS = 8.0


def fracture_scale_warnings(case: Case, spec) -> list[str]:
    """The mesh scale checked against the fracture before a ``toughcal grow`` run, relative
    (the model is scale-free): with R the final reference radius (K vertex, or Dontsov for the
    fluid-driven ``spec``; the final radius if smaller) and d the element size (of the mesh
    file too), R < 3 d is refused (an :class:`InputError` naming element_size, or the mesh file
    and its d: a mesh in the wrong units), and warnings are returned for R < 8 d (fewer cells
    across the radius than the relation is calibrated for) and for R beyond the mesh (the
    distance from the injection point to the mesh's boundary: the fracture would outgrow it)."""
    fluid = isinstance(spec, HydraulicRunSpec)
    solution = DontsovSolution(case) if fluid else KVertex(case)
    radius = float(solution.radius(sizing_time(case)))
    if spec.final_radius:
        radius = min(radius, spec.final_radius)
    point = np.asarray(spec.injection_point, dtype=float)
    if spec.mesh.is_file:
        mesh = build_mesh(spec.mesh, spec.injection_point)
        size = float(mesh.element_size)
        edge = boundary_cells(mesh)
        offsets = mesh.centroids[edge] - point
        room = float(np.min(np.hypot(offsets[:, 0], offsets[:, 1]))) if edge.any() else math.inf
        named, value = "mesh", f"{spec.mesh.kind} (element size d = {size:.4g} m)"
    else:
        resolved = resolve_hydraulic_spec(case, spec) if fluid else resolve_run_spec(case, spec)
        size = float(resolved.mesh.element_size)
        room = 0.5 * float(resolved.mesh.domain_size) - 0.5 * size  # the centred grid's edge
        named, value = "element_size", size
    cells = radius / size
    if cells < REFUSED_CELLS_ACROSS_RADIUS:
        raise InputError(
            named,
            value,
            f"must be at most a third of the final reference radius {radius:.4g} m (R/d >= 3; "
            f"here R/d = {cells:.3g}: a coarser fracture is a few cells, not a fracture"
            + ("; check the mesh file's length unit)" if spec.mesh.is_file else ")"),
        )
    warnings = []
    if cells < WARNED_CELLS_ACROSS_RADIUS:
        warnings.append(
            f"the fracture will be resolved by R/d = {cells:.3g} elements across its final "
            f"reference radius R = {radius:.4g} m (d = {size:.4g} m): the strength relation is "
            "calibrated for R/d >= 8; expect larger errors (a finer --element-size helps)"
        )
    if radius > room:
        warnings.append(
            f"the fracture would outgrow the mesh: its final reference radius {radius:.4g} m "
            f"exceeds the {room:.4g} m from the injection point to the mesh boundary; the run "
            "will stop at the boundary" + ("" if spec.mesh.is_file else " (enlarge --domain-size)")
        )
    return warnings


def _print_warnings(warnings: list[str]) -> None:
    """Print and forget the pending warnings (stderr)."""
    while warnings:
        print(f"toughcal: warning: {warnings.pop(0)}", file=sys.stderr)


def refuse_conflicting_grow_flags(args: argparse.Namespace) -> None:
    """Flags of ``toughcal grow`` that would be ignored or contradict each other: exit 2 naming
    both, before any work."""
    refuse_together(args, "--time", "--final-time", "is the same time: give one of them")
    if given(args, "--strength-factor") and (
        args.strength != "uniform" or args.strength_field is not None
    ):
        rule = (
            option_source(args, "--strength-field")
            if args.strength_field is not None
            else f"{option_source(args, '--strength')} {args.strength}"
        )
        raise InputError(
            "strength_factor",
            f"{_from_file(args, '--strength-factor')}with {rule}",
            "applies to --strength uniform only (not used)",
        )
    if given(args, "--domain-size") and args.mesh not in MESH_FAMILIES:
        raise InputError(
            "domain_size",
            f"{_from_file(args, '--domain-size')}with {option_source(args, '--mesh')} {args.mesh}",
            "is set by the mesh file (not used)",
        )
    if getattr(args, "fluid", False):
        for option in ("--response", "--batch-tolerance"):
            if given(args, option):
                raise InputError(
                    option.lstrip("-").replace("-", "_"),
                    "with --fluid",
                    "chooses the toughness-dominated model's back end (not used by --fluid)",
                )


def resolve_centring(args: argparse.Namespace) -> bool:
    """Whether a ``toughcal grow`` run's ``corrected`` strength has the centring term c(r):
    ``--centring`` / ``--no-centring``, by default on for the uniform-pressure
    (toughness-dominated) model, which needs the anchor, and off with ``--fluid``, whose flow
    anchors the fracture itself (docs/correction.md section 5). Refused where it is not used:
    any rule but ``corrected``, and ``--centring`` with ``--fluid``."""
    fluid = bool(getattr(args, "fluid", False))
    corrected = args.strength == "corrected" and args.strength_field is None
    if given(args, "--centring"):
        source = option_source(args, "--centring")
        if not corrected:
            rule = (
                option_source(args, "--strength-field")
                if args.strength_field is not None
                else f"--strength {args.strength}"
            )
            raise InputError(
                "centring", f"{source} with {rule}", "is a term of --strength corrected only"
            )
        if fluid and args.centring:
            raise InputError(
                "centring",
                f"{source} with --fluid",
                "is the uniform-pressure model's anchor: the fluid-driven model anchors "
                "itself (give --no-centring or nothing)",
            )
    if args.centring is not None:
        return bool(args.centring)
    return corrected and not fluid


def _from_file(args: argparse.Namespace, option: str) -> str:
    """``"[strength] factor of case.toml "`` when the case file gave ``option``, else ``""``."""
    source = option_source(args, option)
    return "" if source == option else f"{source} "


def run_spec_from_args(args: argparse.Namespace) -> ToughnessRunSpec:
    refuse_conflicting_grow_flags(args)
    if args.strength_field is not None and args.strength != "uniform":
        raise InputError(
            "strength_field",
            args.strength_field,
            "is an alternative to --strength calibrated/corrected: give one of them",
        )
    if args.strength_field is not None:
        strength = StrengthSpec(rule="field", field_path=args.strength_field)
    else:
        strength = StrengthSpec(
            rule=args.strength, factor=args.strength_factor, centring=resolve_centring(args)
        )
    mesh = MeshSpec(kind=args.mesh, **flag_values(args, *_MESH_FLAGS))
    return ToughnessRunSpec(
        mesh=mesh,
        strength=strength,
        injection_point=parse_point("injection_point", args.injection_point),
        rock_field=getattr(args, "rock_field", None),
        **flag_values(args, *_RUN_FLAGS),
    )


#: The flags of ``toughcal grow`` that MeshSpec and ToughnessRunSpec take as they are.
_MESH_FLAGS = ("element_size", "domain_size", "rotation", "perturbation", "seed")
_RUN_FLAGS = (
    "ahead_pressure",
    "final_radius",
    "response",
    "batch_tolerance",
    "model",
    "block_size",
    "joint_stiffness",
)


def flag_values(args: argparse.Namespace, *names: str) -> dict[str, Any]:
    """The parsed values of the flags ``names`` (their dest names), by name."""
    return {name: getattr(args, name) for name in names}


def checkpoint_writer(directory: Path):
    """The growth driver's checkpoint hook: DIR/history.npz (status "running"), atomically."""

    def write(history) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        history.save(directory / "history.npz")

    return write


def reference_footprint_from_args(args: argparse.Namespace):
    """The ``--reference-footprint`` file, read before the run (None without the flag)."""
    path = getattr(args, "reference_footprint", None)
    if path is None:
        return None
    if not Path(path).is_file():
        raise InputError("reference_footprint", path, "must be an existing footprint file")
    return read_reference_footprint(path)


def finish_growth(
    args,
    output,
    history,
    summary,
    case,
    write_outputs,
    print_table,
    received: list[int],
    reference=None,
) -> int:
    """The end of a grow run (both models): an interrupted run writes what it has (to
    ``--output`` or ``toughcal-grow-interrupted``) and exits 128 + the signal; a finished one
    adds the comparison with the ``reference`` footprint (if given), writes its outputs, prints
    the summary (JSON or table) and warns if it reached the mesh boundary."""
    if reference is not None and history.status != "interrupted":
        summary.update(footprint_summary(history, reference))
    if history.status == "interrupted":
        directory = output or Path("toughcal-grow-interrupted")
        write_outputs(directory, history, summary, case)
        print(
            f"toughcal: interrupted; the history so far is in {directory / 'history.npz'}",
            file=sys.stderr,
        )
        return 128 + (received[0] if received else signal.SIGINT)
    if output is not None:
        write_outputs(output, history, summary, case)
    if args.json:
        print_json(summary)
    else:
        print_table(summary)
    if history.status == "boundary":
        remedy = "enlarge --domain-size" if args.mesh in MESH_FAMILIES else "use a larger mesh"
        print(
            f"toughcal: warning: the fracture reached the mesh boundary; {remedy}",
            file=sys.stderr,
        )
    return 0
