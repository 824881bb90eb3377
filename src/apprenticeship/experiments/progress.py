"""One progress display for the command line and the sweep runner.

:func:`progress_display` shows a rich progress line on standard error while a piece of work runs:
a spinner with the elapsed time and a status text for work of unknown length (planning, an outer
loop), or a bar for a known number of steps (the cells of a sweep). It shows nothing, and costs
nothing, when it is disabled (for instance under ``--json``), when standard error is not a
terminal, or when rich is not installed, except that with ``lines=True`` (the learn runs) every
status is then printed as one plain line; rich is imported only when a display is shown.

Example:
    >>> from apprenticeship.experiments.progress import progress_display
    >>> with progress_display("cells", total=3, enabled=False) as display:
    ...     display.advance()
    ...     display.status("half way")
    >>> display.shown
    False
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from apprenticeship.algorithms.result import IterationRecord


class ProgressDisplay:
    """The handle :func:`progress_display` yields: advance the bar or replace the status text.

    Both methods do nothing when nothing is shown (:attr:`shown` is ``False``), so callers may
    call them unconditionally; :attr:`shown` lets a caller skip work that only feeds the display.
    """

    def __init__(
        self, description: str, progress: Any = None, task: Any = None, *, lines: bool = False
    ) -> None:
        self._description = description
        self._progress = progress
        self._task = task
        self._lines = lines

    @property
    def shown(self) -> bool:
        """Whether a display is on the terminal (or status lines go to standard error)."""
        return self._progress is not None or self._lines

    def advance(self, steps: int = 1) -> None:
        """Count ``steps`` more steps done."""
        if self._progress is not None:
            self._progress.advance(self._task, steps)

    def status(self, text: str) -> None:
        """Show ``description: text`` as the line's text.

        Off a terminal with ``lines``, print it as one line on standard error.
        """
        if self._lines:
            print(f"{self._description}: {text}", file=sys.stderr, flush=True)
        if self._progress is not None:
            self._progress.update(self._task, description=f"{self._description}: {text}")


@contextmanager
def progress_display(
    description: str,
    *,
    total: int | None = None,
    completed: int = 0,
    enabled: bool = True,
    lines: bool = False,
) -> Iterator[ProgressDisplay]:
    """Show a transient progress line on standard error while the ``with`` block runs.

    Args:
        description: what is running, shown at the start of the line.
        total: the number of steps for a bar; ``None`` (default) for a spinner with the elapsed
            time, for work of unknown length.
        completed: steps already done (a resumed sweep).
        enabled: ``False`` shows nothing (``--json`` output, a caller's ``progress=False``).
        lines: off a terminal (a redirect, ``nohup``, CI) or without rich, print every status
            as one plain line on standard error instead of showing nothing (for work with few
            statuses, such as the iterations of a learn run).

    Yields:
        A :class:`ProgressDisplay`; it is inert unless ``enabled``, standard error is a terminal
        and rich is installed.
    """
    progress = _rich_progress(total) if enabled and sys.stderr.isatty() else None
    if progress is None:
        yield ProgressDisplay(description, lines=enabled and lines)
        return
    task = progress.add_task(description, total=total, completed=completed)
    with progress:
        yield ProgressDisplay(description, progress, task)


def _rich_progress(total: int | None) -> Any:
    """A transient rich ``Progress`` on standard error, or ``None`` without rich."""
    try:
        from rich.console import Console
        from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
    except ImportError:
        return None
    if total is None:
        columns: tuple[Any, ...] = (
            SpinnerColumn(),
            TextColumn("{task.description}"),
            TimeElapsedColumn(),
        )
    else:
        columns = Progress.get_default_columns()
    return Progress(*columns, console=Console(stderr=True), transient=True)


def iteration_status(record: IterationRecord, steps: list[float]) -> str:
    """One iteration's progress text: margin, steps and return, where the inner loop reports them.

    The margin with its 95% interval where known (``t +/- 1.96 se``), the environment steps so
    far (``steps[0]`` keeps the running total) and the return of the new policy on its ``w``.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.algorithms.result import IterationRecord
        >>> record = IterationRecord(1, np.ones(1), np.ones(1), 0.5, margin_standard_error=0.1,
        ...                          statistics={"environment_steps": 4000, "return_on_w": 2.0})
        >>> iteration_status(record, [1000.0])
        'iteration 1, margin 0.5 ± 0.196, 5,000 steps, return on w 2'
    """
    text = f"iteration {record.iteration}, margin {record.margin:.4g}"
    if record.margin_standard_error is not None:
        text += f" ± {1.96 * record.margin_standard_error:.3g}"
    statistics = record.statistics
    if "environment_steps" in statistics:
        steps[0] += statistics["environment_steps"]
        text += f", {steps[0]:,.0f} steps"
    if "return_on_w" in statistics:
        text += f", return on w {statistics['return_on_w']:.4g}"
    return text
