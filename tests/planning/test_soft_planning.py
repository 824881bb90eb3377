"""Soft (log-sum-exp) planning and the shared stopping rule.

Dense brute force, closed forms, and the MacQueen guarantees.
"""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.planning.soft import (
    soft_occupancy_measure,
    soft_policy_iteration,
    soft_value_iteration,
)
from apprenticeship.planning.tolerance import (
    MacQueenBounds,
    default_tolerance,
    soft_value_scale,
    value_scale,
)
from conftest import brute_force_optimum, brute_force_policy_values, dense_transitions


# ---------------------------------------------------------------------- dense references
def plain_backup(P: np.ndarray, table: np.ndarray, V: np.ndarray, gamma: float, causal: bool):
    """One soft backup written plainly with dense arrays: returns (Q, V)."""
    if causal:
        expectation = np.einsum("ast,t->sa", P, V)
    else:
        expectation = np.log(np.einsum("ast,t->sa", P, np.exp(V)))
    Q = table + gamma * expectation
    return Q, np.log(np.exp(Q).sum(axis=1))


def brute_force_infinite(mdp: ap.TabularMDP, table: np.ndarray, causal: bool):
    P, V = dense_transitions(mdp), np.zeros(mdp.n_states)
    for _ in range(3000):  # gamma <= 0.9: the error is below 0.9^3000 * V
        Q, V = plain_backup(P, table, V, mdp.gamma, causal)
    return Q, V


def brute_force_finite(mdp: ap.TabularMDP, table: np.ndarray, horizon: int, causal: bool):
    P = dense_transitions(mdp)
    values = [np.zeros(mdp.n_states)]
    qs = []
    for _ in range(horizon):
        Q, V = plain_backup(P, table, values[0], mdp.gamma, causal)
        values.insert(0, V)
        qs.insert(0, Q)
    return np.array(qs), np.array(values)


# ---------------------------------------------------------------------- soft planning
@pytest.mark.parametrize("causal", [True, False])
@pytest.mark.parametrize("seed", range(3))
def test_soft_planning_matches_a_plain_dense_recursion(causal: bool, seed: int) -> None:
    mdp = ap.random_mdp(6, 3, 4, branching=3, gamma=0.9, seed=seed)
    table = np.random.default_rng(seed).normal(size=(6, 3))
    Q, V = brute_force_infinite(mdp, table, causal)
    for result in (
        soft_value_iteration(mdp, table, causal=causal, tol=1e-11),
        soft_policy_iteration(mdp, table, causal=causal, tol=1e-11),
    ):
        assert result.converged and result.error_bound <= 1e-11
        assert np.abs(result.values - V).max() <= result.error_bound + 1e-12
        assert np.abs(result.q_values - Q).max() <= result.error_bound + 1e-12
        np.testing.assert_allclose(result.policy.probabilities, np.exp(Q - V[:, None]), atol=1e-10)
    qs, values = brute_force_finite(mdp, table, 7, causal)
    finite = soft_value_iteration(mdp, table, causal=causal, horizon=7)
    np.testing.assert_allclose(finite.values, values, atol=1e-12)
    np.testing.assert_allclose(finite.q_values, qs, atol=1e-12)
    for t in range(7):
        np.testing.assert_allclose(
            finite.policies[t].probabilities, np.exp(qs[t] - values[t][:, None]), atol=1e-12
        )


def test_state_rewards_and_feature_weights_become_action_independent_tables() -> None:
    mdp = ap.random_mdp(6, 3, 4, seed=4, gamma=0.9)
    weights = np.array([1.0, -2.0, 0.5, 0.0])
    by_weights = soft_policy_iteration(mdp, weights)
    table = np.repeat((mdp.features @ weights)[:, None], 3, axis=1)
    np.testing.assert_allclose(soft_policy_iteration(mdp, table).values, by_weights.values)
    by_states = soft_policy_iteration(mdp, ap.StateRewards(mdp.features @ weights))
    np.testing.assert_allclose(by_states.values, by_weights.values)


def test_the_optimistic_backup_is_never_below_the_causal_one() -> None:
    mdp = ap.random_mdp(10, 3, 4, seed=2, gamma=0.9)
    weights = np.array([3.0, -1.0, 2.0, 0.0])
    causal = soft_policy_iteration(mdp, weights, causal=True)
    optimistic = soft_policy_iteration(mdp, weights, causal=False)
    assert (optimistic.values >= causal.values - 1e-9).all()  # Jensen: log E exp V >= E V
    assert (optimistic.values - causal.values).max() > 1e-3


def test_no_overflow_on_a_10000_state_gridworld_with_huge_rewards() -> None:
    mdp = ap.gridworld(size=100, macrocell_size=10)
    weights = 1000.0 * ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
    causal = soft_policy_iteration(mdp, weights)
    assert causal.converged and np.isfinite(causal.values).all()
    assert causal.values.max() > 1e3  # exp(V) overflows float64 beyond V = 709
    probabilities = causal.policy.probabilities
    assert np.isfinite(probabilities).all()
    np.testing.assert_allclose(probabilities.sum(axis=1), 1.0)
    # V* <= V_soft and V^pi_soft >= V_soft - log(A) / (1 - gamma) (the entropy bonus is at most
    # log A per step), so the soft policy loses at most log(A) / (1 - gamma) of true reward.
    hard = ap.policy_values(mdp, ap.policy_iteration(mdp, weights).policy, weights)
    soft = ap.policy_values(mdp, causal.policy, weights)
    assert (hard - soft).max() <= np.log(4) / (1 - mdp.gamma)
    assert (causal.values >= hard - 1e-6).all()
    for result in (
        soft_value_iteration(mdp, weights, causal=False, max_iterations=40),
        soft_value_iteration(mdp, weights, causal=False, horizon=40),
    ):
        assert np.isfinite(result.values).all() and np.isfinite(result.q_values).all()
        assert np.isfinite(result.log_probabilities).all()
    assert np.isfinite(soft_occupancy_measure(mdp, causal)).all()


def test_soft_policy_rows_sum_to_one_with_huge_rewards() -> None:
    """Rounding of Q - V at values ~1e12 must not break the policy's row sums."""
    mdp = ap.random_mdp(30, 4, 5, gamma=0.9, seed=1)
    rewards = np.random.default_rng(0).uniform(-1e11, 1e11, size=30)
    policy = soft_value_iteration(mdp, ap.StateRewards(rewards)).policy
    np.testing.assert_allclose(policy.probabilities.sum(axis=1), 1.0, atol=1e-12)


# ---------------------------------------------------------------------- closed forms and identities
@pytest.mark.parametrize("causal", [True, False])
def test_value_iteration_and_policy_iteration_agree(causal: bool) -> None:
    mdp = ap.random_mdp(15, 3, 4, branching=4, gamma=0.95, seed=7)
    weights = np.array([1.5, -0.5, 2.0, 0.0])
    slow = soft_value_iteration(mdp, weights, causal=causal, tol=1e-10)
    newton = soft_policy_iteration(mdp, weights, causal=causal, tol=1e-10)
    assert slow.converged and newton.converged
    assert newton.iterations < slow.iterations
    bound = slow.error_bound + newton.error_bound
    assert np.abs(slow.values - newton.values).max() <= bound
    assert np.abs(slow.q_values - newton.q_values).max() <= bound
    # log pi = Q - V, so the log-policies differ by at most twice that.
    assert np.abs(slow.log_probabilities - newton.log_probabilities).max() <= 2 * bound


@pytest.mark.parametrize("horizon", [1, 4, 11])
def test_finite_horizon_occupancy_sums_to_the_discounted_step_count(horizon: int) -> None:
    mdp = ap.random_mdp(9, 3, 4, gamma=0.8, seed=3)
    result = soft_value_iteration(mdp, [1.0, 0.0, -1.0, 2.0], horizon=horizon)
    expected = sum(0.8**t for t in range(horizon))
    for optimistic in (False, True):
        occupancy = soft_occupancy_measure(mdp, result, optimistic=optimistic)
        assert (occupancy >= 0).all()
        assert occupancy.sum() == pytest.approx(expected, rel=1e-12)


def test_infinite_horizon_occupancy_sums_to_one_over_one_minus_gamma() -> None:
    mdp = ap.random_mdp(9, 3, 4, gamma=0.8, seed=3)
    for causal in (True, False):
        result = soft_policy_iteration(mdp, [1.0, 0.0, -1.0, 2.0], causal=causal)
        for optimistic in (False, True):
            occupancy = soft_occupancy_measure(mdp, result, optimistic=optimistic)
            assert occupancy.sum() == pytest.approx(1 / (1 - 0.8), rel=1e-10)


def test_soft_values_lie_between_the_optimal_values_and_the_entropy_bonus() -> None:
    # Brute force V* over all 3^4 deterministic policies; the causal soft value adds a
    # discounted entropy in [0, log A / (1 - gamma)] to some policy's value.
    mdp = ap.random_mdp(4, 3, 2, branching=2, gamma=0.7, seed=11)
    rewards = np.array([1.0, -2.0, 0.5, 3.0])
    optimal, _ = brute_force_optimum(mdp, rewards)
    soft = soft_policy_iteration(mdp, ap.StateRewards(rewards), tol=1e-12)
    assert (soft.values >= optimal - 1e-10).all()
    assert (soft.values <= optimal + np.log(3) / (1 - 0.7) + 1e-10).all()


def test_causal_soft_value_is_the_entropy_regularised_value_of_the_soft_policy() -> None:
    # V_soft = (I - gamma P_pi)^-1 (r_pi + H_pi), the regularised return of the soft policy, and
    # no other policy (random perturbations here) has a larger regularised return.
    mdp = ap.random_mdp(6, 3, 4, branching=3, gamma=0.9, seed=2)
    table = np.random.default_rng(2).normal(size=(6, 3))
    soft = soft_policy_iteration(mdp, table, tol=1e-12)

    def regularised(probabilities: np.ndarray) -> np.ndarray:
        logs = np.log(np.where(probabilities > 0, probabilities, 1.0))
        bonus = (probabilities * (table - logs)).sum(axis=1)
        return brute_force_policy_values(mdp, probabilities, bonus)

    np.testing.assert_allclose(regularised(soft.policy.probabilities), soft.values, atol=1e-9)
    rng = np.random.default_rng(0)
    for _ in range(20):
        other = soft.policy.probabilities * np.exp(0.3 * rng.normal(size=(6, 3)))
        other /= other.sum(axis=1, keepdims=True)
        assert (regularised(other) <= soft.values + 1e-9).all()


def test_the_error_bound_holds_even_when_the_iteration_cap_stops_early() -> None:
    mdp = ap.random_mdp(8, 2, 3, gamma=0.95, seed=4)
    weights = [2.0, -1.0, 0.5]
    exact = soft_policy_iteration(mdp, weights, tol=1e-13)
    for cap in (1, 3, 10):
        early = soft_value_iteration(mdp, weights, max_iterations=cap, tol=1e-300)
        assert not early.converged and early.iterations == cap
        assert np.abs(early.values - exact.values).max() <= early.error_bound + 1e-12
        assert np.abs(early.q_values - exact.q_values).max() <= early.error_bound + 1e-12


def test_a_warm_start_converges_to_the_same_values() -> None:
    mdp = ap.random_mdp(10, 3, 4, gamma=0.9, seed=6)
    weights = [1.0, 0.0, 0.0, -1.0]
    cold = soft_value_iteration(mdp, weights, tol=1e-11)
    warm = soft_value_iteration(mdp, weights, tol=1e-11, initial_values=cold.values + 3.0)
    assert np.abs(warm.values - cold.values).max() <= warm.error_bound + cold.error_bound


def test_a_horizon_one_policy_is_the_softmax_of_the_reward() -> None:
    mdp = ap.random_mdp(5, 3, 2, gamma=0.9, seed=1)
    table = np.random.default_rng(1).normal(size=(5, 3))
    result = soft_value_iteration(mdp, table, horizon=1)
    expected = np.exp(table) / np.exp(table).sum(axis=1, keepdims=True)
    np.testing.assert_allclose(result.policies[0].probabilities, expected, rtol=1e-12)
    np.testing.assert_allclose(result.values[0], np.log(np.exp(table).sum(axis=1)), rtol=1e-12)
    with pytest.raises(ValueError, match="time-indexed"):
        _ = result.policy


# ---------------------------------------------------------------------- tolerance and stopping
def test_value_scales_are_the_largest_possible_values() -> None:
    assert value_scale(np.array([0.5, -4.0]), 0.75) == pytest.approx(16.0)
    assert value_scale(np.zeros(3), 0.9) == 1.0
    assert soft_value_scale(np.full((2, 4), -1.0), 0.5) == pytest.approx(2 * (1 + np.log(4)))
    assert default_tolerance(None, 1e-3, 8.0) == pytest.approx(8e-3)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="tol must be a positive number"):
            default_tolerance(bad, 1e-3, 8.0)


def test_macqueen_bounds_bracket_the_optimal_values() -> None:
    # One value-iteration step from V = 0 on a small MDP; the bounds of the theory must hold.
    mdp = ap.random_mdp(4, 2, 2, branching=2, gamma=0.8, seed=5)
    rewards = np.array([1.0, 0.0, -1.0, 2.0])
    optimal, _ = brute_force_optimum(mdp, rewards)
    P = dense_transitions(mdp)
    values = np.zeros(4)
    for _ in range(3):
        backed_up = (rewards[:, None] + 0.8 * np.einsum("ast,t->sa", P, values)).max(axis=1)
        bounds = MacQueenBounds.of(backed_up - values, 0.8)
        factor = 0.8 / 0.2
        assert bounds.factor == pytest.approx(factor)
        assert (backed_up + factor * bounds.low <= optimal + 1e-12).all()
        assert (optimal <= backed_up + factor * bounds.high + 1e-12).all()
        centred = backed_up + bounds.centre_shift
        assert np.abs(centred - optimal).max() <= bounds.value_error_bound + 1e-12
        assert bounds.greedy_loss_bound == pytest.approx(2 * bounds.value_error_bound)
        assert bounds.greedy_within(bounds.greedy_loss_bound * (1 + 1e-12))
        assert not bounds.greedy_within(bounds.greedy_loss_bound * 0.5)
        assert bounds.values_within(bounds.value_error_bound)
        values = backed_up
    assert MacQueenBounds(0.0, 5.0, 0.0).greedy_within(1e-9)  # gamma = 0: T V is exact
    with pytest.raises(ValueError, match="low must be at most high"):
        MacQueenBounds(1.0, 0.0, 0.5)


# ---------------------------------------------------------------------- the held factor
def test_the_column_wise_logsumexp_matches_scipys() -> None:
    from scipy.special import logsumexp

    from apprenticeship.planning.soft_backups import logsumexp_rows

    rng = np.random.default_rng(3)
    for n_actions in (1, 4, 7):
        q_values = rng.normal(scale=50.0, size=(200, n_actions))
        q_values[0] = 1e300  # no overflow: the row maximum is subtracted first
        q_values[1, 0] = -1e300  # nor any trouble from one hopeless action
        expected = logsumexp(q_values, axis=1)
        np.testing.assert_allclose(logsumexp_rows(q_values), expected, rtol=1e-15, atol=0)


@pytest.mark.parametrize("causal", [True, False])
def test_a_held_factor_gives_the_same_answers_for_nearby_and_distant_rewards(
    causal: bool,
) -> None:
    """A sequence of rewards solved with one solver that keeps its factor, against cold solves.

    As MaxEnt's L-BFGS makes them: every result within its error bound of a cold solve, every
    occupancy within the l1 tolerance of a fresh direct one; close rewards need no new
    factorisation.
    """
    from apprenticeship.planning.soft import OCCUPANCY_TOLERANCE, SoftPolicyIterationSolver

    mdp = ap.random_mdp(60, 3, 5, branching=4, gamma=0.95, seed=2)
    base = np.array([1.0, -0.5, 0.25, 2.0, 0.0])
    solver = SoftPolicyIterationSolver(mdp, causal=causal)
    for step, weights in enumerate([base, base + 1e-4, base + 2e-4, 8.0 * base[::-1], base]):
        before = solver.factorisations
        held = solver.plan(ap.FeatureWeights(weights), tol=1e-11)
        cold = soft_value_iteration(mdp, weights, causal=causal, tol=1e-11)
        assert held.converged and held.error_bound <= 1e-11
        np.testing.assert_allclose(held.values, cold.values, rtol=0, atol=3e-11)
        occupancy = solver.occupancy(held, optimistic=not causal)
        fresh = soft_occupancy_measure(mdp, held, optimistic=not causal)
        assert np.abs(occupancy - fresh).sum() <= 2 * OCCUPANCY_TOLERANCE / (1 - mdp.gamma)
        if step in (1, 2):  # a small move: chord steps and refinement with the held factor
            assert solver.factorisations == before
    assert solver.factorisations >= 2  # the distant reward needed a new factor


def test_a_held_factor_with_a_stalling_refinement_falls_back_to_a_fresh_factor() -> None:
    from apprenticeship.planning.soft import SoftPolicyIterationSolver

    mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.99)
    solver = SoftPolicyIterationSolver(mdp)
    solver.plan(ap.FeatureWeights([40.0, 0.0, 0.0, -40.0]))  # a near-deterministic policy
    far = soft_policy_iteration(mdp, [-40.0, 0.0, 0.0, 40.0])  # its opposite, solved apart
    before = solver.factorisations
    occupancy = solver.occupancy(far)
    assert solver.factorisations == before + 1  # the held factor could not refine it
    np.testing.assert_allclose(occupancy, soft_occupancy_measure(mdp, far), rtol=1e-12)


@pytest.mark.parametrize("causal", [True, False])
def test_a_held_pardiso_factor_gives_the_superlu_answers(
    causal: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The held factor's PARDISO backend, forced on a small model, agrees with SuperLU's.

    PARDISO is the default from 10,000 states with the fast extra. The same values and
    occupancies as the SuperLU one over a sequence of near and far rewards, with one symbolic
    analysis for all of them.
    """
    pytest.importorskip("pypardiso")
    from apprenticeship import _linear
    from apprenticeship.planning.soft import OCCUPANCY_TOLERANCE, SoftPolicyIterationSolver

    mdp = ap.gridworld(size=16, macrocell_size=4, gamma=0.95)
    superlu = SoftPolicyIterationSolver(mdp, causal=causal)
    monkeypatch.setattr(_linear, "PARDISO_CHAIN_MIN_STATES", 0)
    pardiso = SoftPolicyIterationSolver(mdp, causal=causal)
    assert pardiso._method == "pardiso" and superlu._method == "direct"
    base = np.linspace(-1.0, 1.0, 16)
    for weights in (base, base + 1e-3, 6.0 * base[::-1], base):
        results = [
            solver.plan(ap.FeatureWeights(weights), tol=1e-11) for solver in (pardiso, superlu)
        ]
        assert all(result.converged for result in results)
        np.testing.assert_allclose(results[0].values, results[1].values, rtol=0, atol=3e-11)
        occupancies = [
            solver.occupancy(result, optimistic=not causal)
            for solver, result in zip((pardiso, superlu), results, strict=True)
        ]
        assert np.abs(occupancies[0] - occupancies[1]).sum() <= 2 * OCCUPANCY_TOLERANCE / 0.05
    assert pardiso.factorisations >= 2
    assert pardiso._pardiso is not None and pardiso._pardiso.analyses == 1


def test_chord_steps_stop_when_a_new_factor_is_cheaper() -> None:
    """The cost rule for refactorising the held factor.

    With contraction ``c`` per chord step, ``log(remaining) / -log(c)`` steps are left; a
    refactorisation is taken once that exceeds its cost in solves (SuperLU 40, PARDISO 12) plus
    the 3 steps after it.
    """
    from apprenticeship.planning.soft import SoftPolicyIterationSolver

    solver = SoftPolicyIterationSolver(ap.gridworld(size=8, macrocell_size=4, gamma=0.9))
    assert solver._method == "direct"
    # 1e12 below: 40 steps at contraction 0.5, 12 at 0.1, 47 at 0.555.
    assert not solver._chord_too_slow(0.5, 1e12)
    assert solver._chord_too_slow(0.555, 1e12)
    assert not solver._chord_too_slow(0.9999, 1.0)  # already there
    assert not solver._chord_too_slow(0.0, 1e12)  # exact in one step
    solver._method = "pardiso"  # the rule only (no factor is made here)
    assert solver._chord_too_slow(0.5, 1e12)
    assert not solver._chord_too_slow(0.1, 1e12)
