"""The outer loop as steps.

The iterator gives the same run as the blocking call, record by record and policy by policy; a
callback returning True stops it where a checkpoint would.
"""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.algorithms.driver import iterate_outer_loop

SEED_RESPONSES = [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]]


def gridworld_expert() -> tuple[ap.TabularMDP, np.ndarray]:
    mdp = ap.gridworld(size=8, macrocell_size=2, gamma=0.9)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(3))
    expert = ap.policy_iteration(mdp, ap.FeatureWeights(weights)).policy
    return mdp, ap.feature_expectations(mdp, expert)


def same_history(left: ap.ApprenticeshipResult, right: ap.ApprenticeshipResult) -> bool:
    return (
        left.margins == right.margins
        and np.array_equal(left.feature_expectations, right.feature_expectations)
        and all(
            (a.weights is None and b.weights is None) or np.array_equal(a.weights, b.weights)
            for a, b in zip(left.history, right.history, strict=True)
        )
    )


@pytest.mark.parametrize("algorithm", ["projection", "max_margin"])
def test_steps_are_the_blocking_run(algorithm: str) -> None:
    mdp, mu_expert = gridworld_expert()
    plain = ap.apprenticeship_learning(
        mu_expert, ap.TabularInnerLoop(mdp), algorithm=algorithm, eps=1e-3, max_iterations=12
    )
    steps = ap.apprenticeship_learning_steps(
        mu_expert, ap.TabularInnerLoop(mdp), algorithm=algorithm, eps=1e-3, max_iterations=12
    )
    taken = list(steps)
    assert [step.record.margin for step in taken] == plain.margins
    # Each step carries the policy its mu belongs to: the exact mu of that policy.
    for step in taken:
        exact = ap.feature_expectations(mdp, step.policy)
        np.testing.assert_allclose(exact, step.record.feature_expectations, rtol=1e-9, atol=1e-9)
    assert [step.stop_reason for step in taken[:-1]] == [None] * (len(taken) - 1)
    assert taken[-1].last and taken[-1].stop_reason == plain.stop_reason
    result = steps.result()
    assert same_history(result, plain) and np.array_equal(
        result.mixture_weights, plain.mixture_weights
    )
    assert steps.finished and next(steps, None) is None


def test_mwal_steps_are_mwal() -> None:
    mdp, mu_expert = gridworld_expert()
    plain = ap.mwal(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=6, seed=0)
    steps = ap.mwal_steps(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=6, seed=0)
    reasons = [step.stop_reason for step in steps]
    assert reasons == [None] * 6 + ["completed"]
    assert same_history(steps.result(), plain)
    np.testing.assert_array_equal(steps.result().mixture_weights, plain.mixture_weights)


def test_a_paused_run_is_its_checkpoint_and_resumes() -> None:
    checkpoints: list[ap.ApprenticeshipResult] = []
    plain = ap.projection(
        [0.8, 0.6], ap.ReplayInnerLoop([0.2, 0.2], SEED_RESPONSES), eps=0.1,
        checkpoint=checkpoints.append,
    )  # fmt: skip
    steps = ap.apprenticeship_learning_steps(
        [0.8, 0.6], ap.ReplayInnerLoop([0.2, 0.2], SEED_RESPONSES), eps=0.1
    )
    with pytest.raises(RuntimeError, match="next"):
        steps.result()
    next(steps), next(steps)  # iterations 0 and 1, then the run is left there
    paused = steps.result()
    assert paused.stop_reason == "max_iterations" and paused.iterations == 1
    assert same_history(paused, checkpoints[0])
    np.testing.assert_array_equal(paused.mixture_weights, checkpoints[0].mixture_weights)
    resumed = ap.projection(
        [0.8, 0.6], ap.ReplayInnerLoop([0.2, 0.2], SEED_RESPONSES[1:]), eps=0.1, resume=paused
    )
    assert resumed.margins == plain.margins and resumed.stop_reason == plain.stop_reason


@pytest.mark.parametrize("k", [0, 1, 2])
def test_a_callback_returning_true_stops_after_k_iterations(k: int) -> None:
    mdp, mu_expert = gridworld_expert()
    plain_records: list[ap.IterationRecord] = []
    plain = ap.max_margin(
        mu_expert, ap.TabularInnerLoop(mdp), eps=1e-3, max_iterations=8,
        callback=plain_records.append,
    )  # fmt: skip
    assert [record.iteration for record in plain_records] == list(range(plain.iterations + 1))
    seen: list[ap.IterationRecord] = []

    def stop_at_k(record: ap.IterationRecord) -> bool:
        seen.append(record)
        return record.iteration == k

    stopped = ap.max_margin(
        mu_expert, ap.TabularInnerLoop(mdp), eps=1e-3, max_iterations=8, callback=stop_at_k
    )
    assert stopped.iterations == k and stopped.stop_reason == "max_iterations"
    assert stopped.margins == plain.margins[: k + 1]
    assert [record.margin for record in seen] == plain.margins[: k + 1]
    # Anything but True goes on (list.append's None, a count from file.write).
    counted = ap.max_margin(
        mu_expert, ap.TabularInnerLoop(mdp), eps=1e-3, max_iterations=8, callback=lambda r: 1
    )
    assert counted.margins == plain.margins


def test_the_driver_steps_a_rule_directly() -> None:
    rule = ap.algorithms.ProjectionRule(np.array([0.8, 0.6]), eps=0.1, max_iterations=1)
    steps = iterate_outer_loop(
        rule, ap.ReplayInnerLoop([0.2, 0.2], SEED_RESPONSES), rng=np.random.default_rng(0),
        gamma=None,
    )  # fmt: skip
    assert steps.rule is rule
    assert [(s.record.iteration, s.policy, s.stop_reason) for s in steps] == [
        (0, 0, None),
        (1, 1, "max_iterations"),
    ]
    assert steps.result().stop_reason == "max_iterations" and len(steps.history) == 2
    with pytest.raises(ValueError, match="expert_standard_error"):
        iterate_outer_loop(
            rule, ap.ReplayInnerLoop([0.2, 0.2], []), rng=np.random.default_rng(0), gamma=None,
            expert_standard_error=[1.0],
        )  # fmt: skip
