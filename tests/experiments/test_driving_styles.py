"""The highway-fast-v0 driving-style experiment.

Its table (closed form), its input check, and tiny runs end to end, one of them killed and continued
(slow: highway-env and DQN).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from apprenticeship.envs.highway_fast import STYLE_WEIGHTS, HighwayFastFeatures
from apprenticeship.experiments.reproductions.driving_style_table import (
    format_table,
    merge_summaries,
    mixture_returns_by_iteration,
    style_returns,
)
from apprenticeship.experiments.reproductions.driving_styles import (
    reproduce_driving_styles,
    style_cell,
)

NAMES = list(HighwayFastFeatures().names)


def test_table_shows_discounted_time_fractions_side_by_side() -> None:
    expert = [0.0, 0.0, 5.0, 0.0, 5.0, 0.0, 0.0, 1.0, 4.0, 0.0]  # (1 - 0.8) * 5 = 1
    learned = [2.5, 2.5, 0.0, 5.0, 0.0, 0.0, 0.5, 0.0, 4.5, 0.25]
    # right-lane's weights: lane 2 +1, medium +0.3, free +0.3 (8.0 here); lane 0 -0.5,
    # tailgating -0.5 (-5.0); lane 1 -0.3 (1.5 with medium and free); lane 2 and free: 6.5
    right_medium_free = [0.0, 0.0, 5.0, 0.0, 5.0, 0.0, 0.0, 0.0, 5.0, 0.0]
    left_slow_tailgating = [5.0, 0.0, 0.0, 5.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0]
    middle_medium_free = [0.0, 5.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 5.0, 0.0]
    right_slow_free = [0.0, 0.0, 5.0, 5.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0]
    row = {
        "expert": expert,
        "mixture": learned,
        "nearest": learned,
        "nearest_iteration": 2,
        "mixture_weights": [0.5, 0.25, 0.25],
        "margins": [6.0, 3.25],
        "evaluated": {
            "expert": right_medium_free,
            "random": left_slow_tailgating,
            "bc 1": middle_medium_free,
            "bc 5": right_slow_free,
            "responses": [right_slow_free, left_slow_tailgating, right_medium_free],
        },
        "training_steps": 3000.0,
        "seconds": 12.4,
    }
    summary = {"gamma": 0.8, "features": NAMES, "styles": {"right-lane": row}, "seconds": 20.0}
    assert style_returns("right-lane", row) == pytest.approx(
        {"expert": 8.0, "random": -5.0, "bc 1": 1.5, "bc 5": 6.5, "mixture": 4.0, "nearest": 8.0}
    )
    lines = format_table(summary).splitlines()
    assert "| right-lane | expert | 0.000 | 0.000 | 1.000 | 0.000 | 1.000 | 0.000 | 0.000 | " \
        "0.200 | 0.800 | 0.000 |" in lines  # fmt: skip
    assert "| right-lane | nearest (pi_2) | 0.500 | 0.500 | 0.000 | 1.000 | 0.000 | 0.000 | " \
        "0.100 | 0.000 | 0.900 | 0.050 |" in lines  # fmt: skip
    assert (
        "| style | margin t_0 -> t_n | return expert / mixture / nearest / bc 1 / bc 5 / random "
        "| normalised mixture / nearest / bc 1 / bc 5 | learner steps | seconds |" in lines
    )
    # normalised (J - J_random) / (J_expert - J_random): 9 / 13, 13 / 13, 6.5 / 13, 11.5 / 13
    assert (
        "| right-lane | 6.000 -> 3.250 | 8.000 / 4.000 / 8.000 / 1.500 / 6.500 / -5.000 "
        "| 0.69 / 1.00 / 0.50 / 0.88 | 3000 | 12 |" in lines
    )
    assert not any(line.startswith("Normalised mixture after") for line in lines)  # no mus
    # a summary merged from runs cloned from different counts shows "-" where one is missing
    other = {**row, "evaluated": {**row["evaluated"], "bc 20": right_slow_free}}
    del other["evaluated"]["bc 5"]
    second = {**summary, "styles": {"nice": other}, "settings": {"episodes": 20}}
    merged = merge_summaries([{**summary, "settings": {"episodes": 5}}, second])
    assert merged["settings"] == {"right-lane": {"episodes": 5}, "nice": {"episodes": 20}}
    assert merged["seconds"] == 40.0 and list(merged["styles"]) == ["right-lane", "nice"]
    assert "| 0.69 / 1.00 / 0.50 / 0.88 / - | 3000 | 12 |" in format_table(merged)
    with pytest.raises(ValueError, match="'nice' is in two summaries"):
        merge_summaries([second, second])
    with pytest.raises(ValueError, match="share their features and gamma"):
        merge_summaries([second, {**summary, "gamma": 0.9}])
    # the mixture after k iterations: the hull of the learner's mu of pi_0 .. pi_k nearest to
    # mu_E. pi_0 alone (6.5: 11.5 / 13); pi_0 and pi_1 at mu_E +- d give mu_E at 1/2 each
    # ((6.5 - 5) / 2 = 0.75: 5.75 / 13); pi_2 at mu_E + d' (d' orthogonal to d) adds nothing
    plus, minus, aside = (np.array(expert) for _ in range(3))
    plus[2], minus[2], aside[0] = 6.0, 4.0, 1.0
    row["feature_expectations"] = [plus.tolist(), minus.tolist(), aside.tolist()]
    assert mixture_returns_by_iteration("right-lane", row) == pytest.approx([6.5, 0.75, 0.75])
    assert "| right-lane | 0.88, 0.44, 0.44 |" in format_table(summary).splitlines()


def test_unknown_styles_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown styles"):
        reproduce_driving_styles(tmp_path, styles=("polite",))
    with pytest.raises(ValueError, match="learner must be one of ppo, dqn"):
        reproduce_driving_styles(tmp_path, learner="sac")
    with pytest.raises(ValueError, match="SB3 keyword names, got \\['gradient steps'\\]"):
        reproduce_driving_styles(tmp_path, learner_overrides={"gradient steps": 2})
    with pytest.raises(ValueError, match="PPO has none"):
        reproduce_driving_styles(tmp_path, learner="ppo", replay_demonstrations=True)
    with pytest.raises(ValueError, match=r"episodes must be between 1 and 1000 .*got 1001"):
        reproduce_driving_styles(tmp_path, episodes=1001)
    with pytest.raises(ValueError, match=r"episodes must be between 1 and 1000 .*got 0$"):
        reproduce_driving_styles(tmp_path, episodes=0)
    with pytest.raises(ValueError, match="seed must be >= 0, got -1"):
        reproduce_driving_styles(tmp_path, seed=-1)
    assert not (tmp_path / "cells.jsonl").exists()


class RecordedError(Exception):
    """Stops a cell once its demonstrations' reset seed is known."""


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_seed_learns_from_its_own_demonstrations(
    seed: int, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    pytest.importorskip("highway_env")
    pytest.importorskip("torch")
    import apprenticeship.envs.rollouts as rollouts

    first_resets: list[int] = []

    def record(env: Any, policy: Any, episodes: int, *, seed: int, **_: Any) -> None:
        first_resets.append(seed)
        raise RecordedError

    monkeypatch.setattr(rollouts, "record_demonstrations", record)
    parameters = {"style": "nice", "seed": seed, "learner": "dqn", "pretrain": False}
    with pytest.raises(RecordedError):
        style_cell({**parameters, "episodes": 1000}, gif_dir=str(tmp_path))
    # seeds 0, 1, 2 drive the episodes reset with 0-999, 1000-1999, 2000-2999: no episode is
    # shared (the evaluation episodes start at 50,000)
    assert first_resets == [1000 * seed]


@pytest.mark.slow
def test_a_tiny_run_records_learns_and_draws(tmp_path: Path) -> None:
    pytest.importorskip("highway_env")
    pytest.importorskip("stable_baselines3")
    settings: dict[str, Any] = {
        "iterations": 1,
        "timesteps": 64,
        "episodes": 2,
        "evaluation_episodes": 1,
        "return_episodes": 1,
        "bc_epochs": 2,
        "learner": "ppo",
        "pretrain": True,
        "styles": ("right-lane",),
        "learner_overrides": {"batch_size": 32},
        "progress": False,
    }
    summary = reproduce_driving_styles(tmp_path, gif_dir=tmp_path / "gifs", **settings)
    assert summary["settings"]["learner_overrides"] == {"batch_size": 32}
    row = summary["styles"]["right-lane"]
    expert = np.asarray(row["expert"])
    # two demonstrations starting anywhere: the right lane dominates, the left lane is left
    assert expert[2] > expert[0] + expert[1]
    evaluated = row["evaluated"]
    assert set(evaluated) == {"expert", "random", "bc 1", "bc 2", "responses"}
    assert len(evaluated["responses"]) == 2  # pi_0 (the cloned policy) and pi_1
    returns = style_returns("right-lane", row)
    weights = np.asarray(STYLE_WEIGHTS["right-lane"])
    assert returns["expert"] == pytest.approx(float(weights @ np.asarray(evaluated["expert"])))
    # one evaluation episode of 30 steps at most: (1 - gamma) mu is a sub-distribution per group
    assert 0.0 < 0.2 * np.asarray(evaluated["random"])[:3].sum() <= 1.0
    assert len(row["margins"]) == 2 and row["margins"][1] <= row["margins"][0] + 1e-12
    assert row["training_steps"] == 64
    assert row["gif"] == "right-lane_learned.gif"
    for gif in ("right-lane_learned.gif", "right-lane_expert.gif"):
        path = tmp_path / "gifs" / gif
        assert path.is_file() and 0 < path.stat().st_size < 1_000_000
    assert "| right-lane | expert |" in format_table(summary)
    # Where the GIFs go is not part of the cell: the store resumes with another --gifs (the
    # cell is not run again, so nothing is drawn there).
    resumed = reproduce_driving_styles(tmp_path, gif_dir=tmp_path / "elsewhere", **settings)
    assert resumed["styles"] == summary["styles"] and not (tmp_path / "elsewhere").exists()


class KilledError(Exception):
    """Stands for a kill between two iterations."""


@pytest.mark.slow
def test_a_killed_style_continues_from_its_last_finished_iteration(tmp_path: Path) -> None:
    pytest.importorskip("highway_env")
    pytest.importorskip("stable_baselines3")
    parameters: dict[str, Any] = {
        "style": "nice",
        "iterations": 2,
        "timesteps": 64,
        "episodes": 2,
        "evaluation_episodes": 1,
        "return_episodes": 1,
        "learner": "dqn",  # its replay buffer is relabelled, so the checkpoint holds it
        "pretrain": False,
        "bc_epochs": 2,
        "seed": 3,
        "learner_overrides": {"learning_starts": 16, "batch_size": 16},
    }
    whole_lines: list[str] = []
    whole = style_cell(parameters, gif_dir=str(tmp_path / "a"), report=whole_lines.append)
    assert [line.split(",")[0] for line in whole_lines] == [
        f"nice: iteration {i}" for i in range(3)
    ]
    checkpoints = tmp_path / "checkpoints"

    def killed_at_the_second_response(line: str) -> None:
        if line.startswith("nice: iteration 2"):
            raise KilledError

    with pytest.raises(KilledError):
        style_cell(
            parameters,
            gif_dir=str(tmp_path / "b"),
            checkpoint_dir=str(checkpoints),
            report=killed_at_the_second_response,
        )
    [folder] = checkpoints.iterdir()
    assert folder.name.startswith("nice-") and len(folder.name) == len("nice-") + 16
    lines: list[str] = []
    resumed = style_cell(
        parameters,
        gif_dir=str(tmp_path / "b"),
        checkpoint_dir=str(checkpoints),
        report=lines.append,
    )
    # only the second response is learned again, and the run repeats the uninterrupted one
    assert lines == ["nice: resumed after iteration 1", whole_lines[2]]
    repeated = ("margins", "feature_expectations", "mixture_weights", "evaluated", "training_steps")
    for key in repeated:
        assert resumed[key] == whole[key], key
    # other parameters are another run: it starts afresh beside the first
    style_cell(
        {**parameters, "iterations": 1},
        gif_dir=str(tmp_path / "c"),
        checkpoint_dir=str(checkpoints),
        report=lines.append,
    )
    assert lines[2].startswith("nice: iteration 0") and len(list(checkpoints.iterdir())) == 2
    # a damaged checkpoint is refused with the fix, not resumed into garbage
    (folder / "manifest.json").write_text("{}")
    with pytest.raises(ValueError, match="delete that directory"):
        style_cell(parameters, gif_dir=str(tmp_path / "d"), checkpoint_dir=str(checkpoints))
