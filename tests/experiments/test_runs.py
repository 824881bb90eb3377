"""What the ``learn`` runs share (:mod:`apprenticeship.experiments.runs`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from apprenticeship.algorithms.result import ApprenticeshipResult, stage_result
from apprenticeship.data.storage import DirectoryWriter
from apprenticeship.experiments.learn import TaskConfig, build_task, learn
from apprenticeship.experiments.runs import RunDirectory, RunOutcome, learn_with_checkpoints
from apprenticeship.feature_expectations import feature_expectations
from apprenticeship.inner_loops.tabular import TabularInnerLoop
from apprenticeship.planning import policy_iteration

CONFIG = TaskConfig(size=8, macrocell=4)


def test_resume_without_a_saved_run_says_what_is_missing(tmp_path: Path) -> None:
    directory = RunDirectory(tmp_path, holding="checkpoint", save=lambda writer, partial: None)
    with pytest.raises(ValueError, match="an earlier run's checkpoint"):
        directory.resume()
    with pytest.raises(ValueError, match="an earlier run's learn run"):
        learn(CONFIG, demonstrations=2, resume=True)


def test_a_checkpoint_after_every_iteration_and_a_resumed_run(tmp_path: Path) -> None:
    mdp, weights = build_task(CONFIG)
    mu_expert = feature_expectations(mdp, policy_iteration(mdp, weights).policy)
    saved: list[int] = []

    def save(writer: DirectoryWriter, partial: ApprenticeshipResult) -> None:
        saved.append(partial.iterations)
        stage_result(writer, partial)

    directory = RunDirectory(tmp_path, holding="result", save=save)
    options = {"algorithm": "projection", "scaled_eps": 0.0, "gamma": mdp.gamma, "seed": 0,
               "callback": None, "directory": directory}  # fmt: skip
    first = learn_with_checkpoints(
        mu_expert, TabularInnerLoop(mdp), max_iterations=2, resume=False, **options
    )
    assert saved == [1, 2]
    again = learn_with_checkpoints(
        mu_expert, TabularInnerLoop(mdp), max_iterations=3, resume=True, **options
    )
    assert again.iterations == 3 and again.margins[:3] == first.margins
    outcome = RunOutcome.of(again, mdp.gamma)
    assert outcome.scaled_margins == [(1.0 - mdp.gamma) * m for m in again.margins]
