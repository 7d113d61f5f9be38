"""Figures of growth histories (matplotlib, Agg back end; the caller chooses the file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toughcal._io import atomic_savefig
from toughcal.growth.footprint import footprint_measures, footprint_outline
from toughcal.growth.layered import references_defined
from toughcal.reference.radial import KVertex
from toughcal.report.canvas import subplots

__all__ = ["plot_front", "plot_radius_history", "plot_growth"]


def _cell_polygons(history, cells: np.ndarray) -> list[np.ndarray]:
    polygons = []
    for cell in cells:
        corners = history.cells[cell]
        polygons.append(history.vertices[corners[corners >= 0]])
    return polygons


def plot_front(history, axes, reference_radius: float | None = None, margin: float = 1.15):
    """Broken cells coloured by break order over the mesh, their outline (black) and the
    reference circle."""
    broken = np.flatnonzero(history.break_event >= 0)
    order = history.break_event[broken]
    # Half-width of the view: the farthest broken vertex from the injection point (an elongated,
    # contained fracture reaches beyond R_eq), or the reference circle.
    measures = footprint_measures(history)
    x0, y0 = history.injection_point
    reach = max(
        measures["x_max"] - x0,
        x0 - measures["x_min"],
        measures["y_max"] - y0,
        y0 - measures["y_min"],
    )
    extent = margin * max(reach, reference_radius or 0.0) + 2 * history.element_size
    near = np.flatnonzero(
        np.all(np.abs(history.centroids - history.injection_point) < extent, axis=1)
    )
    # matplotlib loads with the first figure (toughcal.report.canvas), not with this module.
    from matplotlib.collections import PolyCollection

    axes.add_collection(
        PolyCollection(
            _cell_polygons(history, near), facecolors="none", edgecolors="0.85", linewidths=0.3
        )
    )
    collection = PolyCollection(
        _cell_polygons(history, broken),
        array=order,
        cmap="viridis",
        edgecolors="face",
        linewidths=0.2,
    )
    axes.add_collection(collection)
    for loop in footprint_outline(history):
        axes.plot(loop[:, 0], loop[:, 1], "k-", lw=0.8)
    if reference_radius:
        angle = np.linspace(0, 2 * np.pi, 361)
        x0, y0 = history.injection_point
        axes.plot(
            x0 + reference_radius * np.cos(angle),
            y0 + reference_radius * np.sin(angle),
            "r-",
            lw=1.2,
            label="reference front",
        )
        axes.legend(loc="upper right", fontsize=8)
    x0, y0 = history.injection_point
    axes.set_xlim(x0 - extent, x0 + extent)
    axes.set_ylim(y0 - extent, y0 + extent)
    axes.set_aspect("equal")
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    return collection


def plot_radius_history(history, axes, reference=None, label="model R_eq"):
    """The staircase R_eq(t) against a reference R(t) (a callable of time)."""
    time = history.event_time[1:]
    every_radius = history.event_equivalent_radius()
    radius = every_radius[1:]
    final = history.final_time
    axes.step(
        np.append(time, final),
        np.append(radius, radius[-1] if radius.size else every_radius[0]),  # the initial disc
        where="post",
        label=label,
    )
    if reference is not None and time.size:
        grid = np.geomspace(max(time[0], final * 1e-4), final, 200)
        axes.plot(grid, reference(grid), "k--", label="reference")
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("time (s)")
    axes.set_ylabel("radius (m)")
    axes.legend(fontsize=8)


def plot_growth(history, case, path: str | Path) -> Path:
    """Front shape over the mesh and R(t) against the K vertex, side by side (no reference for
    a layered rock or a changed rate, where the K vertex does not describe the run)."""

    vertex = KVertex(case) if references_defined(history, case) else None
    figure, (left, right) = subplots(1, 2, figsize=(11, 4.8))
    reference_radius = float(vertex.radius(history.final_time)) if vertex else None
    collection = plot_front(history, left, reference_radius)
    figure.colorbar(collection, ax=left, label="break event")
    left.set_title(f"front (circularity {history.circularity():.3f})")
    plot_radius_history(history, right, vertex.radius if vertex else None)
    right.set_title("R_eq(t) against the K vertex" if vertex else "R_eq(t)")
    figure.tight_layout()

    path = atomic_savefig(figure, path, dpi=110)
    return path
