"""``toughcal grow``: run the tensile-strength growth model on a case."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console
from rich.table import Table

from toughcal._io import atomic_write_bytes, to_jsonable
from toughcal.cli.common import (
    CentringFlag,
    GrowthCommand,
    add_case_arguments,
    add_schedule_argument,
    add_subcommand,
    add_switches,
    resolve_case,
    run_growth_command,
    run_spec_from_args,
)
from toughcal.cli.grow_fluid import run_fluid
from toughcal.growth.runner import (
    MODELS,
    RESPONSE_KINDS,
    run_toughness,
    toughness_summary,
)
from toughcal.mesh.factory import MESH_FAMILIES
from toughcal.report.plots import plot_growth

__all__ = ["register", "add_grow_arguments", "run_spec_from_args"]


_SUMMARY = "grow a fracture by the tensile-strength rule and compare with the reference"
_DESCRIPTION = """\
Event-driven growth of a uniformly pressurised (toughness-dominated) fracture by the
tensile-strength rule; --fluid for the fluid-driven model.
"""


def register(subparsers) -> None:
    parser = add_subcommand(subparsers, "grow", _SUMMARY, _DESCRIPTION, run)
    add_case_arguments(parser)
    add_schedule_argument(parser)
    add_grow_arguments(parser)
    parser.add_argument(
        "--output", metavar="DIR", help="write history.npz, summary.json, figure.png"
    )
    parser.add_argument(
        "--fluid",
        action="store_true",
        help="fluid-driven growth (lubrication flow + elasticity, time-stepped), compared with "
        "the Dontsov (2016) solution",
    )
    parser.add_argument(
        "--checkpoint-interval",
        type=float,
        default=20.0,
        metavar="S",
        help="with --output: save DIR/history.npz (status running) every S seconds of a long "
        "run, so that a killed run leaves its finished events (default 20)",
    )
    parser.add_argument(
        "--reference-footprint",
        metavar="FILE",
        help="a footprint history (toughcal planar): add area_error, length_error, height_error "
        "and footprint_mismatch at the final volume, and their means by window of length/height",
    )
    add_switches(parser, {"--json": "print the summary as JSON", "--quiet": "no progress display"})


def add_grow_arguments(parser: argparse.ArgumentParser) -> None:
    """The mesh, strength and convention flags shared by grow, strength and calibrate."""
    group = parser.add_argument_group("model")
    _add_stop_arguments(group)
    _add_convention_argument(group)
    _add_mesh_arguments(group)
    _add_strength_arguments(group)
    _add_back_end_arguments(group)


def _add_stop_arguments(group) -> None:
    """When the run stops: a final time and/or a final radius."""
    group.add_argument(
        "--final-time",
        dest="time",
        type=float,
        default=None,
        metavar="T",
        help="final injection time (s); alias of --time",
    )
    group.add_argument(
        "--final-radius", type=float, default=None, metavar="R", help="stop when R_eq reaches R (m)"
    )


def _add_convention_argument(group) -> None:
    """The pressure convention ahead of the front."""
    group.add_argument(
        "--ahead-pressure",
        choices=("fracture", "pore"),
        default="fracture",
        help="fluid pressure acting in the intact element ahead (default fracture)",
    )


def _add_mesh_arguments(group) -> None:
    """The fracture-plane mesh and the injection point."""
    group.add_argument(
        "--mesh",
        default="square",
        metavar="KIND|FILE",
        help=f"{' | '.join(MESH_FAMILIES)} | a mesh file (default square)",
    )
    group.add_argument(
        "--element-size",
        type=float,
        default=None,
        metavar="D",
        help="element size d (m); default the final reference radius / 20",
    )
    group.add_argument(
        "--domain-size",
        type=float,
        default=None,
        metavar="L",
        help="full width of the mesh (m); default 2.5 x the final reference radius",
    )
    group.add_argument(
        "--rotation",
        type=float,
        default=0.0,
        metavar="DEG",
        help="grid rotation for --mesh rotated (degrees)",
    )
    group.add_argument(
        "--perturbation",
        type=float,
        default=0.25,
        metavar="FRACTION",
        help="vertex jitter for --mesh perturbed, fraction of d (default 0.25)",
    )
    group.add_argument("--seed", type=int, default=0, help="seed of random mesh families")
    group.add_argument(
        "--injection-point", default="0,0", metavar="X,Y", help="injection point (m, default 0,0)"
    )


def _add_strength_arguments(group) -> None:
    """The per-element tensile strength."""
    group.add_argument(
        "--strength",
        default="uniform",
        choices=("uniform", "calibrated", "corrected"),
        help="strength rule (default uniform: A K_Ic/sqrt(d))",
    )
    group.add_argument(
        "--strength-factor",
        type=float,
        default=1.0,
        metavar="A",
        help="A of the uniform rule (default 1)",
    )
    group.add_argument(
        "--strength-field",
        default=None,
        metavar="FILE.csv",
        help="per-element strengths (element_id,x,y,area,tensile_strength)",
    )
    group.add_argument(
        "--centring",
        action=CentringFlag,
        default=None,
        help="--strength corrected: the centring term c(r) that anchors a uniformly "
        "pressurised fracture (default on for the toughness-dominated model, off with --fluid, "
        "which anchors itself; docs/correction.md section 5)",
    )
    group.add_argument(
        "--rock-field",
        default=None,
        metavar="FILE.csv",
        help="per-element rock: element_id,x,y and any of toughness, confining_stress, leak_off "
        "(over the case's [rock], [fluid] and [[layers]]; docs/layers.md)",
    )


def _add_back_end_arguments(group) -> None:
    """The elastic back end (the registered responses) and batched growth, the elasticity
    model and the block model's parameters."""
    group.add_argument(
        "--response",
        choices=RESPONSE_KINDS,
        default="fast",
        help="elastic back end (default fast): fast = on square grids batched iterative growth "
        "(--batch-tolerance 1e-3 unless given; against exact growth to R = 40 d: R_eq window "
        "means within 0.01%%, final R_eq within 0.1%%, each radius level reached within 0.4%% "
        "of its volume), elsewhere auto; auto = exact event by event (direct factor, iterative "
        "beyond 20 000 cells); direct = incremental direct factor (exact); iterative = "
        "iterative solves (exact unless --batch-tolerance)",
    )
    group.add_argument(
        "--batch-tolerance",
        type=float,
        default=0.0,
        metavar="EPS",
        help="batched growth: break every front cell whose critical volume is within EPS "
        "(relative) of the next one, per solve (default: 1e-3 with --response fast on square "
        "grids, 0 = exact event by event otherwise; 1e-3 keeps R_eq within 0.1%% of exact "
        "growth)",
    )
    group.add_argument(
        "--model",
        choices=MODELS,
        default="ddm",
        help="elasticity: ddm (displacement discontinuities, default) or blocks "
        "(two elastic blocks of tetrahedra joined by contacts)",
    )
    group.add_argument(
        "--block-size",
        type=float,
        default=None,
        metavar="L",
        help="--model blocks: full width of the block (m; default 16 x the K-vertex radius)",
    )
    group.add_argument(
        "--joint-stiffness",
        type=float,
        default=None,
        metavar="KN",
        help="--model blocks: contact normal stiffness k_n (Pa/m; default 100 E'/d)",
    )


def _write_outputs(directory: Path, history, summary, case) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    history.save(directory / "history.npz")
    atomic_write_bytes(
        directory / "summary.json",
        json.dumps(to_jsonable(summary, strict=True), indent=2, allow_nan=False).encode(),
    )

    plot_growth(history, case, directory / "figure.png")


def _print_table(summary) -> None:

    table = Table(title="toughcal grow", show_header=True)
    table.add_column("quantity")
    table.add_column("model", justify="right")
    table.add_column("reference", justify="right")
    table.add_column("error", justify="right")
    table.add_row("time (s)", f"{summary['time']:.6g}", "", "")
    defined = summary.get("reference_radius") is not None  # null: layered rock, changed rate
    table.add_row(
        "radius R_eq (m)",
        f"{summary['equivalent_radius']:.4f}",
        f"{summary['reference_radius']:.4f}" if defined else "-",
        f"{100 * summary['radius_error']:+.2f} %" if defined else "",
    )
    error = summary.get("net_pressure_error")
    table.add_row(
        "net pressure (Pa)",
        f"{summary['net_pressure']:.5g}",
        f"{summary['reference_net_pressure']:.5g}" if defined else "-",
        f"{100 * error:+.2f} %" if error is not None else "",
    )
    table.add_row("circularity (16 sectors)", f"{summary['circularity']:.3f}", "1", "")
    table.add_row(
        "  about its own centre / drift (d)",
        f"{summary['centroid_circularity']:.3f} / {summary['drift']:.2f}",
        "1 / 0",
        "",
    )
    table.add_row("broken elements", str(summary["broken_elements"]), "", "")
    table.add_row("element size d (m)", f"{summary['element_size']:.4g}", "", "")
    table.add_row("status", summary["status"], "", "")
    console = Console()
    console.print(table)
    rows = [row for row in summary["radius_windows"] or () if row["count"]]
    if rows:
        windows = Table(title="radius error against the K vertex by window of R/d")
        for name in ("R/d", "break levels", "mean", "band"):
            windows.add_column(name, justify="right")
        for row in rows:
            windows.add_row(
                f"{row['window_low']:g}-{row['window_high']:g}",
                str(row["count"]),
                f"{100 * row['mean']:+.2f} %",
                f"[{100 * row['band_low']:+.2f}, {100 * row['band_high']:+.2f}] %",
            )
        console.print(windows)


def run(args: argparse.Namespace) -> int:
    if getattr(args, "fluid", False):
        return run_fluid(args)
    case = resolve_case(args)
    spec = run_spec_from_args(args)
    command = GrowthCommand(
        "growing", run_toughness, toughness_summary, _write_outputs, _print_table
    )
    return run_growth_command(args, case, spec, command)
