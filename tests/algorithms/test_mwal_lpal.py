"""MWAL (Syed & Schapire 2007) and LPAL (Syed, Bowling & Schapire 2008): facts, not snapshots.

LPAL is checked against its constraints, against two independent formulations of the game value
(the same LP built dense by loops and solved by dual simplex; and the LP over mixtures of all
deterministic policies, whose occupancies are the vertices of the occupancy polytope), and against
the sparse engine's exact ``mu``. MWAL is checked against its update rule, its simplex, its
guarantee with ``v*`` from LPAL, and on gridworlds with good, bad and signed-reward experts.
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.optimize import linprog

import apprenticeship as ap
from apprenticeship.algorithms.linear_program import LPALResult, lpal, lpal_constraints
from apprenticeship.algorithms.multiplicative_weights import (
    MWALGuarantee,
    mwal,
    mwal_guarantee,
    mwal_iterations,
    mwal_regret,
)
from conftest import brute_force_feature_expectations, dense_features, dense_transitions

# ---------------------------------------------------------------------------- helpers


def deterministic_mus(mdp: ap.TabularMDP) -> np.ndarray:
    """``mu`` of every deterministic policy (dense inverses; tiny MDPs only), shape ``(A^S, k)``."""
    rows = []
    for actions in itertools.product(range(mdp.n_actions), repeat=mdp.n_states):
        rows.append(brute_force_feature_expectations(mdp, np.eye(mdp.n_actions)[list(actions)]))
    return np.array(rows)


def game_value_over_mixtures(mus: np.ndarray, mu_expert: np.ndarray) -> float:
    """``max_lambda min_i (lambda @ mus - mu_E)_i`` over the simplex: ``v*`` from the vertices."""
    n, k = mus.shape
    # Variables [lambda (n), t]; maximise t s.t. t - (lambda @ mus)_i <= -mu_E,i, sum lambda = 1.
    solution = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=np.hstack([-mus.T, np.ones((k, 1))]),
        b_ub=-mu_expert,
        A_eq=np.r_[np.ones(n), 0.0][None, :],
        b_eq=[1.0],
        bounds=[(0, None)] * n + [(None, None)],
        method="highs-ds",
    )
    assert solution.status == 0
    return float(-solution.fun)


def dense_lpal_value(mdp: ap.TabularMDP, mu_expert: np.ndarray) -> float:
    """The LPAL program written out entry by entry (dense) and solved by dual simplex."""
    P = dense_transitions(mdp)  # (A, S, S): P[a, s, s2]
    Phi = dense_features(mdp)
    S, A, k = mdp.n_states, mdp.n_actions, mdp.n_features
    column = {(s, a): s * A + a for s in range(S) for a in range(A)}
    A_eq = np.zeros((S, S * A + 1))
    for s in range(S):
        for a in range(A):
            A_eq[s, column[s, a]] += 1.0
        for s_prev in range(S):
            for a_prev in range(A):
                A_eq[s, column[s_prev, a_prev]] -= mdp.gamma * P[a_prev, s_prev, s]
    A_ub = np.zeros((k, S * A + 1))
    for i in range(k):
        for s in range(S):
            for a in range(A):
                A_ub[i, column[s, a]] = -Phi[s, i]
        A_ub[i, -1] = 1.0
    solution = linprog(
        np.r_[np.zeros(S * A), -1.0],
        A_ub=A_ub,
        b_ub=-mu_expert,
        A_eq=A_eq,
        b_eq=mdp.initial,
        bounds=[(0, None)] * (S * A) + [(None, None)],
        method="highs-ds",
    )
    assert solution.status == 0
    return float(-solution.fun)


def subset_world(gamma: float = 0.9) -> ap.TabularMDP:
    """A 16 x 16 gridworld whose 3 features are 3 of its 16 macrocells.

    The rest of the grid carries no feature, so a policy can gain on every feature at once
    (``v* > 0`` for weak experts), unlike the full macrocell partition where
    ``sum(mu) = 1 / (1 - gamma)``.
    """
    base = ap.gridworld(size=16, macrocell_size=4, gamma=gamma)
    features = base.features.toarray()[:, [0, 5, 15]]
    return ap.TabularMDP(base.transitions, features=features, initial=base.initial, gamma=gamma)


class RecordingInnerLoop:
    """Wraps an inner loop and keeps the weights of every best-response request."""

    def __init__(self, inner: ap.TabularInnerLoop) -> None:
        self.inner = inner
        self.requested: list[np.ndarray] = []

    @property
    def n_features(self) -> int:
        return self.inner.n_features

    @property
    def gamma(self) -> float:
        return self.inner.gamma

    def initial_policy(self) -> ap.TabularPolicy:
        return self.inner.initial_policy()

    def evaluate(self, policy: Any, rng: np.random.Generator) -> ap.InnerLoopResponse[Any]:
        return self.inner.evaluate(policy, rng)

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> ap.InnerLoopResponse[Any]:
        self.requested.append(np.array(weights))
        return self.inner.best_response(weights, rng)


@pytest.fixture(scope="module")
def tiny() -> tuple[ap.TabularMDP, np.ndarray]:
    """5 states, 2 actions, 3 features; mu_E of a fixed stochastic policy."""
    mdp = ap.random_mdp(5, 2, 3, branching=2, gamma=0.8, seed=3)
    expert = np.random.default_rng(0).dirichlet(np.ones(2), size=5)
    return mdp, brute_force_feature_expectations(mdp, expert)


@pytest.fixture(scope="module")
def grid16() -> tuple[ap.TabularMDP, np.ndarray, ap.TabularPolicy, np.ndarray]:
    mdp = ap.gridworld(size=16, macrocell_size=4, gamma=0.9)
    true_weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(1))
    expert = ap.policy_iteration(mdp, true_weights).policy
    return mdp, true_weights, expert, ap.feature_expectations(mdp, expert)


# ---------------------------------------------------------------------------- LPAL


def test_lpal_occupancy_satisfies_the_flow_constraints(tiny) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    result = lpal(mdp, mu_expert)
    x = result.occupancy
    assert isinstance(result, LPALResult) and result.status == 0
    assert x.shape == (mdp.n_states, mdp.n_actions) and x.min() >= 0.0
    assert x.sum() == pytest.approx(1.0 / (1.0 - mdp.gamma), abs=1e-7)
    P = dense_transitions(mdp)  # P[a, s_prev, s]
    inflow = np.einsum("pa,aps->s", x, P)
    np.testing.assert_allclose(x.sum(axis=1) - mdp.gamma * inflow, mdp.initial, atol=1e-7)
    assert result.flow_residual <= 1e-7
    # B is the smallest feature gap of x, the LP's mu = Phi^T sum_a x(., a).
    np.testing.assert_allclose(
        result.feature_expectations, dense_features(mdp).T @ x.sum(axis=1), atol=1e-12
    )
    assert result.worst_case_gap == pytest.approx(result.margin, abs=1e-7)


def test_lpal_constraint_blocks_are_sparse_and_right() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
    flow, features = lpal_constraints(mdp)
    assert flow.format == "csr" and features.format == "csr"
    assert flow.nnz <= mdp.n_states * mdp.n_actions + mdp.transitions.nnz
    dense_P = mdp.transitions.toarray()  # (S A, S), row s * A + a
    summing = np.kron(np.eye(mdp.n_states), np.ones((1, mdp.n_actions)))
    np.testing.assert_allclose(flow.toarray(), summing - mdp.gamma * dense_P.T, atol=1e-15)
    np.testing.assert_allclose(features.toarray(), dense_features(mdp).T @ summing)


@pytest.mark.parametrize("seed", range(4))
def test_lpal_value_is_the_game_value(seed: int) -> None:
    mdp = ap.random_mdp(4, 3, 3, branching=2, gamma=0.85, seed=seed)
    rng = np.random.default_rng(seed)
    mus = deterministic_mus(mdp)
    # mu_E halfway between two deterministic policies: a mixture may beat every vertex.
    first, second = rng.choice(mus.shape[0], size=2, replace=False)
    mu_expert = 0.5 * (mus[first] + mus[second]) + rng.normal(0.0, 0.05, size=3)
    result = lpal(mdp, mu_expert)
    best_deterministic = float((mus - mu_expert).min(axis=1).max())
    assert result.margin >= best_deterministic - 1e-9
    assert result.margin == pytest.approx(game_value_over_mixtures(mus, mu_expert), abs=1e-7)
    assert result.margin == pytest.approx(dense_lpal_value(mdp, mu_expert), abs=1e-7)
    # The LP's policy attains B: its exact mu has min gap B.
    exact = brute_force_feature_expectations(mdp, result.policy.probabilities)
    assert float((exact - mu_expert).min()) == pytest.approx(result.margin, abs=1e-7)


def two_absorbing_states() -> ap.TabularMDP:
    """Two absorbing states, one per feature, reached by action 0 or 1 from the start (gamma 0.5).

    Action 0 leads to the state paying feature 0, action 1 to the one paying feature 1.
    """
    stay = np.eye(3)
    transitions = np.array([stay, stay])
    transitions[0, 0] = [0.0, 1.0, 0.0]
    transitions[1, 0] = [0.0, 0.0, 1.0]
    features = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    return ap.TabularMDP(transitions, features=features, initial=[1.0, 0.0, 0.0], gamma=0.5)


@pytest.mark.parametrize("method", ["auto", "clarabel"])
def test_lpal_optimum_can_need_a_stochastic_policy(method: str) -> None:
    """The two-absorbing-states example: the vertices miss the 50/50 policy's min gap.

    From the start state, action 0 leads to an absorbing state paying feature 0 and action 1 to
    one paying feature 1: every deterministic policy earns one feature only (min gap 0), the
    50/50 policy earns both (min gap gamma / (2 (1 - gamma)) = 0.5).
    """
    mdp = two_absorbing_states()
    mu_expert = np.zeros(2)
    mus = deterministic_mus(mdp)
    assert float(mus.min(axis=1).max()) == pytest.approx(0.0, abs=1e-12)
    if method == "clarabel":
        pytest.importorskip("clarabel")
    result = lpal(mdp, mu_expert, method=method)  # type: ignore[arg-type]
    assert result.margin == pytest.approx(0.5, abs=1e-9)
    np.testing.assert_allclose(result.policy.probabilities[0], [0.5, 0.5], atol=1e-9)
    assert result.margin == pytest.approx(dense_lpal_value(mdp, mu_expert), abs=1e-9)
    assert result.margin == pytest.approx(game_value_over_mixtures(mus, mu_expert), abs=1e-9)


@pytest.mark.parametrize("method", ["highs-ipm", "highs-ds", "highs", "clarabel"])
def test_lpal_mu_matches_the_engine_and_methods_agree(grid16, method: str) -> None:  # type: ignore[no-untyped-def]
    mdp, true_weights, _, mu_expert = grid16
    if method == "clarabel":
        pytest.importorskip("clarabel")
    result = lpal(mdp, mu_expert, method=method)  # type: ignore[arg-type]
    assert result.method == method
    exact = result.exact_feature_expectations(mdp)
    np.testing.assert_allclose(exact, result.feature_expectations, atol=1e-6)
    # An optimal expert on a macrocell partition: v* = 0 and LPAL matches mu_E exactly.
    assert result.margin == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(exact, mu_expert, atol=1e-6)
    assert true_weights @ exact >= true_weights @ mu_expert - 1e-6


def test_lpal_without_crossover_is_an_interior_optimum(grid16) -> None:  # type: ignore[no-untyped-def]
    mdp = grid16[0]
    # The random policy's mu_E: many occupancies share its macrocell masses (a large optimal
    # face, B = 0 since the features partition the grid).
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    mu_expert = ap.feature_expectations(mdp, uniform)
    vertex = lpal(mdp, mu_expert)
    interior = lpal(mdp, mu_expert, crossover=False)
    assert interior.margin == pytest.approx(vertex.margin, abs=1e-6)
    np.testing.assert_allclose(
        interior.exact_feature_expectations(mdp), interior.feature_expectations, atol=1e-6
    )
    # The vertex has at most S + k basic variables; the interior point has many more.
    assert (vertex.occupancy > 1e-9).sum() <= mdp.n_states + mdp.n_features + 1
    assert (interior.occupancy > 1e-9).sum() > (vertex.occupancy > 1e-9).sum()


def test_lpal_beats_a_bad_expert() -> None:
    mdp = subset_world()
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    mu_expert = ap.feature_expectations(mdp, uniform)
    result = lpal(mdp, mu_expert)
    assert result.margin > 1.0  # v* > 0: more of every feature than the random expert
    assert (result.exact_feature_expectations(mdp) - mu_expert).min() >= result.margin - 1e-6


def test_lpal_errors(tiny, grid16) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    with pytest.raises(ValueError, match="mu_expert has 2 features but the MDP has 3"):
        lpal(mdp, [0.1, 0.2])
    with pytest.raises(ValueError, match="method must be"):
        lpal(mdp, mu_expert, method="simplex")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tol must lie"):
        lpal(mdp, mu_expert, tol=0.0)
    with pytest.raises(ValueError, match="time_limit"):
        lpal(mdp, mu_expert, time_limit=-1.0)
    with pytest.raises(ValueError, match="TabularMDP"):
        lpal("mdp", mu_expert)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="NaN"):
        lpal(mdp, [np.nan, 0.0, 0.0])
    with pytest.raises(RuntimeError, match=r"did not solve .* status 1"):
        lpal(grid16[0], grid16[3], time_limit=1e-9)


# ---------------------------------------------------------------------------- LPAL: Clarabel


def check_clarabel(mdp: ap.TabularMDP, mu_expert: np.ndarray) -> None:
    """Clarabel's full LP against HiGHS's (dual simplex).

    The same B, a feasible occupancy, and a stationary policy whose exact mu (dense solve) has
    min gap B.
    """
    pytest.importorskip("clarabel")
    full = lpal(mdp, mu_expert, method="highs-ds")
    result = lpal(mdp, mu_expert, method="clarabel")
    assert result.method == "clarabel" and result.status == 0
    assert result.margin == pytest.approx(full.margin, abs=1e-7)
    assert result.flow_residual <= 1e-8
    assert result.occupancy.sum() == pytest.approx(1.0 / (1.0 - mdp.gamma), abs=1e-7)
    exact = dense_policy_mu(mdp, result.policy.probabilities)
    np.testing.assert_allclose(exact, result.feature_expectations, atol=1e-7)
    assert float((exact - mu_expert).min()) == pytest.approx(full.margin, abs=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_clarabel_equals_the_full_lp_on_random_mdps(seed: int) -> None:
    mdp = ap.random_mdp(30, 3, 5, branching=3, gamma=0.9, seed=seed)
    check_clarabel(mdp, expert_mu(mdp, seed, noise=0.3))


@pytest.mark.parametrize("seed", range(3))
def test_clarabel_with_state_action_features(seed: int) -> None:
    mdp = state_action_world(seed)
    assert mdp.state_action_features
    check_clarabel(mdp, expert_mu(mdp, seed, noise=0.2))


def test_clarabel_on_a_gridworld_matches_highs(grid16) -> None:  # type: ignore[no-untyped-def]
    mdp, _, _, mu_expert = grid16
    check_clarabel(mdp, mu_expert)
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    check_clarabel(mdp, ap.feature_expectations(mdp, uniform) + 0.1)  # v* < 0


def test_clarabel_missing_extra_and_auto_fallback(grid16, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    from apprenticeship._extras import MissingExtraError
    from apprenticeship.algorithms import linear_program

    mdp, mu_expert = grid16[0], grid16[3]
    monkeypatch.setattr(linear_program, "CLARABEL_MIN_PAIRS", 100)
    if linear_program.extra_available("clarabel"):
        assert lpal(mdp, mu_expert).method == "clarabel"  # above the threshold
    monkeypatch.setitem(sys.modules, "clarabel", None)  # as if not installed
    with pytest.raises(MissingExtraError, match=r"pip install 'apprenticeship\[lp\]'"):
        lpal(mdp, mu_expert, method="clarabel")
    assert lpal(mdp, mu_expert).method == "highs-ipm"  # without the extra, the old rule
    monkeypatch.setattr(linear_program, "FULL_LP_MAX_PAIRS", 100)
    assert lpal(mdp, mu_expert, gap_tol=1e-2).method == "column_generation"


def test_clarabel_failure_raises(grid16) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("clarabel")
    with pytest.raises(RuntimeError, match="Clarabel did not solve the LPAL program"):
        lpal(grid16[0], grid16[3], method="clarabel", time_limit=1e-9)


# ---------------------------------------------------------------------------- LPAL: columns


def state_action_world(seed: int) -> ap.TabularMDP:
    """A random MDP with features phi(s, a) in [0, 1] (shape (S, A, k))."""
    base = ap.random_mdp(6, 3, 1, branching=2, gamma=0.85, seed=seed)
    features = np.random.default_rng(seed).random((6, 3, 4)) / 2.0  # norms <= 1
    return ap.TabularMDP(base.transitions, features=features, initial=base.initial, gamma=0.85)


def expert_mu(mdp: ap.TabularMDP, seed: int, noise: float) -> np.ndarray:
    """Mu of a random stochastic policy, shifted by Gaussian noise (``v*`` of either sign)."""
    rng = np.random.default_rng(seed)
    probabilities = rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)
    mu = ap.feature_expectations(mdp, ap.TabularPolicy(probabilities))
    return mu + rng.normal(0.0, noise, size=mu.shape)


def check_column_generation(mdp: ap.TabularMDP, mu_expert: np.ndarray, gap_tol: float) -> None:
    """Column generation against the full LP.

    Same B, a certified bound, a stationary policy whose exact mu is the mixture's.
    """
    full = lpal(mdp, mu_expert, method="highs-ds")
    columns = lpal(mdp, mu_expert, method="column_generation", gap_tol=gap_tol)
    assert columns.method == "column_generation" and columns.status == 0
    assert columns.upper_bound is not None
    # margin <= v* <= upper_bound, and the two bounds are within gap_tol.
    assert columns.margin <= full.margin + 1e-9
    assert full.margin <= columns.upper_bound + 1e-9
    assert columns.optimality_gap <= gap_tol
    # The returned policy is stationary and its exact mu (dense solve) is the mixture's.
    assert isinstance(columns.policy, ap.TabularPolicy)
    exact = dense_policy_mu(mdp, columns.policy.probabilities)
    np.testing.assert_allclose(exact, columns.feature_expectations, atol=1e-10)
    assert float((exact - mu_expert).min()) == pytest.approx(columns.margin, abs=1e-10)
    assert columns.flow_residual <= 1e-10
    assert columns.occupancy.sum() == pytest.approx(1.0 / (1.0 - mdp.gamma), abs=1e-9)


def dense_policy_mu(mdp: ap.TabularMDP, probabilities: np.ndarray) -> np.ndarray:
    """A policy's exact ``mu`` by a dense solve, for state or state-action features."""
    if mdp.state_action_features:
        return dense_state_action_mu(mdp, probabilities)
    return brute_force_feature_expectations(mdp, probabilities)


def dense_state_action_mu(mdp: ap.TabularMDP, probabilities: np.ndarray) -> np.ndarray:
    """Mu = sum_{s,a} d(s) pi(a|s) phi(s, a) with d from a dense solve."""
    P_pi = np.einsum("sa,ast->st", probabilities, dense_transitions(mdp))
    occupancy = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi.T, mdp.initial)
    phi = dense_features(mdp).reshape(mdp.n_states, mdp.n_actions, -1)
    return np.einsum("s,sa,sak->k", occupancy, probabilities, phi)


@pytest.mark.parametrize("seed", range(4))
def test_column_generation_equals_the_full_lp_on_random_mdps(seed: int) -> None:
    mdp = ap.random_mdp(30, 3, 5, branching=3, gamma=0.9, seed=seed)
    check_column_generation(mdp, expert_mu(mdp, seed, noise=0.3), gap_tol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_column_generation_with_state_action_features(seed: int) -> None:
    mdp = state_action_world(seed)
    assert mdp.state_action_features
    check_column_generation(mdp, expert_mu(mdp, seed, noise=0.2), gap_tol=1e-9)


def test_column_generation_on_a_gridworld_matches_an_optimal_expert(grid16) -> None:  # type: ignore[no-untyped-def]
    mdp, _, _, mu_expert = grid16
    check_column_generation(mdp, mu_expert, gap_tol=1e-8)
    result = lpal(mdp, mu_expert, method="column_generation", gap_tol=1e-8)
    assert result.margin == pytest.approx(0.0, abs=1e-8)  # v* = 0: the expert is matched


@pytest.mark.parametrize("seed", range(3))
def test_column_generation_bounds_bracket_the_game_value(seed: int) -> None:
    """With a loose gap_tol: margin <= v* <= upper_bound, v* from all deterministic policies."""
    mdp = ap.random_mdp(4, 3, 3, branching=2, gamma=0.85, seed=seed)
    mu_expert = expert_mu(mdp, seed, noise=0.05)
    v_star = game_value_over_mixtures(deterministic_mus(mdp), mu_expert)
    result = lpal(mdp, mu_expert, method="column_generation", gap_tol=0.05)
    assert result.upper_bound is not None
    assert result.margin - 1e-12 <= v_star <= result.upper_bound + 1e-12
    assert result.optimality_gap <= 0.05
    exact = brute_force_feature_expectations(mdp, result.policy.probabilities)
    assert float((exact - mu_expert).min()) == pytest.approx(result.margin, abs=1e-10)


def test_column_generation_finds_a_stochastic_optimum() -> None:
    """The two-absorbing-states example: no deterministic policy reaches B = 0.5, a mixture does.

    The mixture of two does, and its stationary policy is 50/50 in the start state.
    """
    mdp = two_absorbing_states()
    result = lpal(mdp, np.zeros(2), method="column_generation", gap_tol=1e-10)
    assert result.margin == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(result.policy.probabilities[0], [0.5, 0.5], atol=1e-12)


def test_auto_method_picks_by_size(grid16, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    from apprenticeship.algorithms import linear_program

    mdp, mu_expert = grid16[0], grid16[3]
    assert mdp.n_states * mdp.n_actions <= linear_program.FULL_LP_MAX_PAIRS
    assert lpal(mdp, mu_expert).method == "highs-ipm"
    monkeypatch.setattr(linear_program, "FULL_LP_MAX_PAIRS", 100)
    result = lpal(mdp, mu_expert)
    assert result.method == "column_generation" and result.status == 0
    assert result.optimality_gap <= linear_program.DEFAULT_RELATIVE_GAP / (1.0 - mdp.gamma)


def test_column_generation_limits_and_errors(tiny) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    first = lpal(mdp, mu_expert + 0.3, method="column_generation", max_columns=1, gap_tol=1e-12)
    assert first.status == 1 and "max_columns=1" in first.message
    assert first.solver_iterations == 1 and first.optimality_gap > 0.0
    # One column: the margin is that deterministic policy's min gap, and still a lower bound.
    assert first.margin <= lpal(mdp, mu_expert + 0.3).margin + 1e-9
    with pytest.raises(ValueError, match="gap_tol must be a positive"):
        lpal(mdp, mu_expert, method="column_generation", gap_tol=0.0)
    with pytest.raises(ValueError, match="max_columns must be an integer"):
        lpal(mdp, mu_expert, method="column_generation", max_columns=0)
    with pytest.raises(ValueError, match="column_generation"):
        lpal(mdp, mu_expert, method="pdlp")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- MWAL: bound


def test_regret_and_iterations() -> None:
    # eps_T = 4 (sqrt(2 ln k / T) + ln k / T) / (1 - gamma), by hand for k = 4, T = 100.
    by_hand = 4 * (math.sqrt(2 * math.log(4) / 100) + math.log(4) / 100) / 0.1
    assert mwal_regret(4, 0.9, 100) == pytest.approx(by_hand, rel=1e-12)
    for k, gamma, eps in [(2, 0.9, 5.0), (16, 0.99, 50.0), (64, 0.95, 1.0), (3, 0.5, 0.3)]:
        T = mwal_iterations(k, gamma, eps)
        assert mwal_regret(k, gamma, T) <= eps
        assert T == 1 or mwal_regret(k, gamma, T - 1) > eps
        # The paper's sufficient count 9 ln k / (2 (eps' (1 - gamma))^2), eps' = eps / 3.
        paper = 9 * math.log(k) / (2 * (eps / 3 * (1 - gamma)) ** 2)
        assert paper >= T
    assert mwal_iterations(1, 0.9, 0.1) == 1 and mwal_regret(1, 0.9, 5) == 0.0
    with pytest.raises(ValueError, match="eps must be a positive"):
        mwal_iterations(3, 0.9, 0.0)
    with pytest.raises(ValueError, match="gamma"):
        mwal_regret(3, 1.0, 10)


@pytest.mark.parametrize("n_iterations", [5, 40, 200])
def test_mwal_bound_holds_against_the_lpal_value(tiny, n_iterations: int) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    v_star = lpal(mdp, mu_expert).margin
    inner = ap.TabularInnerLoop(mdp, planner="policy_iteration")
    result = mwal(mu_expert, inner, n_iterations=n_iterations, seed=0)
    guarantee = mwal_guarantee(result)
    assert isinstance(guarantee, MWALGuarantee)
    assert guarantee.n_iterations == n_iterations and guarantee.n_features == 3
    assert guarantee.regret == pytest.approx(mwal_regret(3, mdp.gamma, n_iterations))
    mixture_mu = ap.feature_expectations(mdp, result.mixture_policy())
    gap = float((mixture_mu - mu_expert).min())
    assert gap == pytest.approx(guarantee.worst_case_gap, abs=1e-9)
    # The theorem: for every simplex w, w . (mu_mix - mu_E) >= v* - eps_T - eps_P.
    assert gap >= v_star - guarantee.regret - (guarantee.planning_error or 0.0) - 1e-9
    assert guarantee.holds_for(v_star)
    # And the mixture is a policy, so it cannot beat the game value.
    assert gap <= v_star + 1e-7
    low, high = guarantee.game_value_bounds
    assert low - 1e-7 <= v_star <= high + 1e-9
    weights = np.random.default_rng(0).dirichlet(np.ones(3), size=500)
    assert (weights @ (mixture_mu - mu_expert)).min() >= v_star - guarantee.slack - 1e-9


# ---------------------------------------------------------------------------- MWAL: mechanics


def test_mwal_weights_stay_on_the_simplex_and_follow_the_update(tiny) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    T = 60
    result = mwal(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=T, seed=0)
    assert result.algorithm == "mwal" and result.iterations == T
    assert result.stop_reason == "completed" and result.gamma == mdp.gamma
    assert result.history[0].weights is None
    # Replay the update in plain multiplicative form: W <- W * beta^X.
    beta = 1.0 / (1.0 + math.sqrt(2.0 * math.log(3) / T))
    W = np.ones(3)
    for record in result.history[1:]:
        w = record.weights
        assert w is not None and w.min() >= 0.0 and w.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(w, W / W.sum(), rtol=1e-10)
        X = ((1.0 - mdp.gamma) * (record.feature_expectations - mu_expert) + 2.0) / 4.0
        assert X.min() >= 0.0 and X.max() <= 1.0
        W = W * beta**X
    # Uniform mixture over pi_1 .. pi_T, none on pi_0; margins are max_j (mu_E - mean mu)_j.
    np.testing.assert_allclose(result.mixture_weights, np.r_[0.0, np.full(T, 1.0 / T)])
    mus = result.feature_expectations
    for t in (0, 1, 7, T):
        mean = mus[0] if t == 0 else mus[1 : t + 1].mean(axis=0)
        assert result.margins[t] == pytest.approx(float((mu_expert - mean).max()), abs=1e-12)
    np.testing.assert_allclose(
        ap.feature_expectations(mdp, result.mixture_policy()),
        result.mixture_feature_expectations,
        atol=1e-9,
    )


def test_mwal_round_trip_callback_checkpoint_and_resume(tmp_path: Path, tiny) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    records: list[ap.IterationRecord] = []
    checkpoints: list[ap.ApprenticeshipResult] = []
    whole = mwal(
        mu_expert,
        ap.TabularInnerLoop(mdp, warm_start=False),
        n_iterations=30,
        seed=0,
        callback=records.append,
        checkpoint=checkpoints.append,
    )
    assert len(records) == 31 and len(checkpoints) == 30
    assert checkpoints[0].stop_reason == "in progress" and checkpoints[-1] == whole
    loaded = ap.ApprenticeshipResult.load(whole.save(tmp_path / "mwal"))
    assert loaded == whole and loaded.algorithm == "mwal"
    assert mwal_guarantee(loaded).worst_case_gap == mwal_guarantee(whole).worst_case_gap
    part = checkpoints[11]  # 12 iterations
    assert part.iterations == 12
    np.testing.assert_allclose(part.mixture_weights, np.r_[0.0, np.full(12, 1 / 12)])
    resumed = mwal(
        mu_expert,
        ap.TabularInnerLoop(mdp, warm_start=False),
        n_iterations=30,
        seed=0,
        resume=ap.ApprenticeshipResult.load(part.save(tmp_path / "part")),
    )
    assert resumed.iterations == 30
    np.testing.assert_allclose(resumed.margins, whole.margins, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(resumed.weights, whole.weights, rtol=1e-10)
    with pytest.raises(ValueError, match="same mu_expert"):
        mwal(mu_expert + 0.1, ap.TabularInnerLoop(mdp), n_iterations=30, resume=part)
    with pytest.raises(ValueError, match="more than T"):
        mwal(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=5, resume=part)


def test_mwal_with_a_replay_inner_loop() -> None:
    """The outer loop sees vectors only: a replay of responses works like a planner."""
    inner = ap.ReplayInnerLoop([0.5, 0.5], [[2.0, 1.0], [1.0, 2.0]] * 20)
    result = mwal([1.0, 1.0], inner, n_iterations=40, gamma=0.5)
    assert result.policies == tuple(range(41))
    np.testing.assert_allclose(result.mixture_feature_expectations, [1.5, 1.5])
    assert result.margins[-1] == pytest.approx(-0.5) and result.converged
    assert mwal_guarantee(result).planning_error is None
    assert len(inner.requested_weights) == 40
    assert all(w.sum() == pytest.approx(1.0) for w in inner.requested_weights)


# ---------------------------------------------------------------------------- MWAL: learning


@pytest.mark.slow
def test_mwal_and_lpal_recover_an_optimal_expert(grid16) -> None:  # type: ignore[no-untyped-def]
    mdp, true_weights, expert, mu_expert = grid16
    result = mwal(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=400, seed=0)
    mixture = result.mixture_policy()
    expert_value = ap.expected_return(mdp, expert, true_weights)
    mwal_value = ap.expected_return(mdp, mixture, true_weights)
    guarantee = mwal_guarantee(result)
    # v* = 0 here (an optimal expert on a partition); the theorem allows eps_T, far more than
    # the shortfall measured.
    assert mwal_value >= expert_value - guarantee.slack
    assert mwal_value >= expert_value - 0.02 * abs(expert_value)
    assert result.margins[-1] < 0.1 * result.margins[0]
    assert mwal_value <= expert_value + 1e-6  # the expert is optimal
    lp = lpal(mdp, mu_expert)
    assert true_weights @ lp.exact_feature_expectations(mdp) >= expert_value - 1e-6


def test_mwal_beats_a_bad_expert_when_signs_are_right() -> None:
    mdp = subset_world()
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    mu_expert = ap.feature_expectations(mdp, uniform)
    result = mwal(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=300, seed=0)
    mixture_mu = ap.feature_expectations(mdp, result.mixture_policy())
    v_star = lpal(mdp, mu_expert).margin
    guarantee = mwal_guarantee(result)
    assert guarantee.worst_case_gap > 0.8 * v_star > 0  # ahead on every feature at once
    for true_weights in ([0.5, 0.3, 0.2], [1.0, 0.0, 0.0], [0.0, 0.1, 0.9]):
        w = np.array(true_weights)
        assert w @ mixture_mu > w @ mu_expert + 0.8 * v_star


@pytest.mark.slow
def test_folding_handles_a_negative_true_weight() -> None:
    mdp = subset_world()
    true_weights = np.array([0.6, -0.3, 0.1])  # feature 1 is to be avoided
    expert = ap.policy_iteration(mdp, true_weights).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    expert_value = float(true_weights @ mu_expert)
    runs = {}
    for fold in (None, "complement", "negate"):
        inner = RecordingInnerLoop(ap.TabularInnerLoop(mdp))
        result = mwal(mu_expert, inner, n_iterations=300, fold=fold, seed=0)  # type: ignore[arg-type]
        runs[fold] = (result, inner)
    folded, inner = runs["complement"]
    k = mdp.n_features
    assert folded.mu_expert.shape == (2 * k,)
    np.testing.assert_allclose(folded.mu_expert, np.r_[mu_expert, 10.0 - mu_expert])
    # The inner loop got the real weights w_+ - w_- (its MDP untouched), with ||.||_1 <= 1.
    for w, asked in zip(folded.weights, inner.requested, strict=True):
        assert w.shape == (2 * k,) and w.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(asked, w[:k] - w[k:], atol=1e-15)
        assert np.abs(asked).sum() <= 1.0 + 1e-12
    # Both folds play the same game (X depends on differences only).
    negated = runs["negate"][0]
    np.testing.assert_allclose(negated.margins, folded.margins, atol=1e-9)
    np.testing.assert_allclose(negated.mu_expert, np.r_[mu_expert, -mu_expert])
    # Folded, the margin is the l_inf distance, and the mixture approaches the expert.
    mixture_mu = ap.feature_expectations(mdp, folded.mixture_policy())
    assert folded.margins[-1] == pytest.approx(np.abs(mixture_mu - mu_expert).max(), abs=1e-9)
    assert folded.margins[-1] < 0.05
    assert float(true_weights @ mixture_mu) >= expert_value - 0.02
    # Unfolded, MWAL assumes more of feature 1 is good and loses value.
    unfolded_mu = runs[None][0].mixture_feature_expectations
    assert float(true_weights @ unfolded_mu) < expert_value - 0.2


# ---------------------------------------------------------------------------- MWAL: errors


def test_mwal_errors(tiny) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    inner = ap.TabularInnerLoop(mdp)
    with pytest.raises(ValueError, match="give n_iterations"):
        mwal(mu_expert, inner)
    with pytest.raises(ValueError, match="n_iterations must be"):
        mwal(mu_expert, inner, n_iterations=0)
    with pytest.raises(ValueError, match="eps must be a positive"):
        mwal(mu_expert, inner, eps=-1.0)
    with pytest.raises(ValueError, match="fold must be"):
        mwal(mu_expert, inner, n_iterations=3, fold="mirror")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mu_expert has 2 features"):
        mwal([0.1, 0.2], inner, n_iterations=3)
    with pytest.raises(ValueError, match=r"outside \[0, 1\] at feature 0"):
        mwal([100.0, 0.1, 0.1], inner, n_iterations=3)
    with pytest.raises(ValueError, match="MWAL needs the discount"):
        mwal([0.5, 0.5], ap.ReplayInnerLoop([0.2, 0.2], [[0.5, 0.5]]), n_iterations=1)
    replay = ap.ReplayInnerLoop([0.2, 0.2], [[30.0, 0.5]])  # (1 - gamma) mu = 3: not in [0, 1]
    with pytest.raises(ValueError, match="the response at iteration 1"):
        mwal([0.5, 0.5], replay, n_iterations=1, gamma=0.9)
    with pytest.raises(ValueError, match=r"ApprenticeshipResult of an ap\.mwal run"):
        mwal_guarantee(ap.projection(mu_expert, inner, eps=1.0, max_iterations=1))
    with pytest.raises(ValueError, match="same mu_expert with the same fold"):
        mwal(mu_expert, inner, n_iterations=3, resume=ap.projection(mu_expert, inner, eps=1.0))
    with pytest.raises(ValueError, match="planning_error"):
        MWALGuarantee(3, 2, 0.9, 1.0, -1.0, 0.0)


def test_mwal_default_iterations_follow_eps(tiny) -> None:  # type: ignore[no-untyped-def]
    mdp, mu_expert = tiny
    eps = 12.0
    result = mwal(mu_expert, ap.TabularInnerLoop(mdp), eps=eps, seed=0)
    assert result.iterations == mwal_iterations(3, mdp.gamma, eps)
    assert result.eps == eps and mwal_guarantee(result).regret <= eps
    folded = mwal(mu_expert, ap.TabularInnerLoop(mdp), eps=eps, fold="complement", seed=0)
    assert folded.iterations == mwal_iterations(6, mdp.gamma, eps)  # the game has 2k features


def test_lpal_with_state_action_features_matches_the_engine() -> None:
    """With phi(s, a) the LP's feature rows are the (s, a) features themselves."""
    base = ap.random_mdp(6, 3, 4, gamma=0.9, seed=2)
    features = np.random.default_rng(1).uniform(0.0, 0.5, size=(6, 3, 4))
    mdp = ap.TabularMDP(base.transitions, features, base.initial, base.gamma)
    expert = ap.policy_iteration(mdp, ap.FeatureWeights([0.5, 0.5, 0.0, 0.0])).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    result = lpal(mdp, mu_expert)
    np.testing.assert_allclose(
        result.feature_expectations, ap.feature_expectations(mdp, result.policy), atol=1e-7
    )
    assert result.margin >= -1e-8  # the expert itself is feasible with B = 0


@pytest.mark.slow  # loading MKL takes seconds
def test_column_generation_with_chained_pardiso_occupancies(
    grid16, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    # The columns' occupancy solves chain one PARDISO analysis (every gridworld policy has the
    # same pattern); the certified result is the same as with SuperLU's solves.
    pytest.importorskip("pypardiso")
    from apprenticeship import _linear

    mdp, _, _, mu_expert = grid16
    direct = lpal(mdp, mu_expert, method="column_generation", gap_tol=1e-8)
    monkeypatch.setattr(_linear, "PARDISO_CHAIN_MIN_STATES", 0)
    chained = lpal(mdp, mu_expert, method="column_generation", gap_tol=1e-8)
    assert chained.status == 0 and chained.solver_iterations == direct.solver_iterations
    assert chained.margin == pytest.approx(direct.margin, abs=1e-9)
    assert chained.upper_bound == pytest.approx(direct.upper_bound, abs=1e-9)
