"""Scores of a learned policy or reward against the true reward, as in the IRL literature.

* :func:`expected_value_difference` (EVD, Levine, Popovic & Koltun 2011):
  ``E_{s0 ~ D}[V*_{r*}(s0) - V^pi_{r*}(s0)]``, the value lost by following ``pi`` instead of an
  optimal policy, both valued under the true reward ``r*``. ``D`` is uniform over the states
  unless given (the reference definition uses the uniform distribution, not the MDP's ``D``).
* :func:`expected_value_difference_of_reward`: the EVD of the policy that is optimal for a
  *learned* reward (planned exactly here), which is how IRL methods are usually scored.
* :func:`misprediction_rate`: the probability mass a policy puts on actions that are not optimal
  under the true reward, averaged uniformly over the states.

Rewards here are *state* rewards: a bare array of length ``S`` is read as ``R(s)`` even when
``S`` equals the number of features ``k`` (the true reward of an objectworld is not linear in its
features). Wrap feature weights as ``ap.FeatureWeights(w)`` to pass ``R = Phi w`` instead.

``V*`` comes from Howard's policy iteration (exact: it stops when the greedy policy is stable,
and each policy is evaluated by a sparse direct solve up to 10^5 states), ``V^pi`` from
:func:`~apprenticeship.planning.policy_values`; a :class:`MixturePolicy` (one component drawn
per episode) is scored by the ``lambda``-weighted average over its components, which for both
metrics equals the score of the mixed policy.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import as_distribution, check_real
from apprenticeship.planning import PlanningResult, policy_iteration, policy_values
from apprenticeship.planning.tolerance import value_scale
from apprenticeship.tabular.mdp import FeatureWeights, RewardLike, StateRewards, TabularMDP
from apprenticeship.tabular.policies import MixturePolicy, Policy, TabularPolicy

#: Default relative tolerance of :func:`misprediction_rate`: an action is optimal when its
#: ``Q*`` is within this many units of ``max|R| / (1 - gamma)`` of the state's best ``Q*``.
OPTIMAL_ACTION_RELATIVE_TOLERANCE = 1e-8


def expected_value_difference(
    mdp: TabularMDP,
    true_reward: RewardLike,
    policy: Policy,
    *,
    initial: npt.ArrayLike | None = None,
) -> float:
    """The expected value difference ``E_{s0 ~ D}[V*_{r*}(s0) - V^pi_{r*}(s0)]``, at least 0.

    Both values are under ``true_reward``; ``V*`` is exact (policy iteration) and ``V^pi`` is
    exact policy evaluation. Differences below round-off (``1e-9 * max|R| / (1 - gamma)``) are
    reported as 0, so an optimal policy scores exactly 0.

    Args:
        mdp: the model.
        true_reward: the true state rewards ``r*``, shape ``(S,)`` (or ``ap.FeatureWeights``).
        policy: the policy to score: a :class:`TabularPolicy` (e.g. from behavioural cloning or
            planning) or a :class:`MixturePolicy`.
        initial: the start distribution over states, shape ``(S,)``; default uniform, as in the
            reference definition. Pass ``mdp.initial`` to use the MDP's own ``D``.

    Returns:
        The EVD, in units of the true reward's discounted return.

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.metrics import expected_value_difference
        >>> mdp = ap.gridworld(size=8, macrocell_size=4)
        >>> reward = mdp.features @ [1.0, 0.0, 0.0, 0.0]
        >>> optimal = ap.policy_iteration(mdp, ap.StateRewards(reward)).policy
        >>> expected_value_difference(mdp, reward, optimal)
        0.0
        >>> uniform = ap.TabularPolicy.uniform(64, 4)
        >>> bool(expected_value_difference(mdp, reward, uniform) > 0)
        True
    """
    rewards = _state_rewards(mdp, true_reward, "true_reward")
    _check_policy(mdp, policy)
    weights = _start_distribution(mdp, initial)
    optimal = _optimum(mdp, rewards)
    values = policy_values(mdp, policy, StateRewards(rewards))
    difference = float(weights @ (optimal.values - values))
    round_off = 1e-9 * value_scale(rewards, mdp.gamma)
    return 0.0 if abs(difference) < round_off else difference


def expected_value_difference_of_reward(
    mdp: TabularMDP,
    true_reward: RewardLike,
    learned_reward: RewardLike,
    *,
    initial: npt.ArrayLike | None = None,
) -> float:
    """The EVD of the policy that is optimal for ``learned_reward``, scored under ``true_reward``.

    The optimal policy for the learned reward is planned exactly (Howard's policy iteration). Where
    the learned reward makes several actions tie, the planner takes the lowest-index one (see
    :mod:`apprenticeship.planning`), so a reward with many ties (e.g. a constant one) is scored
    by that one tie-broken policy.

    Args:
        mdp: the model.
        true_reward: the true state rewards ``r*``, shape ``(S,)`` (or ``ap.FeatureWeights``).
        learned_reward: the learned state rewards, shape ``(S,)``; wrap learned feature weights
            as ``ap.FeatureWeights(w)``.
        initial: the start distribution, as for :func:`expected_value_difference`.

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.metrics import expected_value_difference_of_reward
        >>> mdp = ap.gridworld(size=8, macrocell_size=4)
        >>> reward = mdp.features @ [1.0, 0.0, 0.0, 0.0]
        >>> expected_value_difference_of_reward(mdp, reward, 2.0 * reward)
        0.0
        >>> bool(expected_value_difference_of_reward(mdp, reward, -reward) > 0)
        True
    """
    learned = _state_rewards(mdp, learned_reward, "learned_reward")
    policy = policy_iteration(mdp, StateRewards(learned)).policy
    return expected_value_difference(mdp, true_reward, policy, initial=initial)


def misprediction_rate(
    mdp: TabularMDP,
    true_reward: RewardLike,
    policy: Policy,
    *,
    tolerance: float | None = None,
) -> float:
    """The probability mass ``policy`` puts on non-optimal actions, averaged over the states.

    An action ``a`` is optimal in state ``s`` when ``Q*(s, a) >= max_b Q*(s, b) - tolerance``,
    with ``Q*(s, a) = r*(s) + gamma sum_s2 P(s2 | s, a) V*(s2)`` from the exact ``V*``. The rate
    is ``(1 / S) sum_s sum_{a not optimal in s} pi(a | s)``, in ``[0, 1]``: 0 for any policy that
    only takes optimal actions, 1 for one that never does.

    Args:
        mdp: the model.
        true_reward: the true state rewards ``r*``, shape ``(S,)`` (or ``ap.FeatureWeights``).
        policy: a :class:`TabularPolicy` or a :class:`MixturePolicy` (scored by the mixed action
            probabilities ``sum_i lambda_i pi_i(a | s)``).
        tolerance: the absolute tolerance on ``Q*``; default
            ``1e-8 * max|R| / (1 - gamma)``, far above the planner's round-off and far below
            any gap that matters.

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.metrics import misprediction_rate
        >>> mdp = ap.gridworld(size=8, macrocell_size=4)
        >>> reward = mdp.features @ [1.0, 0.0, 0.0, 0.0]
        >>> misprediction_rate(mdp, reward, ap.TabularPolicy.uniform(64, 4)) > 0
        True
    """
    rewards = _state_rewards(mdp, true_reward, "true_reward")
    _check_policy(mdp, policy)
    if tolerance is None:
        tolerance = OPTIMAL_ACTION_RELATIVE_TOLERANCE * value_scale(rewards, mdp.gamma)
    else:
        tolerance = check_real(tolerance, "tolerance", minimum=0)
    optimal = _optimum(mdp, rewards)
    n_states, n_actions = mdp.n_states, mdp.n_actions
    q_values = rewards[:, None] + mdp.gamma * (mdp.transitions @ optimal.values).reshape(
        n_states, n_actions
    )
    suboptimal = q_values < q_values.max(axis=1, keepdims=True) - float(tolerance)
    probabilities = _action_probabilities(policy)
    return float((probabilities * suboptimal).sum() / n_states)


# ---------------------------------------------------------------------- helpers
def _state_rewards(mdp: TabularMDP, reward: RewardLike, name: str) -> np.ndarray:
    """Resolve a reward, reading a bare array as state rewards ``(S,)``; reject NaN and shapes."""
    if isinstance(reward, (StateRewards, FeatureWeights)):
        return mdp.state_rewards(reward)
    array = np.asarray(reward)
    if array.ndim != 1 or array.shape[0] != mdp.n_states:
        hint = (
            "; wrap feature weights as ap.FeatureWeights(w)"
            if array.ndim == 1 and array.shape[0] == mdp.n_features
            else ""
        )
        raise ValueError(
            f"{name} must be state rewards of shape ({mdp.n_states},), got shape "
            f"{array.shape}{hint}"
        )
    try:
        return mdp.state_rewards(StateRewards(array))
    except ValueError as error:
        raise ValueError(f"{name}: {error}") from error


def _check_policy(mdp: TabularMDP, policy: object) -> None:
    """Raise unless ``policy`` is a tabular or mixture policy of this MDP's shape."""
    if not isinstance(policy, (TabularPolicy, MixturePolicy)):
        raise TypeError(
            f"policy must be an ap.TabularPolicy or ap.MixturePolicy, got "
            f"{type(policy).__name__}; wrap an (S, A) probability table as ap.TabularPolicy(table)"
        )
    mdp.check_policy(policy)


def _start_distribution(mdp: TabularMDP, initial: npt.ArrayLike | None) -> np.ndarray:
    if initial is None:
        return np.full(mdp.n_states, 1.0 / mdp.n_states)
    return as_distribution(initial, "initial", mdp.n_states)


def _optimum(mdp: TabularMDP, rewards: np.ndarray) -> PlanningResult:
    result = policy_iteration(mdp, StateRewards(rewards))
    if not result.converged:  # pragma: no cover - Howard's PI converges in few iterations
        raise RuntimeError("policy iteration did not converge; V* could not be computed")
    return result


def _action_probabilities(policy: Policy) -> np.ndarray:
    if isinstance(policy, MixturePolicy):
        return policy.expectation(lambda pi: pi.probabilities)
    return policy.probabilities
