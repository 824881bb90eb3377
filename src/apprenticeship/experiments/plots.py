"""Every figure the experiments draw, from plain tables (dicts of numbers, numpy arrays).

Nothing here computes an experiment or reads one from disk: the callers build the tables (a
saved run's through :func:`apprenticeship.experiments.learn.run_tables`, ``compare``'s and the
reproductions' from their summaries) and name the series. Needs the ``plots`` extra
(matplotlib), imported by :func:`pyplot` only when a figure is drawn.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


def pyplot(*, backend: str | None = "Agg") -> Any:
    """``matplotlib.pyplot``, switched to ``backend`` (non-interactive Agg by default, for files).

    Args:
        backend: the backend to use, or ``None`` to keep the session's (a notebook's inline one,
            for the figures that results' ``plot()`` methods return).

    Raises:
        MissingExtraError: without matplotlib (the ``plots`` extra), saying how to install it.
    """
    from apprenticeship._extras import require_extra

    matplotlib = require_extra("matplotlib", "plots")
    if backend is not None:
        matplotlib.use(backend)
    return require_extra("matplotlib.pyplot", "plots")


def save_figure(figure: Any, path: Path) -> Path:
    """Lay ``figure`` out, write it to ``path`` (100 dpi), close it and return ``path``."""
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    pyplot().close(figure)
    return path


# ---------------------------------------------------------------------- a saved run
@dataclass(frozen=True, eq=False)
class RunTables:
    """What :func:`plot_run_figures` draws for one apprenticeship run.

    Already on the plotted scale (the ``(1 - gamma)``-scaled one when the run knows its
    ``gamma``).

    Attributes:
        algorithm: the outer loop's name (the margin plot's title).
        margins: the margin per iteration.
        eps: the stopping threshold on the same scale.
        scale_label: the axis labels' prefix, ``"(1 - gamma) "`` or ``""``.
        mu_expert: the expert's feature expectations.
        mu_apprentice: the mixture's feature expectations.
        heatmaps: square state maps by panel title (gridworld runs: the true and learned
            rewards and both occupancies); empty when there is no grid.
    """

    algorithm: str
    margins: np.ndarray
    eps: float
    scale_label: str
    mu_expert: np.ndarray
    mu_apprentice: np.ndarray
    heatmaps: Mapping[str, np.ndarray] = field(default_factory=dict)


def plot_run_figures(tables: RunTables, folder: Path) -> list[Path]:
    """Write the run's figures into ``folder`` and return their paths.

    The figures are ``margins.png``, ``feature_expectations.png`` and, with heatmaps,
    ``heatmaps.png``.

    Args:
        tables: the run's numbers.
        folder: an existing directory.
    """
    plt = pyplot()
    label = tables.scale_label
    paths = []

    figure, axis = plt.subplots(figsize=(6, 4))
    axis.semilogy(range(len(tables.margins)), tables.margins, marker="o")
    axis.axhline(tables.eps, color="grey", linestyle="--", label="eps")
    axis.set_xlabel("iteration")
    axis.set_ylabel(f"{label}margin t")
    axis.set_title(f"{tables.algorithm}: margin per iteration")
    axis.legend()
    paths.append(save_figure(figure, folder / "margins.png"))

    size = tables.mu_expert.size
    figure, axis = plt.subplots(figsize=(max(6, 0.15 * size), 4))
    index = np.arange(size)
    axis.bar(index - 0.2, tables.mu_expert, width=0.4, label="expert mu_E")
    axis.bar(index + 0.2, tables.mu_apprentice, width=0.4, label="apprentice")
    axis.set_xlabel("feature")
    axis.set_ylabel(f"{label}feature expectation")
    axis.legend()
    paths.append(save_figure(figure, folder / "feature_expectations.png"))

    if tables.heatmaps:
        figure, axes = plt.subplots(2, 2, figsize=(9, 8))
        for axis, (title, values) in zip(axes.ravel(), tables.heatmaps.items(), strict=True):
            image = axis.imshow(values)
            axis.set_title(title)
            axis.set_xticks([])
            axis.set_yticks([])
            figure.colorbar(image, ax=axis, fraction=0.046)
        paths.append(save_figure(figure, folder / "heatmaps.png"))
    return paths


def log_occupancy(occupancy: np.ndarray) -> np.ndarray:
    """``log10`` of the occupancy, floored at 1e-6 of its peak so empty cells stay visible.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.experiments.plots import log_occupancy
        >>> log_occupancy(np.array([10.0, 1.0, 0.0])).tolist()
        [1.0, 0.0, -5.0]
    """
    return np.log10(np.maximum(occupancy, 1e-6 * float(occupancy.max())))


# ---------------------------------------------------------------------- curves over m
#: Distinct colours for up to 12 series (matplotlib's default cycle repeats after 10).
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#000000", "#b8860b",
)  # fmt: skip
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*", "h", "p")

#: The range of each metric that :func:`plot_compare` draws: intervals are clipped to it
#: (EVD is never negative; no policy beats the optimal expert's performance ratio of 1).
METRIC_RANGES: dict[str, tuple[float | None, float | None]] = {
    "evd": (0.0, None),
    "performance": (None, 1.0),
    "misprediction": (0.0, 1.0),
}


def clipped_errors(
    means: np.ndarray, halves: np.ndarray, bounds: tuple[float | None, float | None]
) -> np.ndarray:
    """Asymmetric error bars ``[[below], [above]]`` for ``mean +- half`` clipped to ``bounds``.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.experiments.plots import clipped_errors
        >>> clipped_errors(np.array([0.5, 2.0]), np.array([1.0, 1.0]), (0.0, None)).tolist()
        [[0.5, 1.0], [1.0, 1.0]]
    """
    low, high = bounds
    below = halves if low is None else np.minimum(halves, np.maximum(means - low, 0.0))
    above = halves if high is None else np.minimum(halves, np.maximum(high - means, 0.0))
    return np.array([below, above])


def _curves_over_m(
    axis: Any,
    series: Mapping[str, Mapping[str, Any]],
    labels: Mapping[str, str],
    mean_error: Callable[[Mapping[str, Any]], tuple[float, float, float]],
    dashed: Collection[str] = (),
    bounds: tuple[float | None, float | None] = (None, None),
) -> None:
    """Draw one error-bar line per series of ``labels`` present in ``series``.

    ``series`` maps ``str(m)`` to a cell; lines run against ``m`` on a log axis labelled at the
    ``m`` drawn. ``mean_error(cell)`` gives a cell's ``(mean, error below, error above)``, the
    bars clipped to ``bounds``. A series keeps its colour and marker (its position in
    ``labels``) in every panel.
    """
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter

    drawn: set[int] = set()
    for index, (name, label) in enumerate(labels.items()):
        if name not in series:
            continue
        cells = series[name]
        ms = sorted(int(m) for m in cells)
        points = np.nan_to_num(np.array([mean_error(cells[str(m)]) for m in ms], np.float64))
        below = clipped_errors(points[:, 0], points[:, 1], bounds)[0]
        above = clipped_errors(points[:, 0], points[:, 2], bounds)[1]
        axis.errorbar(ms, points[:, 0], yerr=[below, above], capsize=3, label=label,
                      color=PALETTE[index % len(PALETTE)], marker=MARKERS[index % len(MARKERS)],
                      linestyle="--" if name in dashed else "-", elinewidth=0.8)  # fmt: skip
        drawn.update(ms)
    axis.set_xscale("log")
    # Label exactly the m drawn: matplotlib's log locator labels minor ticks in short ranges,
    # and their labels collided.
    axis.xaxis.set_major_locator(FixedLocator(sorted(drawn)))
    axis.xaxis.set_major_formatter(ScalarFormatter())
    axis.xaxis.set_minor_locator(NullLocator())
    axis.xaxis.set_minor_formatter(NullFormatter())
    axis.set_xlabel("number of expert trajectories m")


def _interval_of(metric: str) -> Callable[[Mapping[str, Any]], tuple[float, float, float]]:
    """A summary cell's interval of ``metric``.

    Its bootstrap interval ``{metric}_bootstrap = [low, high]`` where the summary has one, else
    ``[mean, half_width]`` (no half-width: 0).
    """

    def interval(cell: Mapping[str, Any]) -> tuple[float, float, float]:
        mean, half = cell[metric]
        bootstrap = cell.get(f"{metric}_bootstrap")
        if bootstrap is not None and None not in bootstrap:
            return mean, mean - bootstrap[0], bootstrap[1] - mean
        return mean, half or 0.0, half or 0.0

    return interval


#: ``compare``'s figures: metric key and axis title.
COMPARE_METRICS = {"evd": "expected value difference", "performance": "performance / expert"}


def compare_figure(
    table: Mapping[str, Any],
    metric: str,
    *,
    labels: Mapping[str, str],
    dashed: Collection[str] = (),
    backend: str | None = "Agg",
) -> Any:
    """The figure of one metric against ``m``: one panel per task, one line per algorithm.

    ``m`` is on a log axis; each line has its 95% interval over seeds: the percentile bootstrap
    interval of the mean where the table has one (it lies within the metric's range by
    construction), else the t-interval clipped to the metric's range (:data:`METRIC_RANGES`).
    EVD is drawn on a symmetric-log y axis (linear below 0.01), so that learners near 0 stay
    visible beside baselines one or two orders of magnitude above them.

    Args:
        table: ``table[task][algorithm][str(m)][metric] = [mean, half_width]`` (``compare``'s
            summary table).
        metric: ``"evd"`` or ``"performance"``.
        labels: the algorithms to draw, in legend order, and their legend labels.
        dashed: algorithms drawn with dashed lines (the baselines).
        backend: see :func:`pyplot`.
    """
    if metric not in COMPARE_METRICS:
        raise ValueError(f"metric must be one of {sorted(COMPARE_METRICS)}, got {metric!r}")
    plt = pyplot(backend=backend)
    figure, axes = plt.subplots(1, len(table), figsize=(4.5 * len(table) + 2.5, 4.2),
                                squeeze=False, layout="constrained")  # fmt: skip
    for axis, (task, algorithms) in zip(axes[0], table.items(), strict=True):
        _curves_over_m(axis, algorithms, labels, _interval_of(metric), dashed,
                       METRIC_RANGES[metric])  # fmt: skip
        if metric == "evd":
            axis.set_yscale("symlog", linthresh=0.01)
            axis.set_ylim(0.0, 2.0 * axis.get_ylim()[1])  # room above the top line's bars
        axis.set_ylabel(COMPARE_METRICS[metric])
        axis.set_title(task)
        axis.grid(alpha=0.3)
    handles, names = axes[0][0].get_legend_handles_labels()
    figure.legend(handles, names, loc="outside right center", fontsize=8)
    return figure


def plot_compare(
    table: Mapping[str, Any],
    out: Path,
    *,
    labels: Mapping[str, str],
    dashed: Collection[str] = (),
) -> list[Path]:
    """``evd.png`` and ``performance.png`` (:func:`compare_figure`) in ``out``.

    Args:
        table: ``table[task][algorithm][str(m)][metric] = [mean, half_width]`` (``compare``'s
            summary table).
        out: the directory to write to.
        labels: the algorithms to draw, in legend order, and their legend labels.
        dashed: algorithms drawn with dashed lines (the baselines).
    """
    paths = []
    for metric in COMPARE_METRICS:
        figure = compare_figure(table, metric, labels=labels, dashed=dashed)
        figure.savefig(out / f"{metric}.png", dpi=100, bbox_inches="tight")
        pyplot().close(figure)
        paths.append(out / f"{metric}.png")
    return paths


# ---------------------------------------------------------------------- the gridworld figures
def plot_performance_against_m(
    fig4: Mapping[str, Mapping[str, Mapping[str, Any]]],
    path: Path,
    *,
    labels: Mapping[str, str],
    title: str,
) -> Path:
    """The paper's Fig. 4: performance / expert against the number of expert trajectories.

    Performance is the best policy in the set's, with its standard error; one line per method.

    Args:
        fig4: ``fig4[method][str(m)]`` with ``best`` and ``best_se``.
        path: the PNG to write.
        labels: the methods to draw, in legend order, and their legend labels.
        title: the figure's title.
    """
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(7, 5))
    _curves_over_m(
        axis, fig4, labels, lambda cell: (cell["best"], cell["best_se"], cell["best_se"])
    )
    axis.set_ylabel("performance / expert performance")
    axis.set_title(title)
    axis.legend(fontsize=8)
    return save_figure(figure, path)


def plot_margin_curves(fig3: Mapping[str, Mapping[str, Any]], path: Path, *, title: str) -> Path:
    """The paper's Fig. 3: the ``(1 - gamma)`` distance to ``mu_E`` per iteration.

    On a log y axis, one line per algorithm with standard-error bars.

    Args:
        fig3: ``fig3[algorithm][str(iteration)] = [mean, standard_error]``.
        path: the PNG to write.
        title: the figure's title.
    """
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(7, 5))
    for algorithm, curve in fig3.items():
        iterations = sorted(int(i) for i in curve)
        means = np.array([curve[str(i)][0] for i in iterations])
        errors = np.array([curve[str(i)][1] for i in iterations])
        label = algorithm.replace("_", "-")
        axis.errorbar(iterations, means, yerr=errors, capsize=2, label=label)
    axis.set_yscale("log")
    axis.set_xlabel("iteration")
    axis.set_ylabel("(1 - gamma) distance to the expert's feature expectations")
    axis.set_title(title)
    axis.legend()
    return save_figure(figure, path)
