"""``compare``'s statistics and report.

Per-cell rows summarised over seeds (:func:`summarize`), the target check (:func:`target_check`),
the Markdown tables (:func:`format_table`) and the returned summary object
(:class:`CompareSummary`).
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.experiments.compare.settings import (
    ALGORITHMS,
    BASELINES,
    LABELS,
    LEARNERS,
    NOTES,
)
from apprenticeship.experiments.report import (
    confidence_interval,
    format_interval,
    markdown_header,
    markdown_row,
)

#: The metrics of ``table.md``: summary key, title and decimals.
TABLE_METRICS = (
    ("evd", "EVD (lower is better)", 3),
    ("performance", "performance / expert", 3),
    ("misprediction", "misprediction rate", 3),
    ("performance_soft", "performance / expert of the learned soft policy (entropy methods)", 3),
    ("seconds", "wall time of the algorithm (s)", 2),
)


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Means and 95% intervals over seeds: ``table[task][algorithm][str(m)][metric]``.

    Each metric (``evd``, ``performance``, ``misprediction``) holds ``[mean, half_width]`` of
    the Student-t interval (the tables') and ``{metric}_bootstrap`` the percentile bootstrap
    interval ``[low, high]`` of the mean (:func:`bootstrap_interval`, the figures'); ``seconds``
    holds the mean wall time and ``n`` the number of seeds; ``performance_soft`` is there only
    for algorithms with a soft policy; ``diverged`` and ``not_converged``
    count the seeds whose fit diverged or stopped short of its stopping rule without diverging
    (MaxEnt, MCE), and ``random_performance`` is the uniformly random policy's mean
    performance (``None`` where no row has one).

    Args:
        rows: the rows of ``compare.csv`` (dicts with ``task``, ``algorithm``, ``m`` and metrics).
    """
    table: dict[str, Any] = {}
    groups: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["task"], row["algorithm"], int(row["m"])), []).append(row)
    for (task, algorithm, m), members in groups.items():
        entry: dict[str, Any] = {"n": len(members)}
        soft = any(row.get("performance_soft") is not None for row in members)
        for metric in ("evd", "performance", "misprediction", *(("performance_soft",) * soft)):
            values = [row.get(metric) for row in members]
            entry[metric] = list(confidence_interval(values))
            entry[f"{metric}_bootstrap"] = list(bootstrap_interval(values))
        entry["seconds"] = statistics.fmean(float(row["seconds"]) for row in members)
        entry["diverged"] = sum(row.get("diverged") is True for row in members)
        entry["not_converged"] = sum(
            row.get("converged") is False and row.get("diverged") is not True for row in members
        )
        random = [row.get("random_performance") for row in members]
        kept = [float(value) for value in random if value is not None]
        entry["random_performance"] = statistics.fmean(kept) if kept else None
        table.setdefault(task, {}).setdefault(algorithm, {})[str(m)] = entry
    return table


def bootstrap_interval(
    values: Sequence[float | None], *, resamples: int = 2000, seed: int = 0
) -> tuple[float | None, float | None]:
    """The 95% percentile bootstrap interval of the mean of ``values`` (``None`` / NaN dropped).

    It lies within ``[min(values), max(values)]``, so it never leaves the metric's range (an
    EVD's interval stays non-negative, where a t-interval over two seeds ran to -200). Written
    here rather than with ``scipy.stats.bootstrap``, which warns on the constant and two-value
    samples these tables hold; a fixed random seed makes it deterministic.

    Args:
        values: the per-seed values.
        resamples: the number of bootstrap resamples.
        seed: the resampling generator's seed.

    Returns:
        ``(low, high)``; ``(None, None)`` when no value is kept.

    Example:
        >>> from apprenticeship.experiments.compare.summary import bootstrap_interval
        >>> bootstrap_interval([1.0, 1.0, 1.0])
        (1.0, 1.0)
        >>> low, high = bootstrap_interval([0.0, 1.0, 2.0, 3.0])
        >>> 0.0 <= low < 1.5 < high <= 3.0
        True
    """
    kept = np.array([float(v) for v in values if v is not None and math.isfinite(float(v))])
    if kept.size == 0:
        return None, None
    rng = np.random.default_rng(seed)
    means = kept[rng.integers(0, kept.size, size=(resamples, kept.size))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(max(low, kept.min())), float(min(high, kept.max()))


def _demonstration_counts(algorithms: Mapping[str, Mapping[str, Any]]) -> list[int]:
    """The numbers of demonstrations ``m`` in one task's table, increasing."""
    return sorted({int(m) for cells in algorithms.values() for m in cells})


def target_check(
    table: Mapping[str, Any], *, task_prefix: str = "objectworld", minimum_m: int = 64
) -> list[dict[str, Any]]:
    """Whether the best of our algorithms beats every behavioural-cloning baseline in mean EVD.

    One entry per matching task and ``m >= minimum_m`` where both kinds ran: the best learner,
    the best baseline, their mean EVDs and ``holds``.

    Args:
        table: :func:`summarize`'s table.
        task_prefix: tasks whose label starts with it.
        minimum_m: the smallest ``m`` checked.
    """
    checks = []
    for task, algorithms in table.items():
        if not task.startswith(task_prefix):
            continue
        for m in (m for m in _demonstration_counts(algorithms) if m >= minimum_m):
            scores = {
                name: cells[str(m)]["evd"][0]
                for name, cells in algorithms.items()
                if str(m) in cells
            }
            ours = {name: scores[name] for name in LEARNERS if name in scores}
            theirs = {name: scores[name] for name in BASELINES if name in scores}
            if not ours or not theirs:
                continue
            best = min(ours, key=ours.__getitem__)
            rival = min(theirs, key=theirs.__getitem__)
            checks.append(
                {
                    "task": task,
                    "m": m,
                    "best_learner": best,
                    "best_learner_evd": ours[best],
                    "best_baseline": rival,
                    "best_baseline_evd": theirs[rival],
                    "holds": ours[best] < theirs[rival],
                }
            )
    return checks


def format_table(summary: Mapping[str, Any]) -> str:
    """The Markdown report of :func:`~apprenticeship.experiments.compare.run_compare`'s summary.

    Per task: EVD, performance / expert, misprediction rate and the entropy methods' soft
    policies' performance / expert (mean ± half-width of the 95% t-interval over seeds) and the
    mean wall time, one row per algorithm and one column per ``m``, the lowest mean EVD other
    than the expert's in bold; cells marked where a fit diverged (†) or stopped short of its
    stopping rule (‡) in some seed, or where the mean performance is at or below the uniformly
    random policy's (°), with a footnote per mark and the task's notes
    (:data:`~apprenticeship.experiments.compare.settings.NOTES`); then the target check
    (:func:`target_check`) and the cell count and run time.

    Args:
        summary: the summary ``run_compare`` returns (``table``, ``rows``, ``seconds``;
            ``target`` and ``computed`` are optional).
    """
    lines: list[str] = []
    for task, algorithms in summary["table"].items():
        lines += _task_tables(task, algorithms)
    for check in summary.get("target", []):
        verdict = "holds" if check["holds"] else "does NOT hold"
        lines.append(
            f"target ({check['task']}, m = {check['m']}): best learner {check['best_learner']} "
            f"EVD {check['best_learner_evd']:.3f} vs best baseline {check['best_baseline']} "
            f"{check['best_baseline_evd']:.3f}: {verdict}"
        )
    lines.append(
        f"{len(summary['rows'])} cells ({summary.get('computed', 0)} computed in this run), "
        f"{summary['seconds']:.0f} s"
    )
    return "\n".join(lines)


def _best_evd(algorithms: Mapping[str, Mapping[str, Any]], ms: Sequence[int]) -> dict[int, str]:
    """For every ``m``, the algorithm other than the expert with the lowest finite mean EVD."""
    best: dict[int, str] = {}
    for m in ms:
        scores = [
            (cells[str(m)]["evd"][0], name)
            for name, cells in algorithms.items()
            if name != "expert" and str(m) in cells and math.isfinite(cells[str(m)]["evd"][0])
        ]
        if scores:
            best[m] = min(scores)[1]
    return best


#: The marks of flagged cells: a diverged fit, one short of its stopping rule, and a mean
#: performance at or below the uniformly random policy's.
DIVERGED_MARK, NOT_CONVERGED_MARK, RANDOM_MARK = "†", "‡", "°"


def _at_random_level(entry: Mapping[str, Any], metric: str = "performance") -> bool:
    """Whether a cell's mean ``metric`` (a performance) is at or below the random policy's."""
    random, performance = entry.get("random_performance"), entry[metric][0]
    return (
        random is not None
        and performance is not None
        and math.isfinite(performance)
        and performance <= random
    )


def _marks(entry: Mapping[str, Any], metric: str) -> str:
    """The footnote marks of one cell of the table of ``metric``."""
    marks = DIVERGED_MARK if entry.get("diverged") else ""
    marks += NOT_CONVERGED_MARK if entry.get("not_converged") else ""
    performances = ("performance", "performance_soft")
    marks += RANDOM_MARK if metric in performances and _at_random_level(entry, metric) else ""
    return f" {marks}" if marks else ""


def _has_soft_policy(cells: Mapping[str, Mapping[str, Any]]) -> bool:
    """Whether an algorithm's cells hold a soft policy's performance (MaxEnt, MCE, deep MaxEnt)."""
    return any(
        "performance_soft" in entry and math.isfinite(entry["performance_soft"][0])
        for entry in cells.values()
    )


def _task_tables(task: str, algorithms: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """One task's heading, its table per metric and the footnotes of its flagged cells."""
    ms = _demonstration_counts(algorithms)
    seeds = max(entry["n"] for cells in algorithms.values() for entry in cells.values())
    best = _best_evd(algorithms, ms)
    lines = [f"## {task} ({seeds} seeds; ± is the 95% t-interval's half-width)", ""]
    for metric, title, digits in TABLE_METRICS:
        lines += [f"{title}:", "", *markdown_header(["algorithm", *(f"m = {m}" for m in ms)])]
        for name in (name for name in ALGORITHMS if name in algorithms):
            if metric == "performance_soft" and not _has_soft_policy(algorithms[name]):
                continue
            entries = []
            for m in ms:
                entry = algorithms[name].get(str(m))
                text = "" if entry is None else format_interval(entry[metric], digits)
                if entry is not None and metric == "evd" and best.get(m) == name:
                    text = f"**{text}**"
                if entry is not None and metric != "seconds":
                    text += _marks(entry, metric)
                entries.append(text)
            lines.append(markdown_row([LABELS[name], *entries]))
        lines.append("")
    return lines + _footnotes(task, algorithms, ms)


def _footnotes(
    task: str, algorithms: Mapping[str, Mapping[str, Any]], ms: Sequence[int]
) -> list[str]:
    """What each mark in one task's tables means, and where it occurs.

    Also why a method is known to do poorly on the task
    (:data:`~apprenticeship.experiments.compare.settings.NOTES`).
    """

    def where(flagged: Any) -> str:
        cells = [
            f"{LABELS[name]} at m = {m}{flagged(algorithms[name][str(m)])}"
            for name in ALGORITHMS
            if name in algorithms
            for m in ms
            if str(m) in algorithms[name] and flagged(algorithms[name][str(m)]) is not None
        ]
        return "; ".join(cells)

    def counted(key: str) -> Any:
        return lambda entry: f" ({entry[key]} of {entry['n']} seeds)" if entry.get(key) else None

    lines = []
    diverged = where(counted("diverged"))
    if diverged:
        lines.append(
            f"{DIVERGED_MARK} the fit diverged (its weights grew without bound, so they are no "
            f"maximiser and the scored policy is a near-deterministic by-product): {diverged}."
        )
    short = where(counted("not_converged"))
    if short:
        lines.append(
            f"{NOT_CONVERGED_MARK} the optimiser stopped at its iteration cap or on round-off "
            f"before its stopping rule: {short}."
        )

    def random_level(entry: Mapping[str, Any]) -> str | None:
        which = [
            policy
            for metric, policy in (("performance", "scored"), ("performance_soft", "soft"))
            if metric in entry and _at_random_level(entry, metric)
        ]
        if not which:
            return None
        return f" ({' and '.join(which)} policy; random {entry['random_performance']:.3f})"

    random = where(random_level)
    if random:
        lines.append(
            f"{RANDOM_MARK} mean performance at or below the uniformly random policy's: {random}."
        )
    for (label, name), note in NOTES.items():
        if task == label and name in algorithms:
            lines.append(f"{LABELS[name]}: {note}")
    return [item for line in lines for item in (line, "")]


class CompareSummary(dict[str, Any]):
    """What :func:`~apprenticeship.experiments.compare.run_compare` returns.

    The summary dict (``rows``, ``table``, ``target``, ``computed``, ``seconds``, ``settings``;
    exactly what ``summary.json`` holds, so ``json.dumps`` and ``summary["table"]`` work as on a
    dict), with a short ``repr``, :meth:`plot` and :meth:`to_dataframe`.

    It subclasses ``dict`` rather than being a frozen dataclass so that every existing reader
    of the summary (the CLI's ``--json``, the tests, ``summary.json``) keeps working unchanged.

    Example:
        >>> from apprenticeship.experiments.compare.summary import CompareSummary
        >>> row = {"task": "t", "algorithm": "mimic", "m": 4, "seed": 0, "evd": 0.5,
        ...        "performance": 0.9, "misprediction": 0.1, "seconds": 0.01}
        >>> CompareSummary({"rows": [row], "table": summarize([row]), "seconds": 1.0})
        CompareSummary(1 cells; tasks ['t']; algorithms ['mimic']; m [4]; 1 seeds; 1 s)
    """

    @classmethod
    def load(cls, directory: str | Path) -> CompareSummary:
        """Read the ``summary.json`` that a ``compare`` run wrote into ``directory``."""
        path = Path(directory) / "summary.json"
        try:
            return cls(json.loads(path.read_text()))
        except (OSError, ValueError) as error:
            raise ValueError(
                f"{path} is not a readable compare summary ({error}); run "
                "`apprenticeship compare --out DIR` first"
            ) from error

    def __repr__(self) -> str:
        rows = self.get("rows", [])
        tasks = list(dict.fromkeys(row["task"] for row in rows))
        algorithms = list(dict.fromkeys(row["algorithm"] for row in rows))
        ms = sorted({int(row["m"]) for row in rows})
        seeds = len({row["seed"] for row in rows})
        return (
            f"CompareSummary({len(rows)} cells; tasks {tasks}; algorithms {algorithms}; m {ms}; "
            f"{seeds} seeds; {self.get('seconds', 0.0):.0f} s)"
        )

    def plot(self, metric: str = "evd") -> Any:
        """The figure of ``metric`` against ``m``, one panel per task; needs matplotlib.

        ``metric`` is ``"evd"`` or ``"performance"``
        (:func:`~apprenticeship.experiments.plots.compare_figure`).

        Returns:
            The ``matplotlib.figure.Figure`` (drawn with the session's backend).
        """
        from apprenticeship.experiments.plots import compare_figure

        return compare_figure(self["table"], metric, labels=LABELS, dashed=BASELINES, backend=None)

    def to_dataframe(self) -> Any:
        """The per-cell rows (``compare.csv``'s) as a ``pandas.DataFrame``; needs pandas."""
        from apprenticeship._extras import require_extra

        pd = require_extra("pandas", "to_dataframe()")
        return pd.DataFrame(list(self["rows"]))
