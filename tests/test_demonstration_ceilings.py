"""The demonstration ceilings' exact mixture returns on the tabular highway (seconds)."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from conftest import load_benchmark_script

pytest.importorskip("stable_baselines3")

ceilings = load_benchmark_script("demonstration_ceilings")
TASK = ceilings.bench_deep.make_tasks()["highway"]


def test_policy_returns_are_the_exact_ones_of_the_expert_and_of_uniform_actions() -> None:
    from apprenticeship.experiments.reproductions.highway import STYLES
    from apprenticeship.worlds import highway

    weights = np.asarray(STYLES["nice"])
    mdp = highway.highway_mdp(gamma=TASK.gamma)
    planned = ceilings.optimal_actions(mdp, weights)
    expert = ap.TabularPolicy.deterministic(planned, mdp.n_actions)
    expected, _ = ceilings.exact_return_and_mu(mdp, planned, weights, TASK.horizon)
    assert ceilings.policy_return(mdp, expert, weights, TASK.horizon) == expected
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    random = ceilings.policy_return(mdp, uniform, weights, TASK.horizon)
    assert random == ceilings.uniform_return(mdp, weights, TASK.horizon) < expected


def test_the_ceiling_is_the_exact_mixture_towards_the_demonstrations_mu() -> None:
    row = ceilings.vector_ceiling(TASK, 2, seed=0, responses=(0, 2))
    # pi_0 alone is uniform actions: normalised 0 exactly
    assert row["after 0"] == pytest.approx(0.0, abs=1e-12)
    # two exact responses to projection's w's get most of the way to the expert, not past it
    # by more than mu_E's error allows
    assert 0.3 < row["after 2"] < 1.1
    assert 0.0 < row["mu_E error"] < 2.0
    # projection's margin never grows: each mean is the nearest point to mu_E on a segment
    # that starts at the previous mean
    assert row["margin after 0"] >= row["margin after 2"] > 0.0
    # t_0 is the distance from mu_E to uniform actions' exact mu (pi_0)
    from apprenticeship.worlds import highway

    mdp = highway.highway_mdp(gamma=TASK.gamma)
    demos = ceilings.bench_deep.demonstrations(TASK, 2, seed=0)
    mu_expert = ap.empirical_feature_expectations(demos, TASK.features, TASK.gamma)
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    distance = np.linalg.norm(mu_expert - ap.feature_expectations(mdp, uniform))
    assert row["margin after 0"] == pytest.approx(distance, rel=1e-6)
