"""``toughcal grow --fluid``: the fluid-driven tensile-strength model on a case.

Takes every flag of ``toughcal grow`` (case, mesh, element size, strength rule, pressure
convention, final time or radius, output directory, ``--json``, progress); ``reference_radius``
and ``radius_error`` are then against the Dontsov (2016) solution, and ``--json`` adds
``opening_at_injection``, ``net_pressure_at_injection`` (the source element) and
``reference_opening_at_injection``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console
from rich.table import Table

from toughcal._io import atomic_write_bytes, to_jsonable
from toughcal.cli.common import (
    GrowthCommand,
    resolve_case,
    run_growth_command,
    run_spec_from_args,
)
from toughcal.growth.hydraulic_runner import HydraulicRunSpec, hydraulic_summary, run_hydraulic
from toughcal.report.hydraulic_plots import plot_hydraulic, plot_profiles
from toughcal.validation import InputError

__all__ = ["run_fluid", "hydraulic_spec_from_args", "SNAPSHOT_FRACTIONS"]

#: Snapshot times (fractions of the final time) kept for the profile figure.
SNAPSHOT_FRACTIONS = (0.1, 0.3)


def hydraulic_spec_from_args(args: argparse.Namespace, final_time: float) -> HydraulicRunSpec:
    """The :class:`HydraulicRunSpec` of the ``toughcal grow`` flags (``--model ddm`` only)."""
    if getattr(args, "model", "ddm") != "ddm":
        raise InputError(
            "model", args.model, "--fluid runs on displacement discontinuities only (--model ddm)"
        )
    toughness_spec = run_spec_from_args(args)
    return HydraulicRunSpec(
        mesh=toughness_spec.mesh,
        strength=toughness_spec.strength,
        ahead_pressure=toughness_spec.ahead_pressure,
        injection_point=toughness_spec.injection_point,
        final_radius=toughness_spec.final_radius,
        snapshot_times=tuple(fraction * final_time for fraction in SNAPSHOT_FRACTIONS),
        rock_field=toughness_spec.rock_field,
    )


def _write_outputs(directory: Path, history, summary, case) -> None:

    directory.mkdir(parents=True, exist_ok=True)
    history.save(directory / "history.npz")
    atomic_write_bytes(
        directory / "summary.json",
        json.dumps(to_jsonable(summary), indent=2, allow_nan=False).encode(),
    )
    plot_hydraulic(history, case, directory / "figure.png")
    plot_profiles(history, case, directory / "profiles.png")


def _value(summary, key: str, form: str, scale: float = 1.0, suffix: str = "") -> str:
    """A summary number formatted, or "-" where it is null (a reference that is not defined:
    a layered rock or a changed rate)."""
    value = summary.get(key)
    return "-" if value is None else f"{scale * value:{form}}{suffix}"


def _print_table(summary) -> None:

    table = Table(title="toughcal grow --fluid (against Dontsov 2016)", show_header=True)
    for name, justify in (
        ("quantity", "left"),
        ("model", "right"),
        ("reference", "right"),
        ("error", "right"),
    ):
        table.add_column(name, justify=justify)
    table.add_row(
        "time (s)", f"{summary['time']:.6g}", f"tau = {_value(summary, 'tau', '.4g')}", ""
    )
    table.add_row(
        "radius R_eq (m)",
        f"{summary['equivalent_radius']:.4f}",
        _value(summary, "reference_radius", ".4f"),
        _value(summary, "radius_error", "+.2f", 100.0, " %"),
    )
    table.add_row(
        "opening at injection (mm)",
        f"{1e3 * summary['opening_at_injection']:.4f}",
        _value(summary, "reference_opening_at_injection", ".4f", 1e3),
        _value(summary, "opening_error", "+.2f", 100.0, " %"),
    )
    table.add_row(
        "net pressure at injection (MPa)",
        f"{summary['net_pressure_at_injection'] / 1e6:.4f}",
        _value(summary, "reference_net_pressure_at_injection", ".4f", 1e-6, " (rho 0.1)"),
        _value(summary, "net_pressure_error", "+.2f", 100.0, " %"),
    )
    table.add_row("K-vertex radius (m)", "", _value(summary, "k_vertex_radius", ".4f"), "")
    table.add_row("circularity (16 sectors)", f"{summary['circularity']:.3f}", "1", "")
    table.add_row(
        "  about its own centre / drift (d)",
        f"{summary['centroid_circularity']:.3f} / {summary['drift']:.2f}",
        "1 / 0",
        "",
    )
    table.add_row("broken elements", str(summary["broken_elements"]), "", "")
    table.add_row("element size d (m)", f"{summary['element_size']:.4g}", "", "")
    table.add_row(
        "time steps / Newton", f"{summary['steps']} / {summary['newton_iterations']}", "", ""
    )
    table.add_row("mass balance (max rel.)", f"{summary['max_mass_balance_error']:.1e}", "", "")
    table.add_row("status", summary["status"], "", "")
    Console().print(table)


def run_fluid(args: argparse.Namespace) -> int:
    """The handler of ``toughcal grow --fluid``."""
    case = resolve_case(args)
    spec = hydraulic_spec_from_args(args, case.time)
    command = GrowthCommand(
        "fluid growth", run_hydraulic, hydraulic_summary, _write_outputs, _print_table
    )
    return run_growth_command(args, case, spec, command)
