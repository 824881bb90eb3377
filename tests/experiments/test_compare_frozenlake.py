"""``compare``'s FrozenLake task.

Absorbing terminal states (the sink model left MaxEnt's and MCE's greedy policies at performance 0)
and the table's marks for fits that diverged, stopped short or score at the random policy's level.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from apprenticeship.experiments.compare import (
    CompareSettings,
    TaskSpec,
    build_task,
    compare_cell,
    compare_cells,
    format_table,
    learner,
    summarize,
)
from apprenticeship.feature_expectations import expected_return
from apprenticeship.tabular.mdp import StateRewards
from apprenticeship.tabular.policies import TabularPolicy


def _mce_cell(settings: CompareSettings, seed: int, m: int) -> dict[str, Any]:
    parameters = {
        "task": "frozenlake", **settings.task_parameters("frozenlake"), "seed": seed, "m": m,
        "algorithm": "mce", **learner("mce").parameters(settings),
    }  # fmt: skip
    return compare_cell(parameters)


def test_mce_on_frozenlake_beats_the_random_policy() -> None:
    # The sink model (the old default) scored this cell 0.000: the optimal policy for MCE's
    # reward stayed on the ice forever. With absorbing terminal states it reaches the goal.
    cell = _mce_cell(CompareSettings(), seed=0, m=16)
    lake = build_task(TaskSpec("frozenlake", seed=0))
    uniform = TabularPolicy(np.full((lake.mdp.n_states, lake.mdp.n_actions), 0.25))
    random = expected_return(lake.mdp, uniform, StateRewards(lake.true_reward))
    assert cell["random_performance"] == pytest.approx(random / lake.expert_value)
    assert cell["converged"] is True and cell["diverged"] is False
    assert cell["performance"] > 0.9 > 0.1 > cell["random_performance"]
    assert cell["performance_soft"] > 0.9


def test_the_sink_model_leaves_the_greedy_mce_policy_on_the_ice() -> None:
    # Kept as an option to document the cause: a fit that converges, whose soft policy reaches
    # the goal, and whose reward's optimal policy never does.
    cell = _mce_cell(CompareSettings(frozenlake_terminal="sink"), seed=0, m=16)
    assert cell["converged"] is True
    assert cell["performance"] == 0.0 < cell["random_performance"] < cell["performance_soft"]


def test_both_terminal_models_give_every_policy_the_same_true_value() -> None:
    # J = E[gamma^T], T the step the goal is reached: 1 once (sink) or 1 - gamma for ever
    # after (absorbing).
    absorbing = build_task(TaskSpec("frozenlake", seed=0))
    sink = build_task(TaskSpec("frozenlake", seed=0, terminal="sink"))
    assert (absorbing.mdp.n_states, sink.mdp.n_states) == (16, 17)
    assert absorbing.expert_value == pytest.approx(sink.expert_value, rel=1e-10)
    assert absorbing.random_value == pytest.approx(sink.random_value, rel=1e-10)
    rng = np.random.default_rng(0)
    probabilities = rng.dirichlet(np.ones(4), size=16)
    values = [
        expected_return(task.mdp, TabularPolicy(rows), StateRewards(task.true_reward))
        for task, rows in ((absorbing, probabilities),
                           (sink, np.vstack([probabilities, np.full((1, 4), 0.25)])))
    ]  # fmt: skip
    assert values[0] == pytest.approx(values[1], rel=1e-10)


def test_the_terminal_model_is_part_of_the_cell_digest() -> None:
    settings = CompareSettings(tasks=("frozenlake",), algorithms=("expert",), seeds=1,
                               demonstrations=(4,))  # fmt: skip
    old = compare_cells(replace(settings, frozenlake_terminal="sink"))
    new = compare_cells(settings)
    assert {cell.key for cell in old}.isdisjoint(cell.key for cell in new)
    with pytest.raises(ValueError, match="frozenlake_terminal must be one of absorbing, sink"):
        CompareSettings(frozenlake_terminal="loop")  # type: ignore[arg-type]


def _row(seed: int, **fields: Any) -> dict[str, Any]:
    return {"task": "frozenlake 4x4", "algorithm": "mce", "m": 4, "seed": seed, "evd": 0.3,
            "performance": 0.0, "misprediction": 0.1, "seconds": 0.1,
            "random_performance": 0.023, **fields}  # fmt: skip


def test_the_table_marks_diverged_short_and_random_level_fits() -> None:
    rows = [
        _row(0, diverged=True, converged=False, performance_soft=0.9),
        _row(1, diverged=False, converged=False, performance_soft=0.01),
        {**_row(0), "algorithm": "mimic", "performance": 0.9, "evd": 0.01},
        {**_row(1), "algorithm": "mimic", "performance": 0.8, "evd": 0.02},
    ]
    table = summarize(rows)
    entry = table["frozenlake 4x4"]["mce"]["4"]
    assert (entry["diverged"], entry["not_converged"]) == (1, 1)
    assert entry["random_performance"] == pytest.approx(0.023)
    text = format_table({"table": table, "rows": rows, "seconds": 1.0})
    assert "| MCE IRL | 0.000 ± 0.000 †‡° |" in text
    assert "| mimic the expert | 0.850 ± 0.635 |" in text  # no mark, and no soft-policy row
    assert "† the fit diverged" in text and "MCE IRL at m = 4 (1 of 2 seeds)" in text
    assert "‡ the optimiser stopped" in text
    assert (
        "° mean performance at or below the uniformly random policy's: MCE IRL at m = 4 "
        "(scored policy; random 0.023)" in text
    )
    # EVD, performance, misprediction and wall time; MCE also in the soft policy's table.
    assert (text.count("| mimic the expert |"), text.count("| MCE IRL |")) == (4, 5)
