"""What every experiment reports with: intervals over seeds, the CSV writer and Markdown tables.

The statistics are over independent seeds or instances: :func:`confidence_interval` (the mean
and the half-width of its 95% Student-t interval, what ``compare`` tabulates) and
:func:`standard_error` (what the gridworld reproduction's error bars show). The Markdown helpers
write GitHub tables; :func:`format_interval` writes one ``mean ± half`` cell.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def confidence_interval(values: Sequence[float | None]) -> tuple[float, float | None]:
    """The mean and the half-width of its 95% Student-t interval (``None`` for one value).

    The interval is ``mean +- t_{0.975, n-1} s / sqrt(n)`` over the ``n`` kept values.

    Args:
        values: the per-seed values (``None`` and NaN entries are dropped).

    Returns:
        ``(mean, half_width)``; ``(nan, None)`` when no value is kept.

    Example:
        >>> from apprenticeship.experiments.report import confidence_interval
        >>> mean, half = confidence_interval([1.0, 2.0, 3.0])
        >>> mean, round(half, 4)
        (2.0, 2.4841)
        >>> confidence_interval([5.0])
        (5.0, None)
    """
    from scipy.stats import t as student_t

    kept = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not kept:
        return math.nan, None
    mean = statistics.fmean(kept)
    if len(kept) < 2:
        return mean, None
    half = (
        float(student_t.ppf(0.975, len(kept) - 1)) * statistics.stdev(kept) / math.sqrt(len(kept))
    )
    return mean, half


def standard_error(values: Sequence[float] | np.ndarray) -> float:
    """The standard error of the mean, ``s / sqrt(n)`` (0 for fewer than two values).

    Args:
        values: the per-instance values.

    Example:
        >>> from apprenticeship.experiments.report import standard_error
        >>> standard_error([1.0, 2.0, 3.0]), standard_error([4.0])
        (0.5773502691896258, 0.0)
    """
    array = np.asarray(values, dtype=np.float64)
    return float(array.std(ddof=1) / math.sqrt(array.size)) if array.size > 1 else 0.0


def write_csv(
    path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None
) -> Path:
    """Write ``rows`` as a CSV file with a header; return ``path``.

    Args:
        path: the file to (over)write.
        rows: one mapping per row (``None`` values are written as empty cells).
        columns: the header, in order; default the keys of the first row (then ``rows`` must not
            be empty).

    Example:
        >>> import tempfile
        >>> from pathlib import Path
        >>> from apprenticeship.experiments.report import write_csv
        >>> with tempfile.TemporaryDirectory() as folder:
        ...     path = write_csv(Path(folder) / "t.csv", [{"a": 1, "b": None}])
        ...     path.read_text().splitlines()
        ['a,b', '1,']
    """
    if columns is None:
        if not rows:
            raise ValueError(f"{path}: no rows, so no columns; pass columns=")
        columns = list(rows[0].keys())
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(rows)
    return path


def markdown_row(cells: Sequence[str]) -> str:
    """One row of a Markdown table.

    Example:
        >>> from apprenticeship.experiments.report import markdown_row
        >>> markdown_row(["method", "", "0.50"])
        '| method |  | 0.50 |'
    """
    return "| " + " | ".join(cells) + " |"


def markdown_separator(columns: int) -> str:
    """The line under a Markdown table's header, for ``columns`` columns.

    Example:
        >>> from apprenticeship.experiments.report import markdown_separator
        >>> markdown_separator(3)
        '|---|---|---|'
    """
    return "|" + "---|" * columns


def markdown_header(cells: Sequence[str]) -> list[str]:
    """A Markdown table's header row and the separator under it.

    Example:
        >>> from apprenticeship.experiments.report import markdown_header
        >>> markdown_header(["method", "m = 1"])
        ['| method | m = 1 |', '|---|---|']
    """
    return [markdown_row(cells), markdown_separator(len(cells))]


def format_interval(value: float | Sequence[float | None], digits: int) -> str:
    """One table cell: a number, or ``mean ± half`` for a ``[mean, half_width]`` pair.

    A pair without a half-width (one seed) shows the mean alone; a missing or non-finite mean
    shows ``n/a``.

    Args:
        value: a number, or a :func:`confidence_interval` pair.
        digits: decimals.

    Example:
        >>> from apprenticeship.experiments.report import format_interval
        >>> format_interval([0.5, 0.25], 2), format_interval([0.5, None], 2)
        ('0.50 ± 0.25', '0.50')
        >>> format_interval(3.14159, 1), format_interval([float("nan"), None], 2)
        ('3.1', 'n/a')
    """
    if not isinstance(value, Sequence):
        return f"{value:.{digits}f}"
    mean, half = value
    if mean is None or not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f}" if half is None else f"{mean:.{digits}f} ± {half:.{digits}f}"


def total_time_line(seconds: float) -> str:
    """The closing line of a reproduction's report.

    Example:
        >>> from apprenticeship.experiments.report import total_time_line
        >>> total_time_line(12.4)
        'total time: 12 s'
    """
    return f"total time: {seconds:.0f} s"
