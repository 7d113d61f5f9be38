"""A rich progress bar for long runs, fed by the compute core's ``progress(fraction, info)``."""

from __future__ import annotations

import sys

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

__all__ = ["ProgressReporter"]


class ProgressReporter:
    """Context manager showing a bar on stderr; ``update`` is the compute core's callback.

    Disabled (``enabled=False``) or when stderr is not a terminal, it shows nothing and costs
    nothing.
    """

    def __init__(self, description: str, enabled: bool = True, total: float = 1.0):
        self.description = description
        self.enabled = bool(enabled) and sys.stderr.isatty()
        self.total = total
        self._progress = None
        self._task = None

    def __enter__(self) -> ProgressReporter:
        if self.enabled:
            self._progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>5.1f} %"),
                TextColumn("{task.fields[info]}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.description, total=self.total, info="")
        return self

    def update(self, fraction: float, info: dict | None = None) -> None:
        if self._progress is None:
            return
        text = ""
        if info:
            text = "  ".join(
                f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}"
                for key, value in info.items()
            )
        self._progress.update(self._task, completed=fraction * self.total, info=text)

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None
