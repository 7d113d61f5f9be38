"""Figures of fluid-driven (hydraulic) growth histories against the Dontsov (2016) solution."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toughcal._io import atomic_savefig
from toughcal.growth.layered import references_defined
from toughcal.reference.radial import DontsovSolution, KVertex, MVertex
from toughcal.report.canvas import subplots
from toughcal.report.plots import plot_front, plot_radius_history  # noqa: E402

__all__ = ["plot_hydraulic", "plot_profiles"]


def _reference_times(history) -> np.ndarray:
    start = max(history.initial_time, history.final_time * 1e-4)
    return np.geomspace(start, history.final_time, 200)


def plot_hydraulic(history, case, path: str | Path) -> Path:
    """Front over the mesh, R(t), and w and p at the injection point against Dontsov (the model
    alone for a layered rock or a changed rate, where Dontsov does not describe the run)."""

    if not references_defined(history, case):
        return _plot_model_only(history, path)
    reference = DontsovSolution(case)
    figure, axes = subplots(2, 2, figsize=(11, 9))
    front, radius, opening, pressure = axes.ravel()
    collection = plot_front(history, front, float(reference.radius(history.final_time)))
    figure.colorbar(collection, ax=front, label="break event")
    front.set_title(
        f"front at t = {history.final_time:.4g} s (circularity {history.circularity():.3f})"
    )
    plot_radius_history(history, radius, reference.radius, label="model R_eq")
    grid = _reference_times(history)
    radius.plot(grid, KVertex(case).radius(grid), ":", color="0.5", label="K vertex")
    radius.plot(grid, MVertex(case).radius(grid), "-.", color="0.5", label="M vertex")
    radius.legend(fontsize=8)
    radius.set_title("R_eq(t) against Dontsov (2016)")
    time = history.step_time
    opening.plot(time, history.step_source_opening * 1e3, label="model (source element)")
    opening.plot(grid, reference.opening_at_injection(grid) * 1e3, "k--", label="Dontsov w(0)")
    opening.set_xscale("log")
    opening.set_xlabel("time (s)")
    opening.set_ylabel("opening at injection (mm)")
    opening.legend(fontsize=8)
    opening.set_title("opening at the injection point")
    pressure.plot(time, history.step_source_net_pressure / 1e6, label="model (source element)")
    pressure.plot(
        grid, reference.net_pressure_at_injection(grid) / 1e6, "k--", label="Dontsov p(rho=0.1)"
    )
    pressure.set_xscale("log")
    pressure.set_xlabel("time (s)")
    pressure.set_ylabel("net pressure (MPa)")
    pressure.legend(fontsize=8)
    pressure.set_title("net pressure at the injection point")
    figure.tight_layout()
    path = Path(path)
    atomic_savefig(figure, path, dpi=110)
    return path


def _plot_model_only(history, path: str | Path) -> Path:
    """Front, R(t), and w and p at the injection point, without a reference."""
    figure, axes = subplots(2, 2, figsize=(11, 9))
    front, radius, opening, pressure = axes.ravel()
    collection = plot_front(history, front, None)
    figure.colorbar(collection, ax=front, label="break event")
    front.set_title(f"front at t = {history.final_time:.4g} s")
    plot_radius_history(history, radius, None, label="model R_eq")
    radius.set_title("R_eq(t)")
    time = history.step_time
    for axis, values, label in (
        (opening, history.step_source_opening * 1e3, "opening at injection (mm)"),
        (pressure, history.step_source_net_pressure / 1e6, "net pressure at injection (MPa)"),
    ):
        axis.plot(time, values, label="model (source element)")
        axis.set_xscale("log")
        axis.set_xlabel("time (s)")
        axis.set_ylabel(label)
        axis.legend(fontsize=8)
    figure.tight_layout()
    path = Path(path)
    atomic_savefig(figure, path, dpi=110)
    return path


def plot_profiles(history, case, path: str | Path) -> Path:
    """Openings and net pressures of the broken elements against r at the snapshot times, with
    the Dontsov profiles at the same times (none for a layered rock or a changed rate)."""

    reference = DontsovSolution(case) if references_defined(history, case) else None
    figure, (left, right) = subplots(1, 2, figsize=(11, 4.5))
    offsets = history.centroids - history.injection_point
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    # matplotlib loads with the first figure (toughcal.report.canvas), not with this module.
    import matplotlib

    colours = matplotlib.colormaps["viridis"](
        np.linspace(0.0, 0.9, max(len(history.snapshot_times), 1))
    )
    rho = np.linspace(0.0, 0.999, 300)
    for index, time in enumerate(history.snapshot_times):
        openings = history.snapshot_openings[index]
        broken = openings > 0.0
        colour = colours[index]
        if reference is None:
            label = f"t = {time:.3g} s"
            left.plot(
                distance[broken], openings[broken] * 1e3, ".", ms=2, color=colour, label=label
            )
            if history.snapshot_net_pressures.shape[0] > index:
                pressures = history.snapshot_net_pressures[index]
                right.plot(
                    distance[broken], pressures[broken] / 1e6, ".", ms=2, color=colour, label=label
                )
            continue
        left.plot(distance[broken], openings[broken] * 1e3, ".", ms=2, color=colour)
        radius = float(reference.radius(time))
        left.plot(
            rho * radius,
            reference.opening(time, rho) * 1e3,
            "-",
            color=colour,
            label=f"t = {time:.3g} s",
        )
        if history.snapshot_net_pressures.shape[0] > index:
            pressures = history.snapshot_net_pressures[index]
            right.plot(distance[broken], pressures[broken] / 1e6, ".", ms=2, color=colour)
            inner = rho[rho > 0.02]
            right.plot(
                inner * radius,
                reference.net_pressure(time, inner) / 1e6,
                "-",
                color=colour,
                label=f"t = {time:.3g} s",
            )
    left.set_xlabel("r (m)")
    left.set_ylabel("opening (mm)")
    left.set_title("openings: model (dots), Dontsov (lines)")
    left.legend(fontsize=8)
    right.set_xlabel("r (m)")
    right.set_ylabel("net pressure (MPa)")
    right.set_title("net pressures: model (dots), Dontsov (lines)")
    right.legend(fontsize=8)
    figure.tight_layout()
    path = Path(path)
    atomic_savefig(figure, path, dpi=110)
    return path
