"""Figures without pyplot: :class:`matplotlib.figure.Figure` objects, rendered by Agg on save.

matplotlib loads with the first figure. No global state and no backend switch: importing
toughcal leaves the caller's matplotlib backend as it was, and a figure is freed with its last
reference (nothing to close).
"""

from __future__ import annotations

__all__ = ["subplots"]


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, layout=None, **options):
    """``(figure, axes)`` like ``pyplot.subplots``, for a figure that no pyplot manager holds."""
    # matplotlib is imported when the first figure is made: 0.4 s of start-up otherwise spent
    # by every command that draws nothing (a `grow --json` run).
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, layout=layout)
    return figure, figure.subplots(nrows, ncols, **options)
