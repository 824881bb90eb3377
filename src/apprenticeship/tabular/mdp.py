r"""The sparse tabular MDP without reward, ``MDP \ R = (S, A, P, gamma, D)``, plus features.

Transitions are stored once, as a single ``(S * A) x S`` CSR matrix whose row ``s * A + a`` is
``P(. | s, a)`` (state-major). That layout makes a Bellman backup one sparse mat-vec followed by a
``reshape(S, A)``, and the transition matrix of a policy a cheap row selection or product
(:func:`apprenticeship.tabular.transitions.average_over_actions`). Nothing anywhere builds an
``S x S`` dense array. The conversion and validation of the transitions live in
:mod:`apprenticeship.tabular.transitions`.

This module holds the model. Its features live in
:mod:`apprenticeship.tabular._features` (state features ``phi(s)`` or state-action features
``phi(s, a)``, see :attr:`TabularMDP.state_action_features`) and its rewards in
:mod:`apprenticeship.tabular.rewards`; the model's methods delegate to them.

**Rewards** enter through one resolver (:func:`apprenticeship.tabular.rewards.resolve_reward`,
the method :meth:`TabularMDP.resolve_reward`): :meth:`TabularMDP.reward_table` gives ``R(s, a)``
as an ``(S, A)`` table for any accepted reward (state rewards, state-action rewards or feature
weights, optionally wrapped in :class:`StateRewards`, :class:`StateActionRewards` or
:class:`FeatureWeights`), :meth:`TabularMDP.state_rewards` the ``(S,)`` vector of a reward that
does not depend on the action, and :meth:`TabularMDP.policy_rewards` ``R_pi(s) = sum_a pi(a|s)
R(s, a)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import (
    as_distribution,
    as_index_array,
    check_gamma,
    check_positive_int,
)
from apprenticeship.tabular import rewards as _rewards
from apprenticeship.tabular._features import Features, TabularFeatures, normalize_features
from apprenticeship.tabular.rewards import (
    FeatureWeights,
    RewardLike,
    StateActionRewards,
    StateRewards,
)
from apprenticeship.tabular.transitions import as_stacked_transitions, average_over_actions

if TYPE_CHECKING:
    from apprenticeship.tabular.policies import MixturePolicy, TabularPolicy

# The reward forms, Features and normalize_features are re-exported: they were defined here before.
__all__ = [
    "FeatureWeights",
    "Features",
    "RewardLike",
    "StateActionRewards",
    "StateRewards",
    "TabularMDP",
    "normalize_features",
]


class TabularMDP:
    """A finite MDP without reward, with features ``Phi`` and discount ``gamma``.

    Args:
        transitions: either a dense array of shape ``(A, S, S)`` with ``transitions[a, s, s2] =
            P(s2 | s, a)``; or a sequence of ``A`` scipy sparse ``(S, S)`` matrices, one per
            action; or one scipy sparse ``(S * A, S)`` matrix in state-major row order (row
            ``s * A + a``).
        features: ``Phi``, dense or scipy sparse, with every entry in ``[0, 1]`` and every row of
            Euclidean norm at most 1 (Abbeel & Ng's assumption, which makes
            ``||mu(pi) - mu_E||_2`` bound the loss for every ``||w||_2 <= 1``). Either state
            features ``phi(s)``, shape ``(S, k)``; or state-action features ``phi(s, a)``, as an
            ``(S * A, k)`` matrix in state-major row order (row ``s * A + a``, like the stacked
            transitions) or a dense ``(S, A, k)`` array. The number of rows decides: ``S`` rows
            are state features, ``S * A`` rows state-action features; with a single action the
            two coincide and the features count as state features. Use
            :func:`normalize_features` to bring arbitrary features into range.
        initial: the initial state distribution ``D``, shape ``(S,)``.
        gamma: the discount factor in ``[0, 1)``.

    Probability rows (of ``P`` and ``D``) must sum to 1 within ``1e-6``
    (:data:`apprenticeship._validation.PROBABILITY_ATOL`); they are then rescaled to sum to 1
    exactly. Validation costs O(nnz) time and memory.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> P = np.array([[[0.9, 0.1], [0.0, 1.0]], [[0.5, 0.5], [1.0, 0.0]]])
        >>> mdp = ap.TabularMDP(P, features=np.eye(2), initial=[1.0, 0.0], gamma=0.9)
        >>> mdp.n_states, mdp.n_actions, mdp.n_features, mdp.state_action_features
        (2, 2, 2, False)
        >>> by_action = ap.TabularMDP(P, features=np.eye(2)[None].repeat(2, 0),
        ...                           initial=[1.0, 0.0], gamma=0.9)  # phi(s, a) = e_a
        >>> by_action.state_action_features, by_action.features.shape
        (True, (4, 2))
    """

    def __init__(
        self,
        transitions: npt.ArrayLike | Sequence[Any] | sp.spmatrix | sp.sparray,
        features: npt.ArrayLike | sp.spmatrix | sp.sparray,
        initial: npt.ArrayLike,
        gamma: float,
    ) -> None:
        self._transitions, self._n_actions = as_stacked_transitions(transitions)
        n_states = self._transitions.shape[1]
        self._feature_table = TabularFeatures(features, n_states, self._n_actions)
        self._initial = as_distribution(initial, "initial distribution D", n_states)
        self._initial.setflags(write=False)
        self._gamma = check_gamma(gamma)

    @property
    def n_states(self) -> int:
        """The number of states ``S``."""
        return int(self._transitions.shape[1])

    @property
    def n_actions(self) -> int:
        """The number of actions ``A``."""
        return self._n_actions

    @property
    def n_features(self) -> int:
        """The number of features ``k``."""
        return self._feature_table.n_features

    @property
    def gamma(self) -> float:
        """The discount ``gamma``."""
        return self._gamma

    @property
    def initial(self) -> np.ndarray:
        """The initial state distribution ``D`` (read-only)."""
        return self._initial

    @property
    def features(self) -> Features:
        """``Phi``: a dense array or a CSR matrix, as given (a dense ``(S, A, k)`` is flattened).

        Shape ``(S, k)`` for state features; ``(S * A, k)`` with row ``s * A + a`` holding
        ``phi(s, a)`` for state-action features (see :attr:`state_action_features`).
        """
        return self._feature_table.matrix

    @property
    def feature_table(self) -> TabularFeatures:
        """The validated features (:class:`~apprenticeship.tabular._features.TabularFeatures`)."""
        return self._feature_table

    @property
    def state_action_features(self) -> bool:
        """Whether the features are ``phi(s, a)`` (rows ``s * A + a``) rather than ``phi(s)``."""
        return self._feature_table.state_action

    @property
    def transitions(self) -> sp.csr_matrix:
        """The stacked ``(S * A) x S`` CSR transition matrix, row ``s * A + a``."""
        return self._transitions

    def transition_matrix(self, action: int) -> sp.csr_matrix:
        """``P(. | ., action)`` as an ``S x S`` CSR matrix."""
        index = check_positive_int(action, "action", minimum=0)
        if index >= self.n_actions:
            raise ValueError(f"action must be in [0, {self.n_actions}), got {action}")
        return self._transitions[index :: self.n_actions]

    def policy_transition_matrix(self, policy: TabularPolicy) -> sp.csr_matrix:
        """``P_pi(s, s2) = sum_a pi(a | s) P(s2 | s, a)`` as an ``S x S`` CSR matrix (O(nnz))."""
        self.check_policy(policy)
        actions = policy.deterministic_actions
        if actions is not None:
            return self.transitions_for_actions(actions)
        return average_over_actions(self._transitions, policy.probabilities)

    def transitions_for_actions(self, actions: npt.ArrayLike) -> sp.csr_matrix:
        """``P(. | s, actions[s])`` for a deterministic action per state, as an ``S x S`` CSR."""
        chosen = as_index_array(actions, "actions", self.n_actions)
        if chosen.shape != (self.n_states,):
            raise ValueError(f"actions must have shape ({self.n_states},), got {chosen.shape}")
        rows = np.arange(self.n_states, dtype=np.int64) * self.n_actions + chosen
        return self._transitions[rows]

    def check_policy(self, policy: TabularPolicy | MixturePolicy) -> None:
        """Raise unless ``policy`` is a tabular policy of this MDP's ``(S, A)`` shape.

        A TypeError for another type, a ValueError for another shape.
        """
        from apprenticeship.tabular.policies import MixturePolicy, TabularPolicy

        if not isinstance(policy, (TabularPolicy, MixturePolicy)):
            raise TypeError(
                f"policy must be an ap.TabularPolicy or ap.MixturePolicy, got "
                f"{type(policy).__name__}; wrap probabilities as ap.TabularPolicy(table)"
            )
        shape = (policy.n_states, policy.n_actions)
        if shape != (self.n_states, self.n_actions):
            raise ValueError(
                f"policy has shape {shape} but the MDP has {self.n_states} states and "
                f"{self.n_actions} actions; build the policy for this MDP"
            )

    # ------------------------------------------------------------------ rewards and features
    def reward_table(self, reward: RewardLike) -> np.ndarray:
        """The reward ``R(s, a)`` of any accepted reward, as a new ``(S, A)`` array.

        Every reward is resolved by the one resolver behind this method (the planners,
        evaluation and the inner loops use it too, keeping a reward of the state only as an
        ``(S,)`` vector internally). Accepted forms:

        * feature weights ``w``, shape ``(k,)``: ``R(s, a) = phi(s, a) . w`` with state-action
          features, ``R(s, a) = phi(s) . w`` with state features;
        * state rewards, shape ``(S,)``: ``R(s, a) = R(s)`` for every action;
        * state-action rewards, shape ``(S, A)``, or flat ``(S * A,)`` in state-major order
          (entry ``s * A + a``).

        A bare 1-D array is read by its length. When that length fits more than one form
        (``S == k``, ``S * A == k``; ``S * A == S`` only with one action, where both mean the
        same) it is ambiguous, unless ``Phi`` is the identity (then weights and rewards
        coincide): wrap it in :class:`StateRewards`, :class:`StateActionRewards` or
        :class:`FeatureWeights` to say which it is.

        Args:
            reward: the reward in any of the forms above, bare or wrapped.

        Returns:
            ``R``, shape ``(S, A)``, float64.

        Example:
            >>> import numpy as np
            >>> import apprenticeship as ap
            >>> P = np.full((2, 2, 2), 0.5)
            >>> mdp = ap.TabularMDP(P, np.eye(2), [1.0, 0.0], 0.9)
            >>> mdp.reward_table([1.0, 0.0])  # state rewards: the same for every action
            array([[1., 1.],
                   [0., 0.]])
            >>> by_action = ap.TabularMDP(P, np.eye(2)[None].repeat(2, 0), [1.0, 0.0], 0.9)
            >>> by_action.reward_table(ap.FeatureWeights([1.0, 0.0]))  # phi(s, a) = e_a
            array([[1., 0.],
                   [1., 0.]])
        """
        return _rewards.reward_table(self.resolve_reward(reward), self.n_actions)

    def state_rewards(self, reward: RewardLike) -> np.ndarray:
        """Resolve a reward that depends on the state only to the vector ``R``, shape ``(S,)``.

        Accepts the forms of :meth:`reward_table` (including its ambiguity rule: wrap a bare
        array in :class:`StateRewards` or :class:`FeatureWeights` when ``S == k`` and ``Phi``
        is not the identity), but raises if the reward depends on the action, as state-action
        rewards and weights on state-action features do: use :meth:`reward_table` for those.

        Args:
            reward: state rewards ``(S,)`` or feature weights ``(k,)``, bare or wrapped.

        Returns:
            ``R``, shape ``(S,)``.

        Example:
            >>> import numpy as np
            >>> import apprenticeship as ap
            >>> mdp = ap.TabularMDP(np.full((2, 2, 2), 0.5), [[1.0, 0.0], [0.5, 0.5]],
            ...                     [1.0, 0.0], 0.9)
            >>> mdp.state_rewards(ap.FeatureWeights([1.0, 2.0]))
            array([1. , 1.5])
        """
        rewards = self.resolve_reward(reward)
        if rewards.ndim == 2:
            raise ValueError(
                "this reward depends on the action (state-action rewards, or weights on "
                "state-action features phi(s, a)); use mdp.reward_table(reward) for R(s, a) "
                "or mdp.policy_rewards(policy, reward) for R_pi(s)"
            )
        return rewards

    def policy_rewards(self, policy: TabularPolicy, reward: RewardLike) -> np.ndarray:
        """``R_pi(s) = sum_a pi(a | s) R(s, a)``, shape ``(S,)``: the reward of evaluating ``pi``.

        For a reward that depends on the state only this is ``R`` itself (returned exactly, not
        re-summed).

        Args:
            policy: a :class:`TabularPolicy` of this MDP's shape.
            reward: any form accepted by :meth:`reward_table`.

        Returns:
            ``R_pi``, shape ``(S,)``.

        Example:
            >>> import numpy as np
            >>> import apprenticeship as ap
            >>> mdp = ap.TabularMDP(np.full((2, 2, 2), 0.5), np.eye(2), [1.0, 0.0], 0.9)
            >>> policy = ap.TabularPolicy([[0.5, 0.5], [0.0, 1.0]])
            >>> mdp.policy_rewards(policy, np.array([[1.0, 3.0], [4.0, 5.0]]))
            array([2., 5.])
        """
        self.check_policy(policy)
        rewards = self.resolve_reward(reward)
        if rewards.ndim == 1:
            return rewards
        return _rewards.policy_rewards(rewards, policy.probabilities, policy.deterministic_actions)

    def resolve_reward(self, reward: RewardLike) -> np.ndarray:
        """Any accepted reward in compact form: ``(S,)`` or ``(S, A)``.

        ``(S,)`` if it depends on the state only
        (:func:`apprenticeship.tabular.rewards.resolve_reward`; the forms are those of
        :meth:`reward_table`).

        The planners keep their ``(S,)`` fast path with it; wrap the result with
        :func:`apprenticeship.tabular.rewards.explicit_reward` to pass it on unambiguously.

        Example:
            >>> import numpy as np
            >>> import apprenticeship as ap
            >>> mdp = ap.TabularMDP(np.full((2, 2, 2), 0.5), np.eye(2), [1.0, 0.0], 0.9)
            >>> mdp.resolve_reward([1.0, 0.0]).shape, mdp.resolve_reward(np.ones((2, 2))).shape
            ((2,), (2, 2))
        """
        return _rewards.resolve_reward(reward, self._feature_table)

    def features_of(
        self, states: npt.ArrayLike, actions: npt.ArrayLike | None = None
    ) -> np.ndarray:
        """Dense feature rows for arrays of state (and action) indices, shape ``(n, k)``.

        See :meth:`apprenticeship.tabular._features.TabularFeatures.rows` for the arguments.

        Example:
            >>> import numpy as np
            >>> import apprenticeship as ap
            >>> P = np.full((2, 2, 2), 0.5)
            >>> by_action = ap.TabularMDP(P, np.eye(2)[None].repeat(2, 0), [1.0, 0.0], 0.9)
            >>> by_action.features_of([0, 1], actions=[1, 1])
            array([[0., 1.],
                   [0., 1.]])
        """
        return self._feature_table.rows(states, actions)

    def expected_features(self, occupancy: npt.ArrayLike) -> np.ndarray:
        """Features weighted by an occupancy measure, ``sum phi * occupancy``, shape ``(k,)``.

        A state occupancy ``(S,)`` (state features only) or a state-action occupancy ``(S, A)``
        (either kind); see :meth:`apprenticeship.tabular._features.TabularFeatures.expected`.

        Example:
            >>> import numpy as np
            >>> import apprenticeship as ap
            >>> P = np.full((2, 2, 2), 0.5)
            >>> by_action = ap.TabularMDP(P, np.eye(2)[None].repeat(2, 0), [1.0, 0.0], 0.9)
            >>> by_action.expected_features([[1.0, 2.0], [3.0, 4.0]])
            array([4., 6.])
        """
        return self._feature_table.expected(occupancy)

    # ------------------------------------------------------------------ sampling
    def sample_initial_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` initial states from ``D``."""
        cumulative = np.cumsum(self._initial)
        draws = rng.random(n) * cumulative[-1]
        states = np.searchsorted(cumulative, draws, side="right")
        return np.minimum(states, self.n_states - 1).astype(np.int64)

    def sample_next_states(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Draw ``s2 ~ P(. | s, a)`` for paired arrays of states and actions (vectorised).

        One binary search per draw over a precomputed, globally sorted key array
        (``row index + cumulative probability within the row``), so the cost is O(log nnz) per
        draw and no per-row Python loop runs.
        """
        rows = np.asarray(states, dtype=np.int64) * self.n_actions + np.asarray(actions, np.int64)
        indptr = self._transitions.indptr
        position = np.searchsorted(self._sampling_keys, rows + rng.random(rows.shape[0]), "right")
        position = np.clip(position, indptr[rows], indptr[rows + 1] - 1)
        return self._transitions.indices[position].astype(np.int64)

    @cached_property
    def _sampling_keys(self) -> np.ndarray:
        P = self._transitions
        counts = np.diff(P.indptr)
        row_of_entry = np.repeat(np.arange(P.shape[0], dtype=np.float64), counts)
        cumulative = np.cumsum(P.data)
        before_row = np.concatenate(([0.0], cumulative))[P.indptr[:-1]]
        within_row = cumulative - np.repeat(before_row, counts)
        return row_of_entry + within_row

    # ------------------------------------------------------------------ memory
    @property
    def nbytes(self) -> int:
        """Bytes held by the model's arrays (transitions, features, initial distribution)."""
        return sum(self.memory_report().values())

    def memory_report(self) -> dict[str, int]:
        """Bytes held by each part of the model."""
        P = self._transitions
        return {
            "transitions": P.data.nbytes + P.indices.nbytes + P.indptr.nbytes,
            "features": self._feature_table.nbytes,
            "initial": self._initial.nbytes,
        }

    def __repr__(self) -> str:
        megabytes = self.nbytes / 2**20
        kind = "state_action_features=True, " if self.state_action_features else ""
        return (
            f"TabularMDP(n_states={self.n_states}, n_actions={self.n_actions}, "
            f"n_features={self.n_features}, {kind}gamma={self.gamma}, "
            f"transition_nnz={self._transitions.nnz}, memory={megabytes:.1f} MiB)"
        )
