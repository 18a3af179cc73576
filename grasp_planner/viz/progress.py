"""The one progress bar of the command line: rich, on standard error, on a terminal only."""

from __future__ import annotations

from typing import Any


class ProgressBar:
    """Counts ``done`` of ``total`` as a rich bar; silent unless ``console`` is a terminal.

    ``label``: the bar's first column; ``fields``: extra text columns, rich templates over
    the task's fields (e.g. ``"{task.fields[rate]:.1f} grasps/s"``), whose values
    :meth:`update` takes as keywords; ``min_total``: totals below it show no bar (short
    runs). rich is imported on the first update that shows something, not before.
    Use as ``with ProgressBar(console, "search") as update: ... update(done, total)``.
    """

    def __init__(self, console, label: str, *, fields: tuple[str, ...] = (),
                 min_total: int = 0):
        self.console, self.label, self.fields, self.min_total = console, label, fields, min_total
        self.bar: Any = None  # a rich Progress once shown
        self.task: Any = None

    def __enter__(self):
        return self.update

    def update(self, done: int, total: int, **values) -> None:
        if total < self.min_total or not self.console.is_terminal or self.console.quiet:
            return
        if self.bar is None:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(TextColumn(self.label), BarColumn(), MofNCompleteColumn(),
                                *(TextColumn(f) for f in self.fields), TimeElapsedColumn(),
                                TimeRemainingColumn(), console=self.console, transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total, **values)
        self.bar.update(self.task, completed=done, **values)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False
