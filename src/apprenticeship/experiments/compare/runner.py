"""Running ``apprenticeship compare``: its sweep cells and the whole run with its files.

One sweep cell per (task, seed, ``m``, algorithm) (:func:`compare_cells`, :func:`compare_cell`) and
the whole run (:func:`run_compare`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import time
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from apprenticeship.data.storage import atomic_write, holds_directory_lock
from apprenticeship.experiments.compare.learners import applies, learner
from apprenticeship.experiments.compare.settings import (
    BASELINES,
    CSV_COLUMNS,
    LABELS,
    CompareSettings,
)
from apprenticeship.experiments.compare.summary import (
    CompareSummary,
    format_table,
    summarize,
    target_check,
)
from apprenticeship.experiments.compare.tasks import TaskSpec, build_task, task_demonstrations
from apprenticeship.experiments.plots import plot_compare
from apprenticeship.experiments.report import write_csv
from apprenticeship.experiments.sweep import Cell, Executor, cell_digest, load_store, run_sweep
from apprenticeship.feature_expectations import expected_return
from apprenticeship.metrics import expected_value_difference, misprediction_rate
from apprenticeship.tabular.mdp import StateRewards

#: What a stored cell holds (checked when the store is read).
CELL_FIELDS = {
    **dict.fromkeys(("evd", "misprediction", "seconds", "value", "expert_value"), "number"),
    **dict.fromkeys(("performance", "evd_soft", "performance_soft"), "number?"),
    "iterations": "count?",
}


def compare_cell(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Learn with one algorithm on one task instance and ``m``, and score it (a sweep cell).

    Args:
        parameters: ``task``, ``seed``, ``m``, ``algorithm``, the task's ``size`` (and
            ``macrocell``) and the algorithm's settings (see :func:`compare_cells`).

    Returns:
        ``evd``, ``performance``, ``misprediction``, ``seconds``, ``value``, ``expert_value``,
        ``iterations``, the soft policy's ``evd_soft`` and ``performance_soft``, the fit's
        ``converged`` and ``diverged``, and ``random_performance`` (the uniformly random
        policy's ``J / J(expert)``); ``None`` where one does not apply.

    Example:
        >>> from apprenticeship.experiments.compare import compare_cell
        >>> result = compare_cell({"task": "gridworld", "size": 8, "macrocell": 4, "seed": 0,
        ...                        "m": 4, "algorithm": "expert"})
        >>> result["evd"], result["performance"], result["misprediction"]
        (0.0, 1.0, 0.0)
    """
    spec = TaskSpec.from_parameters(parameters)
    entry = learner(str(parameters["algorithm"]))
    task = build_task(spec)
    demonstrations = task_demonstrations(spec, int(parameters["m"]))
    start = time.perf_counter()
    learned = entry.learn(task, demonstrations, parameters)
    seconds = time.perf_counter() - start
    mdp, reward = task.mdp, StateRewards(task.true_reward)
    value = expected_return(mdp, learned.policy, reward)
    result: dict[str, Any] = {
        "evd": expected_value_difference(mdp, reward, learned.policy),
        "performance": _ratio(value, task.expert_value),
        "misprediction": misprediction_rate(mdp, reward, learned.policy),
        "seconds": seconds,
        "value": value,
        "expert_value": task.expert_value,
        "iterations": learned.iterations,
        "evd_soft": None,
        "performance_soft": None,
        "converged": learned.converged,
        "diverged": learned.diverged,
        "random_performance": _ratio(task.random_value, task.expert_value),
    }
    if learned.soft_policy is not None:
        result["evd_soft"] = expected_value_difference(mdp, reward, learned.soft_policy)
        result["performance_soft"] = _ratio(
            expected_return(mdp, learned.soft_policy, reward), task.expert_value
        )
    return result


def _ratio(value: float, expert_value: float) -> float | None:
    return value / expert_value if expert_value > 0 else None


def compare_cells(settings: CompareSettings) -> list[Cell]:
    """The sweep cells of ``settings``, ordered by task, seed, ``m`` and algorithm.

    A key reads ``task/size/seed=S/m=M/algorithm#digest`` (``/H=8`` after the size for a
    custom objectworld horizon); the digest hashes the cell's parameters,
    so a store shared by runs with other settings (``--quick``, other iteration caps) never
    serves a result computed under different ones.

    Args:
        settings: what to run.

    Example:
        >>> from apprenticeship.experiments.compare import CompareSettings, compare_cells
        >>> cells = compare_cells(CompareSettings(tasks=("frozenlake",), demonstrations=(4,),
        ...                                       seeds=1, algorithms=("expert", "mimic")))
        >>> [cell.key.split("#")[0] for cell in cells]
        ['frozenlake/seed=0/m=4/expert', 'frozenlake/seed=0/m=4/mimic']
    """
    cells = []
    for name in settings.tasks:
        task_parameters = settings.task_parameters(name)
        size = f"/{task_parameters['size']}" if "size" in task_parameters else ""
        size += f"/H={task_parameters['horizon']}" if "horizon" in task_parameters else ""
        for seed in range(settings.first_seed, settings.first_seed + settings.seeds):
            for m in settings.demonstrations:
                for algorithm in settings.algorithms:
                    if not applies(name, algorithm):
                        continue
                    parameters = {
                        "task": name, **task_parameters, "seed": seed, "m": m,
                        "algorithm": algorithm, **learner(algorithm).parameters(settings),
                    }  # fmt: skip
                    digest = hashlib.sha1(
                        json.dumps(parameters, sort_keys=True).encode()
                    ).hexdigest()[:8]
                    key = f"{name}{size}/seed={seed}/m={m}/{algorithm}#{digest}"
                    cells.append(Cell(key, parameters))
    return cells


@holds_directory_lock("out", "compare")
def run_compare(
    settings: CompareSettings,
    out: str | Path,
    *,
    executor: Executor = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    plots: bool = True,
) -> CompareSummary:
    """Run every cell through the sweep runner; write the CSV, table, summary and plots.

    Args:
        settings: what to run.
        out: the output directory (created; its ``cells.jsonl`` is resumed from).
        executor: ``"process"``, ``"serial"`` or ``"ray"`` (see :func:`run_sweep`).
        workers: processes for ``"process"`` (default: all cores).
        address: a Ray cluster address.
        progress: show the sweep's progress bar on a terminal.
        plots: write ``evd.png`` and ``performance.png`` (skipped without matplotlib).

    Returns:
        The summary, a :class:`CompareSummary` (a dict): ``rows`` (one per cell), ``table``
        (per task, algorithm and ``m``: means and 95% intervals), ``target``
        (:func:`target_check`), ``computed`` (cells run now, not from the store), ``seconds``
        and ``settings``.
    """
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    cells = compare_cells(settings)
    store = directory / "cells.jsonl"
    before = set(load_store(store))
    results = run_sweep(
        compare_cell, cells, store=store, executor=executor, workers=workers, address=address,
        progress=progress, description="compare cells", fields=CELL_FIELDS,
    )  # fmt: skip
    rows = [_row(settings, cell, results[cell.key]) for cell in cells]
    write_csv(directory / "compare.csv", rows, CSV_COLUMNS)
    table = summarize(rows)
    summary: dict[str, Any] = {
        "rows": rows,
        "table": table,
        "target": target_check(table),
        "computed": sum(f"{cell.key}#{cell_digest(cell)}" not in before for cell in cells),
        "seconds": time.perf_counter() - start,
        "settings": asdict(settings),
    }
    atomic_write(directory / "table.md", (format_table(summary) + "\n").encode())
    atomic_write(directory / "summary.json", json.dumps(summary, indent=2).encode())
    if plots:
        with contextlib.suppress(ImportError):  # plots need the `plots` extra
            plot_compare(table, directory, labels=LABELS, dashed=BASELINES)
    return CompareSummary(summary)


def _row(settings: CompareSettings, cell: Cell, result: Mapping[str, Any]) -> dict[str, Any]:
    """One row of ``compare.csv``.

    The cell's task label, algorithm, ``m`` and seed, then its results.
    """
    parameters = cell.parameters
    name = parameters["task"]
    label = TaskSpec.from_parameters(
        {"task": name, "seed": 0, **settings.task_parameters(name)}
    ).label
    return {
        "task": label,
        "algorithm": parameters["algorithm"],
        "m": parameters["m"],
        "seed": parameters["seed"],
        **{column: result.get(column) for column in CSV_COLUMNS[4:]},
    }
