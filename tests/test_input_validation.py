"""Bad values never pass silently.

The model owns copies of what it validated, non-real inputs are refused, overflowing scales and
non-finite or huge feature expectations are named in a ValueError.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import apprenticeship as ap
from apprenticeship.algorithms.multiplicative_weights import mwal_iterations
from apprenticeship.planning.soft import soft_value_iteration
from apprenticeship.tabular.transitions import as_stacked_transitions


def sparse_model_inputs() -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Stacked (S * A, S) transitions whose rows sum to 1 + 1e-8, and sparse features 0.5 I.

    The sums are within tolerance, so they get rescaled.
    """
    rows = np.tile(np.array([[0.5, 0.5 + 1e-8, 0.0]]), (6, 1))
    return sp.csr_matrix(rows), sp.csr_matrix(np.eye(3) * 0.5)


# ---------------------------------------------------------------------- the model owns its data
def test_construction_leaves_the_callers_sparse_arrays_unchanged_bit_for_bit() -> None:
    P, F = sparse_model_inputs()
    before = [array.copy() for array in (P.data, P.indices, P.indptr, F.data, F.indices)]
    ap.TabularMDP(P, F, [1.0, 0.0, 0.0], 0.9)
    after = [P.data, P.indices, P.indptr, F.data, F.indices]
    for old, new in zip(before, after, strict=True):
        assert old.tobytes() == new.tobytes()


def test_mutating_the_callers_arrays_afterwards_does_not_change_mu() -> None:
    P, F = sparse_model_inputs()
    mdp = ap.TabularMDP(P, F, [1.0, 0.0, 0.0], 0.9)
    policy = ap.TabularPolicy.uniform(3, 2)
    mu = ap.feature_expectations(mdp, policy)
    # Every state moves to states 0 or 1 with probability 1/2: mu = 0.5 * [1, 1, 0] * d with
    # d(0) = d(1) = 0.5 / (1 - gamma) after the start, i.e. mu = [0.5 + 2.25, 2.25, 0].
    np.testing.assert_allclose(mu, [2.75, 2.25, 0.0], atol=1e-7)
    F.data *= 5.0
    P.data[:] = 1.0
    np.testing.assert_array_equal(ap.feature_expectations(mdp, policy), mu)


def test_the_models_arrays_are_read_only() -> None:
    P, F = sparse_model_inputs()
    mdp = ap.TabularMDP(P, F, [1.0, 0.0, 0.0], 0.9)
    with pytest.raises(ValueError, match="read-only"):
        mdp.transitions.data[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        mdp.features.data[0] = 1.0


def test_per_action_sparse_matrices_are_copied_too() -> None:
    per_action = [sp.csr_matrix(np.full((2, 2), 0.5 + 1e-8)) for _ in range(2)]
    before = [matrix.data.copy() for matrix in per_action]
    as_stacked_transitions(per_action)
    for old, matrix in zip(before, per_action, strict=True):
        np.testing.assert_array_equal(matrix.data, old)


# ---------------------------------------------------------------------- non-real inputs
@pytest.mark.parametrize(
    "transitions",
    [
        np.full((1, 2, 2), "0.5"),
        np.full((1, 2, 2), 0.5 + 0.0j),
        np.full((1, 2, 2), 0.5 + 1.0j),
        [[[0.5, "0.5"], [0.5, 0.5]]],
        sp.csr_matrix(np.full((2, 2), 0.5 + 0.0j)),
    ],
    ids=["strings", "complex", "complex-imaginary", "mixed-list", "sparse-complex"],
)
def test_transitions_of_strings_or_complex_numbers_are_refused(transitions: object) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning on the way to the ValueError
        with pytest.raises(ValueError, match="transitions must hold real numbers"):
            ap.TabularMDP(transitions, np.eye(2), [1.0, 0.0], 0.9)


@pytest.mark.parametrize("features", [np.full((2, 1), "1"), np.eye(2) * (1 + 0j)])
def test_features_of_strings_or_complex_numbers_are_refused(features: np.ndarray) -> None:
    with pytest.raises(ValueError, match="features must hold real numbers"):
        ap.TabularMDP(np.full((1, 2, 2), 0.5), features, [1.0, 0.0], 0.9)
    with pytest.raises(ValueError, match="features must hold real numbers"):
        ap.normalize_features(features)


def test_rewards_policies_and_weights_of_strings_are_refused() -> None:
    mdp = ap.TabularMDP(np.full((2, 2, 2), 0.5), np.eye(2), [1.0, 0.0], 0.9)
    with pytest.raises(ValueError, match=r"reward .* must hold real numbers"):
        mdp.reward_table(np.array(["1", "0"]))
    with pytest.raises(ValueError, match=r"state-action rewards .* must hold real numbers"):
        mdp.reward_table(ap.StateActionRewards(np.full((2, 2), 1j)))
    with pytest.raises(ValueError, match="policy probabilities must hold real numbers"):
        ap.TabularPolicy([["0.5", "0.5"]])
    policy = ap.TabularPolicy.uniform(2, 2)
    with pytest.raises(ValueError, match="mixture weights lambda must hold real numbers"):
        ap.MixturePolicy([policy], ["1"])


def test_bools_and_integers_stay_accepted() -> None:
    mdp = ap.TabularMDP(
        np.array([[[True, False], [False, True]]]), np.eye(2, dtype=int), [1, 0], 0.9
    )
    assert mdp.transitions.dtype == np.float64
    np.testing.assert_array_equal(mdp.transitions.toarray(), np.eye(2))


# ---------------------------------------------------------------------- scalars and scales
@pytest.mark.parametrize("eps", ["0.1", None, float("nan"), -1.0, [0.1]])
def test_a_bad_eps_names_the_argument(eps: object) -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    with pytest.raises(ValueError, match="eps must be a non-negative number"):
        ap.projection(np.full(mdp.n_features, 0.5), ap.TabularInnerLoop(mdp), eps=eps)


@pytest.mark.parametrize("eps", ["0.1", None, 0.0])
def test_mwal_iterations_checks_eps(eps: object) -> None:
    with pytest.raises(ValueError, match="eps must be a positive number"):
        mwal_iterations(4, 0.9, eps)  # type: ignore[arg-type]


def test_an_overflowing_reward_scale_says_the_reward_is_too_large() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    huge = np.full(mdp.n_states, 1e308)
    with pytest.raises(ValueError, match=r"reward is too large.*rescale the reward") as caught:
        ap.value_iteration(mdp, huge)
    assert "tol" not in str(caught.value)
    with pytest.raises(ValueError, match="reward is too large"):
        ap.policy_iteration(mdp, huge)
    with pytest.raises(ValueError, match="reward is too large"):
        soft_value_iteration(mdp, huge)


def test_a_finite_large_reward_still_plans() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    reward = np.zeros(mdp.n_states)
    reward[0] = 1e300  # value scale 1e301: finite
    result = ap.value_iteration(mdp, reward)
    assert np.isfinite(result.values).all()


@pytest.mark.parametrize("tol", ["1e-6", float("inf"), 0.0, None])
def test_a_bad_tol_names_tol(tol: object) -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    if tol is None:
        ap.value_iteration(mdp, np.ones(mdp.n_states), tol=tol)  # None is the default
        return
    with pytest.raises(ValueError, match="tol must be a positive number"):
        ap.value_iteration(mdp, np.ones(mdp.n_states), tol=tol)  # type: ignore[arg-type]


def test_a_bad_tie_tolerance_names_it() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    with pytest.raises(ValueError, match="tie_tolerance"):
        ap.value_iteration(mdp, np.ones(mdp.n_states), tie_tolerance=-1.0)


@pytest.mark.parametrize("delta", ["0.05", 0.0, 1.0, float("nan")])
def test_bounds_check_delta(delta: object) -> None:
    with pytest.raises(ValueError, match=r"delta must lie in \(0, 1\)"):
        ap.sample_bound(4, 0.9, 0.1, delta)  # type: ignore[arg-type]


def test_sample_bound_refuses_an_overflowing_count() -> None:
    with pytest.raises(ValueError, match=r"eps = .* is too small"):
        ap.sample_bound(4, 0.9, 1e-200, 0.05)


# ---------------------------------------------------------------------- outer-loop steps
NAN_EXPERT = [np.nan, 0.6]


def test_the_steps_refuse_a_nan_mu_expert() -> None:
    with pytest.raises(ValueError, match="mu_expert contains NaN"):
        ap.projection_step(NAN_EXPERT, [0.2, 0.2], [0.55, 0.35])
    with pytest.raises(ValueError, match="mu_expert contains NaN"):
        ap.max_margin_step(NAN_EXPERT, [[0.2, 0.2]])
    with pytest.raises(ValueError, match="target contains NaN"):
        ap.nearest_point_in_hull(NAN_EXPERT, [[0.2, 0.2], [0.3, 0.3]])
    with pytest.raises(ValueError, match="points contains NaN"):
        ap.nearest_point_in_hull([0.8, 0.6], [[0.2, np.inf]])
    with pytest.raises(ValueError, match="mu_new contains NaN"):
        ap.projection_step([0.8, 0.6], [0.2, 0.2], [np.nan, 0.35])


def test_the_steps_refuse_magnitudes_whose_squares_overflow() -> None:
    huge = np.array([0.8, 0.6]) * 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a ValueError, not numpy overflow warnings
        with pytest.raises(ValueError, match="squares overflow"):
            ap.projection_step(huge, [0.2, 0.2], [0.55, 0.35])
        with pytest.raises(ValueError, match="squares overflow"):
            ap.max_margin_step(huge, [[0.2, 0.2]])
        with pytest.raises(ValueError, match="squares overflow"):
            ap.nearest_point_in_hull([0.8, 0.6], [[0.2, 1e200]])
        mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
        with pytest.raises(ValueError, match="squares overflow"):
            ap.projection(np.full(mdp.n_features, 1e200), ap.TabularInnerLoop(mdp), eps=0.1)


def test_the_steps_keep_the_seeds_worked_numbers() -> None:
    # The tutorial's worked example: mu_E = (0.8, 0.6), mu_0 = (0.2, 0.2), responses (0.55, 0.35)
    # and (0.75, 0.52): margins 0.7211, 0.3536, 0.0943 (hand-checkable: the second projection
    # is (0.7328, 0.5353), whose distance to mu_E is 0.0943).
    assert round(ap.max_margin_step([0.8, 0.6], [[0.2, 0.2]]).margin, 4) == 0.7211
    first = ap.projection_step([0.8, 0.6], [0.2, 0.2], [0.55, 0.35])
    assert round(first.margin, 4) == 0.3536
    second = ap.projection_step([0.8, 0.6], first.mu_bar, [0.75, 0.52])
    assert round(second.margin, 4) == 0.0943


def test_the_steps_refuse_mismatched_lengths() -> None:
    with pytest.raises(ValueError, match="mu_bar must have length 2"):
        ap.projection_step([0.8, 0.6], [0.2, 0.2, 0.1], [0.55, 0.35])


# ---------------------------------------------------------------------- indices and flags
def test_negative_or_fractional_indices_are_refused_not_wrapped() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    # numpy would read -1 as the last state, and 1.7 as 1: both silently wrong before.
    with pytest.raises(ValueError, match=r"states must lie in \[0, 16\)"):
        mdp.features_of([0, -1])
    with pytest.raises(ValueError, match="whole-number indices"):
        mdp.features_of([0.0, 1.7])
    np.testing.assert_array_equal(mdp.features_of([0.0, 5.0]), mdp.features_of([0, 5]))
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 4\)"):
        mdp.transitions_for_actions(np.full(mdp.n_states, -1))
    with pytest.raises(ValueError, match="action must be an integer"):
        mdp.transition_matrix("0")  # type: ignore[arg-type]
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    with pytest.raises(ValueError, match=r"states must lie in \[0, 16\)"):
        policy.sample_actions([16], np.random.default_rng(0))


def test_an_occupancy_of_strings_or_nan_is_refused() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    with pytest.raises(ValueError, match="occupancy must hold real numbers"):
        mdp.expected_features(np.full(mdp.n_states, "1"))
    with pytest.raises(ValueError, match="occupancy contains NaN"):
        mdp.expected_features(np.full(mdp.n_states, np.nan))


def test_soft_planning_needs_a_boolean_causal() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    with pytest.raises(ValueError, match="causal must be True"):
        soft_value_iteration(mdp, np.ones(mdp.n_states), causal="no")  # type: ignore[arg-type]


def test_the_outer_loop_checks_a_given_gamma_and_the_hull_tol() -> None:
    mdp = ap.gridworld(size=4, macrocell_size=2, gamma=0.9)
    mu = np.full(mdp.n_features, 0.5)
    with pytest.raises(ValueError, match="gamma must"):
        ap.projection(mu, ap.TabularInnerLoop(mdp), eps=0.1, gamma="0.9")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tol must be a positive number"):
        ap.nearest_point_in_hull([0.8, 0.6], [[0.2, 0.2]], tol=-1.0)
