"""Rewards of a tabular model: the accepted forms and the one resolver that reads them.

A reward reaches the planners and evaluation as ``(S,)`` state rewards ``R(s)``, ``(S, A)`` (or
flat ``(S * A,)``, state-major) state-action rewards ``R(s, a)``, or ``(k,)`` feature weights
``w`` meaning ``R = Phi w``. A bare array is read by its shape; where the shape fits more than
one form, the wrappers :class:`StateRewards`, :class:`StateActionRewards` and
:class:`FeatureWeights` say which it is.

:func:`resolve_reward` turns any of them into the compact form the planners compute with: an
``(S,)`` vector when the reward depends on the state only, else an ``(S, A)`` table.
:func:`reward_table`, :func:`policy_rewards` and :func:`explicit_reward` work on that compact
form. :class:`~apprenticeship.tabular.mdp.TabularMDP` exposes them as methods
(``mdp.resolve_reward``, ``mdp.reward_table``, ``mdp.state_rewards``, ``mdp.policy_rewards``).
This module needs only the features (:class:`~apprenticeship.tabular._features.TabularFeatures`),
not the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import as_float_vector, as_real_array, check_finite, frozen
from apprenticeship.tabular._features import TabularFeatures


@dataclass(frozen=True)
class StateRewards:
    """Explicitly a state reward vector ``R`` of length ``S`` (disambiguates when ``S == k``)."""

    values: npt.ArrayLike

    def __post_init__(self) -> None:
        _keep_copy(self, "values", "state rewards (ap.StateRewards)")


@dataclass(frozen=True)
class FeatureWeights:
    """Explicitly feature weights ``w`` of length ``k``, meaning ``R = Phi w``.

    With state features that is ``R(s) = phi(s) . w``; with state-action features
    ``R(s, a) = phi(s, a) . w``.
    """

    weights: npt.ArrayLike

    def __post_init__(self) -> None:
        _keep_copy(self, "weights", "feature weights w (ap.FeatureWeights)")


@dataclass(frozen=True)
class StateActionRewards:
    """Explicitly state-action rewards ``R(s, a)``: shape ``(S, A)``, or ``(S * A,)`` flat.

    The flat form is in state-major order (entry ``s * A + a``, like the rows of
    :attr:`TabularMDP.transitions`). Only the flat form needs the wrapper, when ``S * A``
    equals ``S`` or ``k``; a bare 2-D ``(S, A)`` array is never ambiguous.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> mdp = ap.random_mdp(3, 2, 6, seed=0)  # S * A == k == 6
        >>> mdp.reward_table(ap.StateActionRewards(np.arange(6.0)))
        array([[0., 1.],
               [2., 3.],
               [4., 5.]])
    """

    values: npt.ArrayLike

    def __post_init__(self) -> None:
        _keep_copy(self, "values", "state-action rewards (ap.StateActionRewards)")


def _keep_copy(wrapper: object, name: str, label: str) -> None:
    """Store a read-only float copy of the wrapped array.

    Editing the caller's array later must not change the reward, and the wrapper's array cannot
    be edited in place.
    """
    array = as_real_array(getattr(wrapper, name), label, copy=True)
    array.setflags(write=False)
    object.__setattr__(wrapper, name, array)


#: What planning and evaluation accept as a reward: ``(S,)`` state rewards, ``(S, A)`` or flat
#: ``(S * A,)`` state-action rewards, or ``(k,)`` feature weights (see
#: :meth:`TabularMDP.reward_table` for how a bare array is told apart).
RewardLike = npt.ArrayLike | StateRewards | FeatureWeights | StateActionRewards

_WRAPPERS = {
    "state rewards": "ap.StateRewards(r)",
    "state-action rewards": "ap.StateActionRewards(r)",
    "feature weights": "ap.FeatureWeights(w)",
}


def resolve_reward(reward: RewardLike, features: TabularFeatures) -> np.ndarray:
    """The single reward resolver: ``(S,)`` if ``R`` depends on the state only, else ``(S, A)``.

    The accepted forms and the ambiguity rule are documented at
    :meth:`apprenticeship.tabular.mdp.TabularMDP.reward_table`.

    Args:
        reward: state rewards, state-action rewards or feature weights, bare or wrapped.
        features: the model's features (they give ``S``, ``A``, ``k`` and ``Phi w``).

    Returns:
        The compact reward: ``(S,)`` for a reward of the state only, else ``(S, A)``.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.tabular.rewards import FeatureWeights, resolve_reward
        >>> from apprenticeship.tabular._features import TabularFeatures
        >>> phi = TabularFeatures(np.array([[1.0, 0.0], [0.5, 0.5]]), n_states=2, n_actions=3)
        >>> resolve_reward(FeatureWeights([1.0, 2.0]), phi)
        array([1. , 1.5])
    """
    # A read-only copy: never a view of the caller's array, never edited downstream.
    return frozen(_resolve(reward, features))


def _resolve(reward: RewardLike, features: TabularFeatures) -> np.ndarray:
    n_states, n_actions, n_features = features.n_states, features.n_actions, features.n_features
    if isinstance(reward, StateRewards):
        return as_float_vector(reward.values, "state rewards", n_states)
    if isinstance(reward, StateActionRewards):
        return state_action_rewards(reward.values, n_states, n_actions)
    if isinstance(reward, FeatureWeights):
        return features.weighted(as_float_vector(reward.weights, "feature weights w", n_features))
    array = as_real_array(reward, "reward (state rewards, state-action rewards or feature weights)")
    if array.ndim == 2:
        return state_action_rewards(array, n_states, n_actions)
    if array.ndim != 1:
        raise ValueError(
            f"reward must be 1-D (state rewards ({n_states},), feature weights "
            f"({n_features},) or flat state-action rewards ({n_states * n_actions},)) "
            f"or 2-D state-action rewards ({n_states}, {n_actions}); got shape {array.shape}"
        )
    array = as_float_vector(array, "reward")
    forms = _forms_of_length(array.shape[0], features)
    if forms == ["state rewards"]:
        return array
    if forms == ["state-action rewards"]:
        return state_action_rewards(array, n_states, n_actions)
    if array.shape[0] == n_features:  # weights, possibly with identity features
        return features.weighted(array)
    raise ValueError(
        f"reward must be state rewards of length {n_states} or feature weights of "
        f"length {n_features}, got length {array.shape[0]}; state-action rewards R(s, a) "
        f"have shape ({n_states}, {n_actions}) (or length {n_states * n_actions}, entry "
        "s * A + a)"
    )


def _forms_of_length(length: int, features: TabularFeatures) -> list[str]:
    """The reward forms a bare 1-D array of ``length`` fits; raise if it fits more than one."""
    n_states, n_actions, n_features = features.n_states, features.n_actions, features.n_features
    forms = []
    if length == n_states:
        forms.append("state rewards")
    if length == n_states * n_actions and n_actions > 1:
        forms.append("state-action rewards")
    if length == n_features and not features.is_identity:
        # With Phi = I, weights are exactly the state (or state-action) rewards.
        forms.append("feature weights")
    if len(forms) > 1:
        raise ValueError(
            f"reward has length {length}, which fits {' and '.join(forms)} of this MDP "
            f"(S = {n_states}, A = {n_actions}, k = {n_features}); wrap it as "
            f"{' or '.join(_WRAPPERS[form] for form in forms)} to say which"
        )
    return forms


def state_action_rewards(values: npt.ArrayLike, n_states: int, n_actions: int) -> np.ndarray:
    """Validate ``(S, A)`` or flat ``(S * A,)`` state-action rewards; ``(S,)`` if ``A == 1``.

    Example:
        >>> from apprenticeship.tabular.rewards import state_action_rewards
        >>> state_action_rewards([1.0, 2.0, 3.0, 4.0], n_states=2, n_actions=2)
        array([[1., 2.],
               [3., 4.]])
    """
    array = as_real_array(values, f"state-action rewards (a ({n_states}, {n_actions}) array)")
    if array.ndim == 1 and array.shape[0] == n_states * n_actions:
        array = array.reshape(n_states, n_actions)
    if array.shape != (n_states, n_actions):
        raise ValueError(
            f"state-action rewards must have shape ({n_states}, {n_actions}) (S, A), or "
            f"({n_states * n_actions},) flat with entry s * A + a; got shape {array.shape}"
        )
    check_finite(array, "state-action rewards")
    return array[:, 0] if n_actions == 1 else array


def reward_table(rewards: np.ndarray, n_actions: int) -> np.ndarray:
    """A compact reward (``(S,)`` or ``(S, A)``) as a new ``(S, A)`` float64 table."""
    if rewards.ndim == 2:
        return np.array(rewards, dtype=np.float64)
    return np.repeat(rewards[:, None], n_actions, axis=1)


def policy_rewards(
    rewards: np.ndarray, probabilities: np.ndarray, actions: np.ndarray | None = None
) -> np.ndarray:
    """``R_pi(s) = sum_a pi(a | s) R(s, a)`` of a compact reward, shape ``(S,)``.

    Args:
        rewards: the compact reward, ``(S,)`` (returned as it is) or ``(S, A)``.
        probabilities: ``pi(a | s)``, shape ``(S, A)``.
        actions: the policy's action per state when it is deterministic (then ``R_pi`` is a
            gather, exact), else ``None``.

    Returns:
        ``R_pi``, shape ``(S,)``.
    """
    if rewards.ndim == 1:
        return rewards
    if actions is not None:
        return np.asarray(rewards[np.arange(rewards.shape[0]), actions], dtype=np.float64)
    return np.einsum("sa,sa->s", probabilities, rewards)


def explicit_reward(rewards: np.ndarray) -> StateRewards | StateActionRewards:
    """Wrap a compact ``(S,)`` or ``(S, A)`` reward so that resolving it again is unambiguous.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.tabular.rewards import explicit_reward
        >>> explicit_reward(np.zeros(2))
        StateRewards(values=array([0., 0.]))
    """
    return StateRewards(rewards) if rewards.ndim == 1 else StateActionRewards(rewards)
