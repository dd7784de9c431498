"""Progress of long steps: live bars on a terminal, plain lines in a log.

Rich's live bars redraw in place; written to a file (a redirected log, a batch job) they show nothing
until the end. So where the console is not a terminal, each task prints a plain line instead: when it
starts, when its label changes (a new stage, the next trajectory), when it finishes, and in between at
most every `LINE_INTERVAL_S`::

    rendering orbit_inward_low: 12/40, 0:00:07 elapsed

Commands open one `show_progress(console)` block and report `update(key, done, total)` into it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Protocol

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

LINE_INTERVAL_S = 5.0
"""Least time between two lines of one task in a log, unless it starts, changes label or finishes."""


class ProgressDisplay(Protocol):
    def update(self, key: str, done: int, total: int, description: str | None = None) -> None:
        """Task `key` has `done` of `total` steps; `description` (default: the key) labels it from now on."""

    def print(self, message: str) -> None:
        """A line of its own (above the bars on a terminal)."""


def format_elapsed(seconds: float) -> str:
    """`H:MM:SS`, as rich's elapsed column shows it."""
    whole = int(seconds)
    return f"{whole // 3600}:{whole // 60 % 60:02d}:{whole % 60:02d}"


@dataclass
class _LineTask:
    description: str
    started_s: float
    last_line_s: float | None = None
    finished: bool = False


class LineProgress:
    """Plain progress lines, rate-limited per task (for consoles that are not terminals)."""

    def __init__(
        self, console: Console, interval_s: float = LINE_INTERVAL_S, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.console = console
        self.interval_s = interval_s
        self.clock = clock
        self._tasks: dict[str, _LineTask] = {}

    def update(self, key: str, done: int, total: int, description: str | None = None) -> None:
        now = self.clock()
        task = self._tasks.setdefault(key, _LineTask(description or key, now))
        relabelled = description is not None and description != task.description
        if description is not None:
            task.description = description
        finishing = done >= total
        if task.finished and finishing and not relabelled:
            return
        due = relabelled or task.last_line_s is None or now - task.last_line_s >= self.interval_s
        if due or finishing:
            task.last_line_s = now
            task.finished = finishing
            self.print(f"{task.description}: {done}/{total}, {format_elapsed(now - task.started_s)} elapsed")

    def print(self, message: str) -> None:
        self.console.print(message, highlight=False, markup=False, soft_wrap=True)


class LiveProgress:
    """Rich's live bars, one per task."""

    def __init__(self, console: Console, transient: bool = False, remaining: bool = False) -> None:
        columns: list[ProgressColumn] = [
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
        ]
        if remaining:
            columns.append(TimeRemainingColumn())
        self.bars = Progress(*columns, console=console, transient=transient)
        self._tasks: dict[str, TaskID] = {}

    def update(self, key: str, done: int, total: int, description: str | None = None) -> None:
        if key not in self._tasks:
            self._tasks[key] = self.bars.add_task(description or key, total=total)
        self.bars.update(self._tasks[key], completed=done, total=total, description=description)

    def print(self, message: str) -> None:
        self.bars.console.print(message, highlight=False, markup=False, soft_wrap=True)


@contextmanager
def show_progress(console: Console, transient: bool = False, remaining: bool = False) -> Iterator[ProgressDisplay]:
    """Live bars where `console` is a terminal (or a notebook), plain lines where it is not.

    On a terminal, `transient` removes the bars at the end and `remaining` adds an estimate of the time left.
    """
    if console.is_terminal or console.is_jupyter:
        live = LiveProgress(console, transient, remaining)
        with live.bars:
            yield live
    else:
        yield LineProgress(console)
