"""Property tests (hypothesis) over random small MDPs for the engine's identities."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import apprenticeship as ap
from conftest import brute_force_feature_expectations, brute_force_policy_values

small_mdps = st.builds(
    lambda n_states, n_actions, n_features, branching, gamma, seed: ap.random_mdp(
        n_states, n_actions, n_features, branching=min(branching, n_states), gamma=gamma, seed=seed
    ),
    n_states=st.integers(1, 12),
    n_actions=st.integers(1, 4),
    n_features=st.integers(1, 5),
    branching=st.integers(1, 4),
    gamma=st.floats(0.0, 0.97),
    seed=st.integers(0, 2**32 - 1),
)


def policy_for(mdp: ap.TabularMDP, seed: int) -> ap.TabularPolicy:
    rng = np.random.default_rng(seed)
    return ap.TabularPolicy(rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states))


@settings(max_examples=60, deadline=None)
@given(mdp=small_mdps, seed=st.integers(0, 2**32 - 1))
def test_exact_mu_equals_dense_inverse(mdp: ap.TabularMDP, seed: int) -> None:
    policy = policy_for(mdp, seed)
    expected = brute_force_feature_expectations(mdp, policy.probabilities)
    assert np.abs(ap.feature_expectations(mdp, policy) - expected).max() <= 1e-10
    occupancy = ap.occupancy_measure(mdp, policy)
    assert abs(occupancy.sum() - 1 / (1 - mdp.gamma)) <= 1e-9


@settings(max_examples=60, deadline=None)
@given(mdp=small_mdps, seed=st.integers(0, 2**32 - 1))
def test_return_identities(mdp: ap.TabularMDP, seed: int) -> None:
    rng = np.random.default_rng(seed)
    policy = policy_for(mdp, seed)
    weights = rng.uniform(-1, 1, mdp.n_features)
    mu = ap.feature_expectations(mdp, policy)
    values = ap.policy_values(mdp, policy, ap.FeatureWeights(weights))
    brute = brute_force_policy_values(mdp, policy.probabilities, mdp.features @ weights)
    assert np.abs(values - brute).max() <= 1e-9
    assert abs(weights @ mu - mdp.initial @ values) <= 1e-9
    assert abs(ap.expected_return(mdp, policy, ap.FeatureWeights(weights)) - weights @ mu) <= 1e-9
    # Cauchy-Schwarz: |J(pi) - J(pi')| <= ||w||_2 ||mu - mu'||_2.
    other = policy_for(mdp, seed + 1)
    other_mu = ap.feature_expectations(mdp, other)
    gap = abs(weights @ mu - weights @ other_mu)
    assert gap <= np.linalg.norm(weights) * np.linalg.norm(mu - other_mu) + 1e-12


@settings(max_examples=40, deadline=None)
@given(mdp=small_mdps, seed=st.integers(0, 2**32 - 1))
def test_planners_agree_and_dominate_every_policy(mdp: ap.TabularMDP, seed: int) -> None:
    rng = np.random.default_rng(seed)
    weights = ap.FeatureWeights(rng.uniform(-1, 1, mdp.n_features))
    howard = ap.policy_iteration(mdp, weights)
    tol = 1e-8
    value = ap.value_iteration(mdp, weights, tol=tol)
    modified = ap.policy_iteration(mdp, weights, evaluation_sweeps=3, tol=tol)
    assert howard.converged and value.converged and modified.converged
    assert np.abs(value.values - howard.values).max() <= tol
    assert np.abs(modified.values - howard.values).max() <= tol
    # V* dominates the value of a random policy in every state.
    random_values = ap.policy_values(mdp, policy_for(mdp, seed), weights)
    assert (howard.values >= random_values - 1e-9).all()
    # The optimal policy's exact value is V*.
    np.testing.assert_allclose(
        ap.policy_values(mdp, howard.policy, weights), howard.values, atol=1e-9
    )
