"""What every ``elbowsat`` command shares on the terminal: exit codes, the console, progress, run folders."""

from __future__ import annotations

import datetime as _dt
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["EXIT_DIVERGED", "EXIT_OK", "EXIT_USAGE", "LazyProgress", "console", "fresh_folder", "vector"]

#: Exit codes: success; a run diverged or a job failed; bad input (one line, no traceback).
EXIT_OK, EXIT_DIVERGED, EXIT_USAGE = 0, 1, 2


def fresh_folder(robot: str, controller: str) -> Path:
    """A new folder ``runs/<robot>-<controller>-<time stamp>[-n]`` that does not exist yet."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{Path(robot).stem}-{controller}-{stamp}"
    folder, n = base, 1
    while folder.exists():
        n += 1
        folder = base.with_name(f"{base.name}-{n}")
    return folder


class LazyProgress:
    """A progress bar that appears only once a run has taken more than ``delay`` seconds."""

    def __init__(self, label: str, delay: float = 1.0) -> None:
        self.label, self.delay = label, delay
        self.start = time.perf_counter()
        self.bar: Any = None
        self.task: Any = None

    def __call__(self, step: int, total: int) -> None:
        if self.bar is None:
            if time.perf_counter() - self.start < self.delay or step >= total:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeRemainingColumn(),
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total)
        self.bar.update(self.task, completed=step)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def console() -> Any:
    """A rich console; 120 columns when the output is not a terminal (a log or a pipe)."""
    from rich.console import Console

    return Console(width=None if sys.stdout.isatty() else 120)


def vector(values: list[float]) -> str:
    """Numbers as ``1.23, 4.56`` (three significant digits)."""
    return ", ".join(f"{x:.3g}" for x in values)
