"""The soft Bellman backups of :mod:`apprenticeship.planning.soft`.

Also the matrices and forward passes built from them.

* the causal backup ``Q = r + gamma P V`` and the non-causal (optimistic) one
  ``Q = r + gamma log P exp V`` (:func:`soft_backup`), with ``V = logsumexp_a Q``
  (:func:`logsumexp_rows`) and ``pi = exp(Q - V)`` (:func:`softmax_rows`);
* the tilted dynamics of the non-causal model (:func:`tilted_transitions`) and the policy's
  state-to-state matrix ``M_pi`` over ``P`` or over them (:func:`soft_policy_transitions`);
* the finite-horizon occupancy's forward pass (:func:`finite_horizon_occupancy`);
* rewards in the compact form the backups take, ``(S, 1)`` or ``(S, A)``
  (:func:`compact_rewards`), and their soft value scale (:func:`soft_scale`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import as_float_vector
from apprenticeship.planning.tolerance import soft_value_scale
from apprenticeship.tabular.mdp import RewardLike, TabularMDP
from apprenticeship.tabular.transitions import average_over_actions


def softmax_rows(log_probabilities: np.ndarray) -> np.ndarray:
    """``exp(log pi)`` renormalised per row.

    With values of size ~1e12 the rounding of ``Q - V`` alone can leave rows summing to 1 -
    1e-4.
    """
    probabilities = np.exp(log_probabilities - log_probabilities.max(axis=1, keepdims=True))
    return probabilities / probabilities.sum(axis=1, keepdims=True)


def optimistic_expectation(
    transitions: sp.csr_matrix, values: np.ndarray, *, tilted: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """``log sum_s2 P(s2 | row) exp V(s2)`` for every row, and optionally the tilted row data.

    Stable: each row's largest ``V(s2)`` is subtracted before exponentiating (``reduceat`` over
    the CSR data; the MDP guarantees every row has at least one positive entry). The tilted
    data (aligned with ``transitions.data``) are ``P exp V / sum P exp V`` per row.
    """
    starts = transitions.indptr[:-1]
    gathered = values[transitions.indices]
    row_max = np.maximum.reduceat(gathered, starts)
    counts = np.diff(transitions.indptr)
    weighted = transitions.data * np.exp(gathered - np.repeat(row_max, counts))
    totals = np.add.reduceat(weighted, starts)
    expectation = row_max + np.log(totals)
    if not tilted:
        return expectation, weighted
    return expectation, weighted / np.repeat(totals, counts)


def tilted_transitions(transitions: sp.csr_matrix, values: np.ndarray) -> sp.csr_matrix:
    """The non-causal model's tilted ``(S * A) x S`` transition matrix for ``values``."""
    _, data = optimistic_expectation(transitions, values, tilted=True)
    return sp.csr_matrix((data, transitions.indices, transitions.indptr), shape=transitions.shape)


def _expectation(transitions: sp.csr_matrix, values: np.ndarray, causal: bool) -> np.ndarray:
    """The backup's expectation of next values per ``(s, a)`` row, shape ``(S * A,)``."""
    if causal:
        return np.asarray(transitions @ values).ravel()
    return optimistic_expectation(transitions, values)[0]


def soft_backup(
    transitions: sp.csr_matrix, rewards: np.ndarray, values: np.ndarray, gamma: float, causal: bool
) -> np.ndarray:
    """``Q = r + gamma B(V)``, shape ``(S, A)``, in the expectation's own buffer.

    ``rewards`` is ``(S, 1)`` (state rewards, broadcast over the actions) or ``(S, A)``.
    """
    q_values = _expectation(transitions, values, causal).reshape(values.shape[0], -1)
    q_values *= gamma
    q_values += rewards
    return q_values


def logsumexp_rows(q_values: np.ndarray) -> np.ndarray:
    """``log sum_a exp Q(s, a)`` per row, shape ``(S,)``.

    The row maximum is subtracted before exponentiating. Computed column by column: rows are a
    few actions wide, where numpy's ``axis=1`` reductions (and :func:`scipy.special.logsumexp`)
    are slow.
    """
    columns = q_values.shape[1]
    largest = q_values[:, 0].copy()
    for action in range(1, columns):
        np.maximum(largest, q_values[:, action], out=largest)
    total = np.zeros_like(largest)
    work = np.empty_like(largest)
    for action in range(columns):
        np.subtract(q_values[:, action], largest, out=work)
        np.exp(work, out=work)
        total += work
    np.log(total, out=total)
    total += largest
    return total


def compact_rewards(mdp: TabularMDP, reward: RewardLike) -> np.ndarray:
    """The reward as ``(S, 1)`` (state rewards, a view broadcast over actions) or ``(S, A)``."""
    rewards = mdp.resolve_reward(reward)
    return rewards[:, None] if rewards.ndim == 1 else rewards


def soft_scale(mdp: TabularMDP, rewards: np.ndarray) -> float:
    """:func:`soft_value_scale` of the compact reward (the ``(S, A)`` table it stands for)."""
    return soft_value_scale(np.broadcast_to(rewards, (mdp.n_states, mdp.n_actions)), mdp.gamma)


def starting_values(mdp: TabularMDP, initial_values: npt.ArrayLike | None) -> np.ndarray:
    """The values a soft planner starts from: ``initial_values``, else zeros."""
    if initial_values is None:
        return np.zeros(mdp.n_states)
    return as_float_vector(initial_values, "initial_values", mdp.n_states)


def soft_policy_transitions(
    transitions: sp.csr_matrix, log_probabilities: np.ndarray, tilt: np.ndarray | None
) -> sp.csr_matrix:
    """``M_pi`` for ``pi = exp(log_probabilities)``.

    Over ``P``, or over the tilted dynamics of the non-causal model at values ``tilt``.
    """
    stacked = transitions if tilt is None else tilted_transitions(transitions, tilt)
    return average_over_actions(stacked, np.exp(log_probabilities))


def finite_horizon_occupancy(
    mdp: TabularMDP, log_probabilities: np.ndarray, values: np.ndarray, optimistic: bool
) -> np.ndarray:
    """The forward pass ``sum_{t < H} gamma^t Pr(s_t = s)`` under time-indexed soft policies.

    The policies are ``pi_t = exp(log_probabilities[t])`` (shape ``(H, S, A)``), from
    ``s_0 ~ D``. With ``optimistic`` the steps follow the tilted dynamics at ``values[t + 1]``
    (``(H + 1, S)``).
    """
    horizon = log_probabilities.shape[0]
    n_states = mdp.n_states
    transitions = mdp.transitions
    distribution = mdp.initial.copy()
    occupancy = np.zeros(n_states)
    weight = 1.0
    counts = np.diff(transitions.indptr)
    transposed = transitions.T.tocsr()
    for t in range(horizon):
        occupancy += weight * distribution
        if t == horizon - 1:
            break
        pairs = (distribution[:, None] * np.exp(log_probabilities[t])).ravel()
        if optimistic:
            _, tilted = optimistic_expectation(transitions, values[t + 1], tilted=True)
            distribution = np.bincount(
                transitions.indices,
                weights=tilted * np.repeat(pairs, counts),
                minlength=n_states,
            )
        else:
            distribution = np.asarray(transposed @ pairs).ravel()
        weight *= mdp.gamma
    return occupancy
