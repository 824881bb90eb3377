"""MaxEnt IRL never reports a run-away theta as converged.

An optimal deterministic expert puts mu_E on the boundary of the achievable set, where the dual has
no maximiser.
"""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
import apprenticeship.irl.maxent_objective as objective
from apprenticeship.irl.maxent import (
    DIVERGENCE_LOG_PROBABILITY,
    MaxEntDivergenceWarning,
    maxent_irl,
)
from apprenticeship.planning.soft import soft_policy_iteration

TRUE_WEIGHTS = [2.0, -1.0, 0.5, 0.0]


def optimal_expert_mu(seed: int = 0) -> tuple[ap.TabularMDP, np.ndarray]:
    mdp = ap.random_mdp(20, 3, 4, seed=seed)
    expert = ap.policy_iteration(mdp, TRUE_WEIGHTS).policy
    return mdp, ap.feature_expectations(mdp, expert)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_optimal_expert_with_l2_zero_is_reported_diverged(seed: int) -> None:
    mdp, mu_expert = optimal_expert_mu(seed)
    with pytest.warns(MaxEntDivergenceWarning, match="pass l2 > 0"):
        result = maxent_irl(mdp, mu_expert)
    assert result.diverged and not result.converged
    assert float(result.planning.log_probabilities.min()) < DIVERGENCE_LOG_PROBABILITY
    assert np.isfinite(result.weights).all() and np.isfinite(result.dual_objective)
    # Stopped at the first iterate past the threshold: theta did not run off to 1e24.
    assert float(np.linalg.norm(result.weights)) < 1e6
    assert "diverged=True" in repr(result)


def test_the_gridworld_optimal_expert_is_reported_diverged() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
    mu_expert = ap.feature_expectations(mdp, ap.policy_iteration(mdp, [0.7, 0.3, 0.0, 0.0]).policy)
    with pytest.warns(MaxEntDivergenceWarning):
        result = maxent_irl(mdp, mu_expert)
    assert result.diverged and not result.converged


def test_a_positive_l2_makes_the_maximiser_exist() -> None:
    mdp, mu_expert = optimal_expert_mu(0)
    l2 = 1e-3
    result = maxent_irl(mdp, mu_expert, l2=l2)
    assert result.converged and not result.diverged
    # Stationarity of the regularised causal dual: mu_E - mu(pi_theta) = l2 theta, hence
    # ||theta|| <= ||mu_E - mu|| / l2 <= sqrt(k) / ((1 - gamma) l2).
    np.testing.assert_allclose(result.feature_gap, l2 * result.weights, atol=1e-5)
    assert np.linalg.norm(result.weights) <= np.sqrt(4) / ((1 - mdp.gamma) * l2)


def test_a_soft_expert_converges_without_a_warning(recwarn: pytest.WarningsRecorder) -> None:
    mdp = ap.random_mdp(20, 3, 4, seed=0)
    mu_expert = ap.feature_expectations(mdp, soft_policy_iteration(mdp, TRUE_WEIGHTS).policy)
    result = maxent_irl(mdp, mu_expert)  # the docstring's example, default l2 = 0
    assert result.converged and not result.diverged
    np.testing.assert_allclose(result.weights, TRUE_WEIGHTS, atol=1e-4)  # recovered exactly
    assert not [w for w in recwarn if issubclass(w.category, MaxEntDivergenceWarning)]


def test_a_singular_soft_bellman_system_is_a_clear_value_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    mdp, mu_expert = optimal_expert_mu(0)

    def singular(*_: object, **__: object) -> None:
        raise RuntimeError("Factor is exactly singular")

    monkeypatch.setattr(objective.SoftPolicyIterationSolver, "plan", singular)
    with pytest.raises(ValueError, match=r"numerically singular.*causal=True, a smaller gamma"):
        maxent_irl(mdp, mu_expert, causal=False)


def test_a_diverged_result_cannot_claim_convergence() -> None:
    mdp, mu_expert = optimal_expert_mu(0)
    with pytest.warns(MaxEntDivergenceWarning):
        result = maxent_irl(mdp, mu_expert)
    fields = {name: getattr(result, name) for name in result.__dataclass_fields__}
    with pytest.raises(ValueError, match="diverged run cannot be converged"):
        type(result)(**{**fields, "converged": True})


def test_a_positive_l2_is_never_reported_diverged() -> None:
    # FrozenLake with absorbing holes and goal, four demonstrations of the optimal expert:
    # value scales of 1 / (1 - gamma) = 100 make the regularised maximiser's policy give
    # actions probabilities far below the divergence threshold, which (tested as for l2 = 0)
    # stopped the fit after 4 iterations as diverged although the maximiser exists.
    import gymnasium

    env = gymnasium.make("FrozenLake-v1")
    mdp = ap.from_gymnasium(env, terminal="absorbing", gamma=0.99)
    goal = np.asarray(env.unwrapped.desc).ravel() == b"G"  # type: ignore[attr-defined]
    expert = ap.policy_iteration(mdp, ap.StateRewards(goal * (1 - mdp.gamma))).policy
    demonstrations = ap.rollout(mdp, expert, 4, 917, np.random.default_rng([0, 4]))
    l2 = 0.1
    result = maxent_irl(mdp, demonstrations, l2=l2)
    assert result.converged and not result.diverged and result.iterations > 10
    assert float(result.planning.log_probabilities.min()) < DIVERGENCE_LOG_PROBABILITY
    # Stationarity of the regularised causal dual: mu_E - mu(pi_theta) = l2 theta.
    np.testing.assert_allclose(result.feature_gap, l2 * result.weights, atol=1e-4)
