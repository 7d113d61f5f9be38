"""Figures of the calibration: a against d/R per mesh family, radius errors by window."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_strength_factor", "plot_radius_errors", "plot_calibration"]


def plot_strength_factor(relation, pooled, axes) -> None:
    """Per family: the factor centring each break level (dots) and the fitted a(d/r) (line)."""
    for index, (family, data) in enumerate(sorted(pooled.items())):
        colour = f"C{index}"
        x = 1.0 / data["scaled_distance"]
        keep = data["scaled_distance"] >= 8.0
        axes.plot(x[keep], data["centring"][keep], ".", color=colour, ms=2, alpha=0.35)
        grid = np.linspace(0.0, x[keep].max(), 50)
        fit = relation.families[family].strength
        axes.plot(
            grid,
            fit(grid),
            "-",
            color=colour,
            label=f"{family}: {fit.limit:.4f} (1 + {fit.slope:.3f} d/r)",
        )
    axes.axhline(
        1 / np.sqrt(2), color="0.5", ls=":", label="straight front, plane strain: 1/sqrt(2)"
    )
    axes.set_xlabel("d / r")
    axes.set_ylabel("a that centres the level on the K vertex")
    axes.set_xlim(left=0)
    axes.legend(fontsize=7)


def plot_radius_errors(table, windows, axes) -> None:
    """Square-grid window errors: a = 1, best constant a, the relation (both conventions)."""
    centres = np.array([(low + high) / 2 for low, high in windows])
    shown = set()
    colours: dict[str, str] = {}  # one colour per label: runs of the same kind overlap exactly
    for row in table:
        if row.get("mesh") != "square" or "relation" not in row:
            continue
        values = np.array([np.nan if v is None else 100 * v for v in row["relation"]])
        label = f"relation, {row['ahead_pressure']}" + (
            f" G={row['pore_group']:.2g}" if row["ahead_pressure"] == "pore" else ""
        )
        colour = colours.setdefault(label, f"C{len(colours)}")
        axes.plot(
            centres, values, "o-", ms=3, lw=0.8, color=colour,
            label=label if label not in shown else None,
        )
        shown.add(label)
        if "uniform_a1" in row and "a1" not in shown:
            axes.plot(
                centres,
                [100 * v if v is not None else np.nan for v in row["uniform_a1"]],
                "ks--",
                label="a = 1",
            )
            axes.plot(
                centres,
                [100 * v if v is not None else np.nan for v in row["best_constant"]],
                "k^:",
                label=f"best constant a = {row['best_constant_factor']:.3f}",
            )
            shown.add("a1")
    axes.axhspan(-1, 1, color="g", alpha=0.08, label="+-1 %")
    axes.set_xlabel("R / d (window centre)")
    axes.set_ylabel("radius error against the K vertex (%)")
    axes.legend(fontsize=7)


def plot_calibration(relation, pooled, fit_records, table, plan, output) -> list[Path]:
    output = Path(output)
    paths = []
    figure, axes = plt.subplots(figsize=(6.5, 4.5))
    plot_strength_factor(relation, pooled, axes)
    figure.tight_layout()
    paths.append(output / "strength_factor.png")
    figure.savefig(paths[-1], dpi=110)
    plt.close(figure)
    figure, axes = plt.subplots(figsize=(6.5, 4.5))
    plot_radius_errors(table, plan.windows, axes)
    figure.tight_layout()
    paths.append(output / "radius_error.png")
    figure.savefig(paths[-1], dpi=110)
    plt.close(figure)
    return paths
