"""The outer-loop driver: a new algorithm plugs in as an UpdateRule; the protocol's gamma."""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.algorithms.driver import RuleUpdate, UpdateRule, run_outer_loop


class LastResponseRule:
    """A toy outer loop: aim from the latest ``mu`` at ``mu_E`` and recommend the latest policy.

    ``w = mu_E - mu_i``. It only shows what a rule implements.
    """

    algorithm = "last_response"
    in_progress_reason = exhausted_reason = "max_iterations"

    def __init__(self, mu_expert: np.ndarray, eps: float, max_iterations: int) -> None:
        self.mu_expert, self.eps, self.last_iteration = mu_expert, eps, max_iterations
        self.n_responses = 0
        self.weights = np.zeros_like(mu_expert)

    def _aim(self, mu: np.ndarray) -> float:
        self.weights = self.mu_expert - mu
        return float(np.linalg.norm(self.weights))

    def start(self, first: ap.InnerLoopResponse[Any]) -> RuleUpdate:
        return RuleUpdate(
            first.policy, first.feature_expectations, self._aim(first.feature_expectations)
        )

    def restore(self, resume: ap.ApprenticeshipResult) -> None:
        self.n_responses = resume.iterations
        self._aim(resume.history[-1].feature_expectations)

    def stop_reason(self) -> str | None:
        return "margin <= eps" if np.linalg.norm(self.weights) <= self.eps else None

    def next_weights(self) -> tuple[np.ndarray, np.ndarray]:
        unit = self.weights / np.linalg.norm(self.weights)
        return unit, unit

    def update(self, iteration: int, response: ap.InnerLoopResponse[Any]) -> RuleUpdate:
        self.n_responses = iteration
        mu = response.feature_expectations
        return RuleUpdate(response.policy, mu, self._aim(mu))

    def mixture(self) -> tuple[np.ndarray, np.ndarray | None]:
        return np.eye(self.n_responses + 1)[-1], None


def test_a_new_rule_plugs_into_the_driver() -> None:
    rule: UpdateRule = LastResponseRule(np.array([0.8, 0.6]), eps=0.1, max_iterations=5)
    inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]], gamma=0.9)
    records: list[ap.IterationRecord] = []
    checkpoints: list[ap.ApprenticeshipResult] = []
    result = run_outer_loop(
        rule, inner, rng=np.random.default_rng(0), gamma=inner.gamma,
        callback=records.append, checkpoint=checkpoints.append,
    )  # fmt: skip
    assert result.algorithm == "last_response" and result.gamma == 0.9
    assert result.stop_reason == "margin <= eps" and result.converged
    assert [round(t, 4) for t in result.margins] == [0.7211, 0.3536, 0.0943]
    assert len(records) == 3 and len(checkpoints) == 2 and checkpoints[-1] == result
    np.testing.assert_allclose(result.mixture_weights, [0, 0, 1])
    assert "step_seconds" in result.history[0].statistics
    # Resuming the first checkpoint repeats the rest of the run.
    replay = ap.ReplayInnerLoop([0.2, 0.2], [[0.75, 0.52]])
    resumed = run_outer_loop(
        LastResponseRule(np.array([0.8, 0.6]), eps=0.1, max_iterations=5), replay,
        rng=np.random.default_rng(0), gamma=None, resume=checkpoints[0],
    )  # fmt: skip
    assert resumed.margins == result.margins and resumed.iterations == 2


def test_inner_loops_declare_gamma() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.8)
    assert ap.TabularInnerLoop(mdp).gamma == 0.8
    assert ap.ReplayInnerLoop([0.2], []).gamma is None
    assert ap.ReplayInnerLoop([0.2], [], gamma=0.5).gamma == 0.5
    with pytest.raises(ValueError, match="gamma"):
        ap.ReplayInnerLoop([0.2], [], gamma=1.0)
    # The outer loops take the inner loop's gamma unless given one.
    inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]], gamma=0.9)
    assert ap.projection([0.8, 0.6], inner, eps=0.1).gamma == 0.9
    assert ap.mwal([1.0, 1.0], ap.ReplayInnerLoop([0.5, 0.5], [[2.0, 1.0]], gamma=0.5),
                   n_iterations=1).gamma == 0.5  # fmt: skip


def test_step_modules_are_modules_and_the_outer_loops_functions() -> None:
    names = [
        "driver",
        "learner",
        "linear_program",
        "mixing",
        "multiplicative_weights",
        "mwal_rule",
        "steps",
    ]
    for name in names:
        module = importlib.import_module(f"apprenticeship.algorithms.{name}")
        assert getattr(ap.algorithms, name) is module
    assert ap.algorithms.steps.projection_step is ap.projection_step
    assert ap.algorithms.multiplicative_weights.mwal is ap.mwal
    assert ap.algorithms.multiplicative_weights.MWALRule is ap.algorithms.mwal_rule.MWALRule
