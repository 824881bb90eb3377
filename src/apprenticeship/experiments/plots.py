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


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend.

    Raises:
        ImportError: without matplotlib (the ``plots`` extra), saying how to install it.
    """
    from apprenticeship._extras import require_extra

    require_extra("matplotlib", "plots").use("Agg")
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
    """What :func:`plot_run_figures` draws for one apprenticeship run, already on the plotted
    scale (the ``(1 - gamma)``-scaled one when the run knows its ``gamma``).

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
    """Write ``margins.png``, ``feature_expectations.png`` and, with heatmaps, ``heatmaps.png``
    into ``folder``; return their paths.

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
def _curves_over_m(
    axis: Any,
    series: Mapping[str, Mapping[str, Any]],
    labels: Mapping[str, str],
    mean_error: Callable[[Mapping[str, Any]], tuple[float, float]],
    dashed: Collection[str] = (),
) -> None:
    """One error-bar line per series of ``labels`` present in ``series`` (``{str(m): cell}``),
    against ``m`` on a log axis; ``mean_error(cell)`` gives a cell's ``(mean, error)``."""
    for name, label in labels.items():
        if name not in series:
            continue
        cells = series[name]
        ms = sorted(int(m) for m in cells)
        points = [mean_error(cells[str(m)]) for m in ms]
        axis.errorbar(ms, [mean for mean, _ in points], yerr=[error for _, error in points],
                      marker="o", capsize=3, label=label,
                      linestyle="--" if name in dashed else "-")  # fmt: skip
    axis.set_xscale("log")
    axis.set_xlabel("number of expert trajectories m")


def _interval_of(metric: str) -> Callable[[Mapping[str, Any]], tuple[float, float]]:
    """Reads a summary cell's ``[mean, half_width]`` of ``metric`` (no half-width: 0)."""

    def interval(cell: Mapping[str, Any]) -> tuple[float, float]:
        mean, half = cell[metric]
        return mean, half or 0.0

    return interval


def plot_compare(
    table: Mapping[str, Any],
    out: Path,
    *,
    labels: Mapping[str, str],
    dashed: Collection[str] = (),
) -> list[Path]:
    """``evd.png`` and ``performance.png``: the metric against ``m`` (log x), one panel per task
    and one line per algorithm with its 95% interval as error bars.

    Args:
        table: ``table[task][algorithm][str(m)][metric] = [mean, half_width]`` (``compare``'s
            summary table).
        out: the directory to write to.
        labels: the algorithms to draw, in legend order, and their legend labels.
        dashed: algorithms drawn with dashed lines (the baselines).
    """
    plt = pyplot()
    paths = []
    for metric, title in (
        ("evd", "expected value difference"),
        ("performance", "performance / expert"),
    ):
        figure, axes = plt.subplots(1, len(table), figsize=(5.5 * len(table), 4.5), squeeze=False)
        for axis, (task, algorithms) in zip(axes[0], table.items(), strict=True):
            _curves_over_m(axis, algorithms, labels, _interval_of(metric), dashed)
            axis.set_ylabel(title)
            axis.set_title(task)
        axes[0][0].legend(fontsize=7)
        paths.append(save_figure(figure, out / f"{metric}.png"))
    return paths


# ---------------------------------------------------------------------- the gridworld figures
def plot_performance_against_m(
    fig4: Mapping[str, Mapping[str, Mapping[str, Any]]],
    path: Path,
    *,
    labels: Mapping[str, str],
    title: str,
) -> Path:
    """The paper's Fig. 4: performance / expert (best policy in the set, with its standard
    error) against the number of expert trajectories, one line per method.

    Args:
        fig4: ``fig4[method][str(m)]`` with ``best`` and ``best_se``.
        path: the PNG to write.
        labels: the methods to draw, in legend order, and their legend labels.
        title: the figure's title.
    """
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(7, 5))
    _curves_over_m(axis, fig4, labels, lambda cell: (cell["best"], cell["best_se"]))
    axis.set_ylabel("performance / expert performance")
    axis.set_title(title)
    axis.legend(fontsize=8)
    return save_figure(figure, path)


def plot_margin_curves(fig3: Mapping[str, Mapping[str, Any]], path: Path, *, title: str) -> Path:
    """The paper's Fig. 3: the ``(1 - gamma)`` distance to ``mu_E`` per iteration (log y), one
    line per algorithm with standard-error bars.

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
