"""Inputs that used to give wrong answers or errors from deep inside numpy.

Scale-free outer loops, MaxEnt problems without a maximiser, soft values that lose all precision.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import apprenticeship as ap
from apprenticeship.irl.maxent import MaxEntShiftWarning

WORKED_EXPERT = np.array([0.8, 0.6])
WORKED_INITIAL = np.array([0.2, 0.2])
WORKED_RESPONSES = np.array([[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
#: The worked example's margins ||mu_E - mu_bar_i||: sqrt(0.52), sqrt(0.125), 0.0943.
WORKED_MARGINS = [np.sqrt(0.52), np.sqrt(0.125), 0.09433981132056603]


@settings(max_examples=60, deadline=None)
@given(
    exponent=st.integers(-300, 140),
    algorithm=st.sampled_from(["projection", "max_margin"]),
)
def test_the_outer_loops_do_not_depend_on_the_scale_of_their_inputs(
    exponent: int, algorithm: str
) -> None:
    scale = 10.0**exponent
    inner = ap.ReplayInnerLoop(WORKED_INITIAL * scale, list(WORKED_RESPONSES * scale))
    result = ap.apprenticeship_learning(
        WORKED_EXPERT * scale,
        inner,
        algorithm=algorithm,
        eps=0.1 * scale,  # type: ignore[arg-type]
    )
    # Both reach the same three margins (every response lies on the hull's boundary).
    np.testing.assert_allclose(np.array(result.margins) / scale, WORKED_MARGINS, rtol=1e-9)
    assert result.stop_reason == "margin <= eps" and result.converged
    np.testing.assert_allclose(result.guarantee / scale, WORKED_MARGINS[-1], rtol=1e-9)


def test_max_margin_at_1e_minus_160_reports_the_true_margin_not_zero() -> None:
    scale = 1e-160
    inner = ap.ReplayInnerLoop(WORKED_INITIAL * scale, list(WORKED_RESPONSES * scale))
    result = ap.max_margin(WORKED_EXPERT * scale, inner, eps=0.01 * scale, max_iterations=3)
    assert result.margins[0] == pytest.approx(WORKED_MARGINS[0] * scale, rel=1e-12)
    assert not result.converged and result.stop_reason == "max_iterations"


def truncated_gridworld_demonstrations(horizon: int) -> tuple[ap.TabularMDP, ap.Demonstrations]:
    mdp = ap.gridworld(32, 8)
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    demos = ap.rollout(mdp, policy, 16, horizon, np.random.default_rng(0))
    return mdp, demos


@pytest.mark.parametrize("causal", [True, False])
def test_maxent_fits_truncated_demonstrations_up_to_the_shift_no_policy_can_make(
    causal: bool,
) -> None:
    # One-hot macrocell features: every policy's mu sums to 1 / (1 - gamma) = 100, while 50-step
    # demonstrations sum to (1 - 0.99^51) / 0.01 = 40.1. The dual then grows without bound along
    # theta = -c 1, which changes no policy (before: NaN soft values at ||theta|| ~ 2e13 for the
    # non-causal model, theta = 5e12 and a divergence warning for the causal one).
    mdp, demos = truncated_gridworld_demonstrations(50)
    mu_expert = ap.empirical_feature_expectations(demos, mdp, mdp.gamma)
    assert mu_expert.sum() == pytest.approx((1 - 0.99**51) / 0.01)
    with pytest.warns(MaxEntShiftWarning, match=r"mu sums to 100 .* mu_E sums to 40\.1"):
        result = ap.maxent_irl(mdp, demos, causal=causal)
    assert result.converged and not result.diverged
    assert abs(result.weights.sum()) < 1e-9 * np.linalg.norm(result.weights)  # theta . 1 = 0
    if causal:  # matched up to the same shift of every feature, (100 - 40.1) / 16
        shift = (100.0 - mu_expert.sum()) / mdp.n_features
        np.testing.assert_allclose(-result.feature_gap, shift, atol=1e-3 * shift)


def test_a_reachable_mu_e_gets_no_shift() -> None:
    mdp = ap.gridworld(16, 4)
    expert = ap.soft_policy_iteration(mdp, np.linspace(-1.0, 1.0, mdp.n_features)).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MaxEntShiftWarning)
        result = ap.maxent_irl(mdp, mu_expert)
    assert result.converged
    assert np.abs(result.feature_gap).max() < 1e-5


def zero_feature_mdp(n_features: int, zero_columns: list[int]) -> ap.TabularMDP:
    base = ap.random_mdp(6, 2, n_features, seed=0)
    features = np.array(base.features)
    features[:, zero_columns] = 0.0
    return ap.TabularMDP(base.transitions, features, base.initial, base.gamma)


@pytest.mark.parametrize("mu_expert", [np.zeros(3), np.ones(3)])
def test_maxent_refuses_features_that_are_zero_everywhere(mu_expert: np.ndarray) -> None:
    mdp = zero_feature_mdp(3, [0, 1, 2])
    with pytest.raises(ValueError, match="every feature is zero in every state"):
        ap.maxent_irl(mdp, mu_expert)


def test_maxent_refuses_a_positive_mu_e_on_a_feature_that_is_zero_everywhere() -> None:
    mdp = zero_feature_mdp(3, [1])
    mu = np.array(ap.feature_expectations(mdp, ap.TabularPolicy.uniform(6, 2)))
    assert mu[1] == 0.0
    ap.maxent_irl(mdp, mu, max_iterations=20)  # a reachable mu_E is fine
    mu[1] = 0.5
    with pytest.raises(ValueError, match=r"feature 1 is zero in every state.* mu_E\[1\] = 0\.5"):
        ap.maxent_irl(mdp, mu)


def test_soft_planning_at_a_scale_where_exponentials_cancel_is_a_value_error() -> None:
    mdp = ap.gridworld(8, 4)
    rewards = np.full(mdp.n_states, 1e306)
    rewards[::2] = -1e306
    with pytest.raises(ValueError, match="rescale the reward"):
        ap.soft_policy_iteration(mdp, rewards)
