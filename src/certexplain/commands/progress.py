"""A live progress line for long runs (`check`, `prove`) on a terminal, drawn with rich.

Shown on standard error only when both standard output and standard error are terminals
and the output is text: under `--json` / `--format sarif`, or piped, nothing is drawn. The
line is transient: it is gone when the report is printed."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Callable, Iterator

Progress = Callable[[str, int, int], None]


def wanted(args) -> bool:
    """A person is watching: text output, and both streams are terminals."""
    if getattr(args, "json", False) or getattr(args, "format", None) in ("json", "sarif"):
        return False
    return (sys.stdout is not None and sys.stderr is not None
            and sys.stdout.isatty() and sys.stderr.isatty())


@contextmanager
def live(title: str, *, enabled: bool, console=None) -> Iterator[Progress | None]:
    """Yields a `progress(step, done, total)` callback that updates the line, or None."""
    if not enabled:
        yield None
        return
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress as Bar, SpinnerColumn,
                               TextColumn, TimeElapsedColumn)
    bar = Bar(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(bar_width=20),
              MofNCompleteColumn(), TimeElapsedColumn(),
              console=console or Console(stderr=True), transient=True)
    task = bar.add_task(title, total=None)

    def update(step: str, done: int, total: int) -> None:
        bar.update(task, description=f"{title}: {step}", completed=done, total=total)

    with bar:
        yield update
