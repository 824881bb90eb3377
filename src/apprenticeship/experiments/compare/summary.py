"""``compare``'s statistics and report: per-cell rows summarised over seeds (:func:`summarize`),
the target check (:func:`target_check`) and the Markdown tables (:func:`format_table`)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from typing import Any

from apprenticeship.experiments.compare.settings import ALGORITHMS, BASELINES, LABELS, LEARNERS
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
    ("seconds", "wall time of the algorithm (s)", 2),
)


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Means and 95% intervals over seeds: ``table[task][algorithm][str(m)][metric]``.

    Each metric (``evd``, ``performance``, ``misprediction``) holds ``[mean, half_width]``;
    ``seconds`` holds the mean wall time and ``n`` the number of seeds.

    Args:
        rows: the rows of ``compare.csv`` (dicts with ``task``, ``algorithm``, ``m`` and metrics).
    """
    table: dict[str, Any] = {}
    groups: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["task"], row["algorithm"], int(row["m"])), []).append(row)
    for (task, algorithm, m), members in groups.items():
        entry: dict[str, Any] = {"n": len(members)}
        for metric in ("evd", "performance", "misprediction"):
            entry[metric] = list(confidence_interval([row[metric] for row in members]))
        entry["seconds"] = statistics.fmean(float(row["seconds"]) for row in members)
        table.setdefault(task, {}).setdefault(algorithm, {})[str(m)] = entry
    return table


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

    Per task: EVD, performance / expert and misprediction rate (mean ± half-width of the 95%
    t-interval over seeds) and the mean wall time, one row per algorithm and one column per
    ``m``, the lowest mean EVD other than the expert's in bold; then the target check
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


def _task_tables(task: str, algorithms: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """One task's heading and its table per metric."""
    ms = _demonstration_counts(algorithms)
    seeds = max(entry["n"] for cells in algorithms.values() for entry in cells.values())
    best = _best_evd(algorithms, ms)
    lines = [f"## {task} ({seeds} seeds; ± is the 95% t-interval's half-width)", ""]
    for metric, title, digits in TABLE_METRICS:
        lines += [f"{title}:", "", *markdown_header(["algorithm", *(f"m = {m}" for m in ms)])]
        for name in (name for name in ALGORITHMS if name in algorithms):
            entries = []
            for m in ms:
                entry = algorithms[name].get(str(m))
                text = "" if entry is None else format_interval(entry[metric], digits)
                if entry is not None and metric == "evd" and best.get(m) == name:
                    text = f"**{text}**"
                entries.append(text)
            lines.append(markdown_row([LABELS[name], *entries]))
        lines.append("")
    return lines
