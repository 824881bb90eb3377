"""Tests of ``apprenticeship compare`` (:mod:`apprenticeship.experiments.compare`) on tiny tasks."""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from apprenticeship.cli import main
from apprenticeship.experiments.compare import (
    ALGORITHMS,
    CSV_COLUMNS,
    LEARNER_REGISTRY,
    CompareSettings,
    TaskSpec,
    applies,
    build_task,
    compare_cell,
    compare_cells,
    confidence_interval,
    run_compare,
    summarize,
    target_check,
)

#: Every task and every algorithm, as small as they go: a 6 x 6 gridworld (4 macrocells), an
#: 8 x 8 objectworld and FrozenLake, two values of m and two seeds.
TINY = CompareSettings(
    demonstrations=(2, 8),
    seeds=2,
    gridworld_size=6,
    gridworld_macrocell=3,
    objectworld_size=8,
    iterations=5,
    mwal_iterations=10,
    maxent_iterations=5,
)


def _expected_cells(settings: CompareSettings) -> int:
    per_task = [
        sum(applies(task, algorithm) for algorithm in settings.algorithms)
        for task in settings.tasks
    ]
    return sum(per_task) * len(settings.demonstrations) * settings.seeds


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("compare")
    return out, run_compare(TINY, out, executor="serial", progress=False)


@pytest.mark.slow
def test_tiny_compare_writes_one_row_per_cell(tiny_run: tuple[Path, dict[str, Any]]) -> None:
    out, summary = tiny_run
    with (out / "compare.csv").open() as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        rows = list(reader)
    assert len(rows) == _expected_cells(TINY) == len(summary["rows"]) == summary["computed"]
    assert {row["task"] for row in rows} == {
        "gridworld 6x6", "objectworld 8x8", "frozenlake 4x4"
    }  # fmt: skip
    combos = {(row["task"], row["algorithm"], row["m"], row["seed"]) for row in rows}
    assert len(combos) == len(rows)  # no duplicates
    frozen = {row["algorithm"] for row in rows if row["task"] == "frozenlake 4x4"}
    assert frozen == set(ALGORITHMS) - {"param_stochastic", "param_majority"}
    for row in rows:
        assert float(row["evd"]) >= 0.0
        assert 0.0 <= float(row["misprediction"]) <= 1.0
        assert float(row["seconds"]) >= 0.0
        if row["algorithm"] == "expert":
            assert float(row["evd"]) == 0.0
            assert float(row["misprediction"]) == 0.0
            # Empty where J(expert) <= 0 (an objectworld without a +1 region).
            assert row["performance"] == "" or float(row["performance"]) == pytest.approx(1.0)
        if row["algorithm"] in ("maxent", "mce", "deep_maxent"):
            assert float(row["evd_soft"]) >= 0.0
        else:
            assert row["evd_soft"] == ""


@pytest.mark.slow
def test_tiny_compare_table_and_files(tiny_run: tuple[Path, dict[str, Any]]) -> None:
    out, summary = tiny_run
    assert (out / "cells.jsonl").exists() and (out / "summary.json").exists()
    text = (out / "table.md").read_text()
    for heading in ("## gridworld 6x6", "## objectworld 8x8", "## frozenlake 4x4"):
        assert heading in text
    labels = ("EVD (lower is better)", "performance / expert", "misprediction rate", "wall time",
              "| MWAL (mixture) |", "| mimic the expert |", "| m = 8 |")  # fmt: skip
    for label in labels:
        assert label in text
    table = summary["table"]
    assert set(table["gridworld 6x6"]) == set(ALGORITHMS)
    entry = table["gridworld 6x6"]["projection"]["8"]
    assert entry["n"] == 2 and len(entry["evd"]) == 2 and entry["evd"][1] is not None
    assert table["frozenlake 4x4"]["expert"]["2"]["evd"] == [0.0, 0.0]
    pytest.importorskip("matplotlib")
    assert (out / "evd.png").stat().st_size > 0 and (out / "performance.png").exists()


@pytest.mark.slow
def test_resume_recomputes_nothing(tiny_run: tuple[Path, dict[str, Any]]) -> None:
    out, first = tiny_run
    lines = (out / "cells.jsonl").read_text().splitlines()
    again = run_compare(TINY, out, executor="serial", progress=False, plots=False)
    assert again["computed"] == 0
    assert (out / "cells.jsonl").read_text().splitlines() == lines
    # Wall times are measured, so equal rows mean every result came from the store.
    assert again["rows"] == first["rows"]


def test_other_settings_do_not_reuse_stored_cells() -> None:
    keys = {cell.key for cell in compare_cells(TINY)}
    other = {cell.key for cell in compare_cells(replace(TINY, mwal_iterations=11))}
    changed = {key.split("#")[0] for key in keys - other}
    assert changed and all(key.endswith("/mwal") for key in changed)


def test_cell_scores_expert_and_mimic_on_frozenlake() -> None:
    base = {"task": "frozenlake", "seed": 0, "m": 64}
    expert = compare_cell({**base, "algorithm": "expert"})
    assert expert["evd"] == 0.0 and expert["performance"] == 1.0 and expert["value"] > 0
    mimic = compare_cell({**base, "algorithm": "mimic"})
    assert mimic["evd"] >= 0.0 and mimic["expert_value"] == expert["value"]
    assert mimic["iterations"] is None and mimic["evd_soft"] is None


def test_tasks_expose_only_features_and_fold_where_signs_are_unknown() -> None:
    grid = build_task(TaskSpec("gridworld", seed=1, size=6, macrocell=3))
    assert grid.fold is None and grid.groups is not None and int(grid.groups.max()) == 3
    world = build_task(TaskSpec("objectworld", seed=0, size=8))
    assert world.fold == "complement" and world.horizon == 66 and not world.finite_horizon
    short = build_task(TaskSpec("objectworld", seed=0, size=8, horizon=8))
    assert short.horizon == 8 and short.finite_horizon
    lake = build_task(TaskSpec("frozenlake", seed=0))
    assert lake.mdp.n_states == 16 and lake.groups is None  # absorbing holes and goal
    assert lake.true_reward.sum() == pytest.approx(1.0 - lake.mdp.gamma)


def test_confidence_interval_is_a_student_t_interval() -> None:
    mean, half = confidence_interval([1.0, 2.0, 4.0, None, float("nan")])
    values = np.array([1.0, 2.0, 4.0])
    assert mean == pytest.approx(values.mean())
    assert half == pytest.approx(4.302652729911275 * values.std(ddof=1) / math.sqrt(3))
    assert confidence_interval([])[1] is None and math.isnan(confidence_interval([])[0])


def test_target_check_compares_best_learner_with_best_baseline() -> None:
    rows = [
        {"task": "objectworld 32x32", "algorithm": name, "m": m, "seed": seed, "evd": evd,
         "performance": None, "misprediction": 0.5, "seconds": 0.1}
        for m, scores in ((16, {"mce": 3.0, "mimic": 1.0}),
                          (64, {"mce": 1.0, "lpal": 2.0, "mimic": 1.5}),
                          (256, {"mce": 1.0, "mimic": 0.5}))
        for name, evd in scores.items()
        for seed in (0, 1)
    ]  # fmt: skip
    checks = target_check(summarize(rows))
    assert [(c["m"], c["best_learner"], c["best_baseline"], c["holds"]) for c in checks] == [
        (64, "mce", "mimic", True),
        (256, "mce", "mimic", False),
    ]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"tasks": ("maze",)}, "unknown task 'maze'"),
        ({"algorithms": ()}, "give at least one algorithm"),
        ({"demonstrations": (0, 4)}, "demonstrations must be one or more positive"),
        ({"demonstrations": (4, 4)}, "must not repeat"),
        ({"gridworld_size": 10, "gridworld_macrocell": 4}, "multiple of gridworld_macrocell"),
        ({"maxent_l2": 0.0}, "maxent_l2 must be a positive number"),
        ({"seeds": 0}, "seeds must be an integer >= 1"),
    ],
)
def test_settings_reject_bad_values(overrides: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CompareSettings(**overrides)


def test_settings_put_names_in_canonical_order() -> None:
    settings = CompareSettings(tasks=("frozenlake", "gridworld"), algorithms=("mimic", "expert"),
                               demonstrations=(16, 4))  # fmt: skip
    assert settings.tasks == ("gridworld", "frozenlake")
    assert settings.algorithms == ("expert", "mimic")
    assert settings.demonstrations == (4, 16)


def test_cli_compare_prints_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    arguments = ["compare", "--tasks", "frozenlake", "--algorithms", "expert", "mimic",
                 "max_margin", "--demonstrations", "2", "--seeds", "2", "--executor", "serial",
                 "--out", str(out)]  # fmt: skip
    assert main(arguments) == 0
    printed = capsys.readouterr().out
    assert "## frozenlake 4x4" in printed and "| max-margin (mixture) |" in printed
    assert "6 cells (6 computed in this run)" in printed
    with (out / "compare.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == 6
    assert main(arguments) == 0
    assert "6 cells (0 computed in this run)" in capsys.readouterr().out


def test_cli_compare_reports_bad_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", "--tasks", "maze", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "unknown task 'maze'; choose from gridworld" in capsys.readouterr().err


def test_the_learner_registry_holds_every_algorithm_in_table_order() -> None:
    assert tuple(LEARNER_REGISTRY) == ALGORITHMS
    parameters = LEARNER_REGISTRY["mwal"].parameters(TINY)
    assert parameters == {"iterations": TINY.mwal_iterations}
    with pytest.raises(ValueError, match="unknown algorithm 'gail'"):
        compare_cell({"task": "frozenlake", "seed": 0, "m": 2, "algorithm": "gail"})
