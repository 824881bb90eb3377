"""The highway diagnostics' exact returns and ``mu`` of network-style policies (seconds)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.inner_loops.base import InnerLoopResponse
from conftest import load_benchmark_script

pytest.importorskip("stable_baselines3")


diagnostics = load_benchmark_script("diagnose_highway_responses")
TASK = diagnostics.bench_deep.make_tasks()["highway"]


def test_exact_mu_of_the_expert_is_the_tabular_one_and_the_monte_carlo_limit() -> None:
    from apprenticeship.envs.highway import expert_policy
    from apprenticeship.experiments.reproductions.highway import STYLES
    from apprenticeship.worlds import highway

    weights = np.asarray(STYLES["nice"])
    mdp = highway.highway_mdp(gamma=TASK.gamma)
    planned = diagnostics.optimal_actions(mdp, weights)
    # the network-style (vector observation) expert acts as the planner's table in every state
    actions = diagnostics.tabular_actions(expert_policy(weights))
    np.testing.assert_array_equal(actions, planned)
    value, mu = diagnostics.exact_return_and_mu(mdp, actions, weights, TASK.horizon)
    # the infinite-horizon mu of the same policy, less the tail gamma^H / (1 - gamma) (<= 1e-3)
    infinite = ap.feature_expectations(mdp, ap.TabularPolicy.deterministic(planned, 5))
    np.testing.assert_allclose(mu, infinite, atol=TASK.gamma**TASK.horizon / (1 - TASK.gamma))
    # the Monte Carlo estimate from 200-step episodes agrees within its own error
    demos = diagnostics.bench_deep.demonstrations(TASK, 20, seed=3)
    sums = ap.empirical_feature_expectations(demos, TASK.features, TASK.gamma)
    assert np.linalg.norm(sums - mu) < 1.0
    assert demos.rewards is not None
    assert abs(demos.rewards.sum() / len(demos) - value) < 2.0
    # random actions are far worse than the expert (41.3 against 12.1 per episode)
    random_value = diagnostics.uniform_return(mdp, weights, TASK.horizon)
    assert value == pytest.approx(41.29, abs=0.01)
    assert random_value == pytest.approx(12.11, abs=0.01)


class ExactVectorLoop:
    """An inner loop of exact best responses handed out as vector-observation policies."""

    def __init__(self) -> None:
        from apprenticeship.worlds import highway

        self.mdp = highway.highway_mdp(gamma=TASK.gamma)
        self.n_features, self.gamma = 15, TASK.gamma

    def _response(self, actions: np.ndarray) -> InnerLoopResponse[Any]:
        from apprenticeship.envs.highway import states_of

        _, mu = diagnostics.exact_return_and_mu(self.mdp, actions, np.zeros(15), TASK.horizon)
        return InnerLoopResponse(lambda o: actions[states_of(o)], mu)

    def initial_policy(self) -> Any:
        return lambda o: np.zeros(len(o), dtype=np.int64)  # always steer to the left lane

    def evaluate(self, policy: Any, rng: np.random.Generator) -> InnerLoopResponse[Any]:
        return self._response(diagnostics.tabular_actions(policy))

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> InnerLoopResponse[Any]:
        return self._response(diagnostics.optimal_actions(self.mdp, weights))


def test_diagnosis_of_exact_responses_finds_them_optimal_and_their_mu_exact() -> None:
    demos = diagnostics.bench_deep.demonstrations(TASK, 5, seed=0)
    mu_expert = ap.empirical_feature_expectations(demos, TASK.features, TASK.gamma)
    result = ap.apprenticeship_learning(
        mu_expert, ExactVectorLoop(), algorithm="projection", eps=0.0, max_iterations=2, seed=0
    )
    rows = diagnostics.diagnose(result, mu_expert, TASK)
    assert len(rows) == 3 and "on_w" not in rows[0]
    for row in rows:
        assert row["mu_error"] == pytest.approx(0.0, abs=1e-9)
        assert row["mixture"] == pytest.approx(row["mixture_exact_mu"])
    for row in rows[1:]:
        assert row["on_w"] == pytest.approx(row["on_w_optimal"], abs=1e-9)
        assert row["on_w"] > row["on_w_initial"]  # the optimum beats always steering left
    assert rows[0]["return"] < 0.5 < rows[-1]["mixture"] <= 1.01
