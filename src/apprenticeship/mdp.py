"""The sparse tabular MDP without reward, ``MDP \\ R = (S, A, P, gamma, D)`` plus state features.

Transitions are stored once, as a single ``(S * A) x S`` CSR matrix whose row ``s * A + a`` is
``P(. | s, a)`` (state-major). That layout makes a Bellman backup one sparse mat-vec followed by a
``reshape(S, A)``, and the transition matrix of a policy a cheap row selection or product. Nothing
anywhere builds an ``S x S`` dense array.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import (
    FEATURE_ATOL,
    as_distribution,
    as_float_vector,
    check_finite,
    check_gamma,
    check_probability_rows,
)

if TYPE_CHECKING:
    from apprenticeship.policies import TabularPolicy

#: Features: a dense ``(S, k)`` array or a scipy sparse ``(S, k)`` CSR matrix (scipy is untyped,
#: hence ``Any``).
Features: TypeAlias = Any


@dataclass(frozen=True)
class StateRewards:
    """Explicitly a state reward vector ``R`` of length ``S`` (disambiguates when ``S == k``)."""

    values: npt.ArrayLike


@dataclass(frozen=True)
class FeatureWeights:
    """Explicitly feature weights ``w`` of length ``k``, meaning ``R = Phi w``."""

    weights: npt.ArrayLike


#: What planning and evaluation accept as a reward: ``(S,)`` state rewards or ``(k,)`` weights.
RewardLike = npt.ArrayLike | StateRewards | FeatureWeights


class TabularMDP:
    """A finite MDP without reward, with state features ``Phi`` and discount ``gamma``.

    Args:
        transitions: either a dense array of shape ``(A, S, S)`` with ``transitions[a, s, s2] =
            P(s2 | s, a)``; or a sequence of ``A`` scipy sparse ``(S, S)`` matrices, one per
            action; or one scipy sparse ``(S * A, S)`` matrix in state-major row order (row
            ``s * A + a``).
        features: ``Phi``, shape ``(S, k)``, dense or scipy sparse, with every entry in
            ``[0, 1]`` and every row of Euclidean norm at most 1 (Abbeel & Ng's assumption, which
            makes ``||mu(pi) - mu_E||_2`` bound the loss for every ``||w||_2 <= 1``). Use
            :func:`normalize_features` to bring arbitrary features into that range.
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
        >>> mdp.n_states, mdp.n_actions, mdp.n_features
        (2, 2, 2)
    """

    def __init__(
        self,
        transitions: npt.ArrayLike | Sequence[Any] | sp.spmatrix | sp.sparray,
        features: npt.ArrayLike | sp.spmatrix | sp.sparray,
        initial: npt.ArrayLike,
        gamma: float,
    ) -> None:
        self._transitions, self._n_actions = _as_stacked_transitions(transitions)
        n_states = self._transitions.shape[1]
        self._features = _as_features(features, n_states)
        self._initial = as_distribution(initial, "initial distribution D", n_states)
        self._initial.setflags(write=False)
        self._gamma = check_gamma(gamma)

    # ------------------------------------------------------------------ basic properties
    @property
    def n_states(self) -> int:
        return int(self._transitions.shape[1])

    @property
    def n_actions(self) -> int:
        return self._n_actions

    @property
    def n_features(self) -> int:
        return int(self._features.shape[1])

    @property
    def gamma(self) -> float:
        return self._gamma

    @property
    def initial(self) -> np.ndarray:
        """The initial state distribution ``D`` (read-only)."""
        return self._initial

    @property
    def features(self) -> Features:
        """``Phi``, shape ``(S, k)``: a dense array or a CSR matrix, as given."""
        return self._features

    @property
    def transitions(self) -> sp.csr_matrix:
        """The stacked ``(S * A) x S`` CSR transition matrix, row ``s * A + a``."""
        return self._transitions

    def transition_matrix(self, action: int) -> sp.csr_matrix:
        """``P(. | ., action)`` as an ``S x S`` CSR matrix."""
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action must be in [0, {self.n_actions}), got {action}")
        return self._transitions[action :: self.n_actions]

    def policy_transition_matrix(self, policy: TabularPolicy) -> sp.csr_matrix:
        """``P_pi(s, s2) = sum_a pi(a | s) P(s2 | s, a)`` as an ``S x S`` CSR matrix (O(nnz))."""
        self.check_policy(policy)
        actions = policy.deterministic_actions
        if actions is not None:
            return self.transitions_for_actions(actions)
        probabilities = policy.probabilities
        selector = sp.csr_matrix(
            (
                probabilities.ravel(),
                np.arange(self.n_states * self.n_actions, dtype=np.int64),
                np.arange(0, self.n_states * self.n_actions + 1, self.n_actions, dtype=np.int64),
            ),
            shape=(self.n_states, self.n_states * self.n_actions),
        )
        matrix = (selector @ self._transitions).tocsr()
        matrix.eliminate_zeros()
        return matrix

    def transitions_for_actions(self, actions: npt.ArrayLike) -> sp.csr_matrix:
        """``P(. | s, actions[s])`` for a deterministic action per state, as an ``S x S`` CSR."""
        chosen = np.asarray(actions, dtype=np.int64)
        if chosen.shape != (self.n_states,):
            raise ValueError(f"actions must have shape ({self.n_states},), got {chosen.shape}")
        rows = np.arange(self.n_states, dtype=np.int64) * self.n_actions + chosen
        return self._transitions[rows]

    def check_policy(self, policy: TabularPolicy) -> None:
        """Raise unless ``policy`` has this MDP's ``(S, A)`` shape."""
        shape = (policy.n_states, policy.n_actions)
        if shape != (self.n_states, self.n_actions):
            raise ValueError(
                f"policy has shape {shape} but the MDP has {self.n_states} states and "
                f"{self.n_actions} actions; build the policy for this MDP"
            )

    # ------------------------------------------------------------------ rewards and features
    def state_rewards(self, reward: RewardLike) -> np.ndarray:
        """Resolve a reward given as state rewards ``(S,)`` or feature weights ``(k,)`` to ``R``.

        When ``S == k`` a bare array is ambiguous unless ``Phi`` is the identity; wrap it in
        :class:`StateRewards` or :class:`FeatureWeights` to say which it is.
        """
        if isinstance(reward, StateRewards):
            return as_float_vector(reward.values, "state rewards", self.n_states)
        if isinstance(reward, FeatureWeights):
            weights = as_float_vector(reward.weights, "feature weights w", self.n_features)
            return np.asarray(self._features @ weights, dtype=np.float64)
        array = as_float_vector(reward, "reward")
        length = array.shape[0]
        if length == self.n_states == self.n_features and not self._features_are_identity:
            raise ValueError(
                f"reward has length {length}, which is both the number of states and of "
                "features; wrap it as ap.StateRewards(r) or ap.FeatureWeights(w) to say which"
            )
        if length == self.n_states:
            return array
        if length == self.n_features:
            return np.asarray(self._features @ array, dtype=np.float64)
        raise ValueError(
            f"reward must be state rewards of length {self.n_states} or feature weights of "
            f"length {self.n_features}, got length {length}"
        )

    def features_of(self, states: npt.ArrayLike) -> np.ndarray:
        """Dense feature rows ``phi(s)`` for an array of state indices, shape ``(n, k)``."""
        index = np.asarray(states, dtype=np.int64)
        rows = self._features[index]
        return rows.toarray() if sp.issparse(rows) else np.asarray(rows)

    @cached_property
    def _features_are_identity(self) -> bool:
        if self.n_states != self.n_features:
            return False
        features = self._features
        if sp.issparse(features):
            identity = sp.identity(self.n_states, format="csr")
            return bool((features != identity).nnz == 0)
        return bool(np.array_equal(features, np.eye(self.n_states)))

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
        features = self._features
        if sp.issparse(features):
            feature_bytes = features.data.nbytes + features.indices.nbytes + features.indptr.nbytes
        else:
            feature_bytes = features.nbytes
        return {
            "transitions": P.data.nbytes + P.indices.nbytes + P.indptr.nbytes,
            "features": int(feature_bytes),
            "initial": self._initial.nbytes,
        }

    def __repr__(self) -> str:
        megabytes = self.nbytes / 2**20
        return (
            f"TabularMDP(n_states={self.n_states}, n_actions={self.n_actions}, "
            f"n_features={self.n_features}, gamma={self.gamma}, "
            f"transition_nnz={self._transitions.nnz}, memory={megabytes:.1f} MiB)"
        )


# ---------------------------------------------------------------------- conversion helpers
def _as_stacked_transitions(
    transitions: npt.ArrayLike | Sequence[Any] | sp.spmatrix | sp.sparray,
) -> tuple[sp.csr_matrix, int]:
    """Convert any accepted transition format to the validated state-major stacked CSR."""
    if sp.issparse(transitions):
        stacked = sp.csr_matrix(transitions, dtype=np.float64)
        n_rows, n_states = stacked.shape
        if n_states == 0 or n_rows % n_states != 0:
            raise ValueError(
                f"a single sparse transition matrix must have shape (S * A, S), got "
                f"{stacked.shape}; or pass a sequence of A sparse (S, S) matrices"
            )
        n_actions = n_rows // n_states
    elif isinstance(transitions, Sequence) and transitions and sp.issparse(transitions[0]):
        per_action = [sp.csr_matrix(matrix, dtype=np.float64) for matrix in transitions]
        n_states = per_action[0].shape[0]
        for action, matrix in enumerate(per_action):
            if matrix.shape != (n_states, n_states):
                raise ValueError(
                    f"transition matrix of action {action} has shape {matrix.shape}; every action "
                    f"needs a square (S, S) matrix with S = {n_states}"
                )
        n_actions = len(per_action)
        stacked = _interleave_actions(sp.vstack(per_action, format="csr"), n_states, n_actions)
    else:
        try:
            dense = np.asarray(transitions, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(
                "transitions must be a dense (A, S, S) array, a sequence of sparse (S, S) "
                f"matrices or one sparse (S * A, S) matrix: {error}"
            ) from error
        if dense.ndim != 3 or dense.shape[1] != dense.shape[2]:
            raise ValueError(
                f"dense transitions must have shape (A, S, S), got {dense.shape}; index them as "
                "transitions[action, state, next_state]"
            )
        check_finite(dense, "transitions")
        n_actions, n_states = dense.shape[0], dense.shape[1]
        # State-major rows: (S, A, S) -> (S * A, S).
        stacked = sp.csr_matrix(dense.transpose(1, 0, 2).reshape(n_states * n_actions, n_states))
    if n_states == 0 or n_actions == 0:
        raise ValueError("the MDP needs at least one state and one action")
    _validate_stochastic(stacked, n_actions)
    return stacked, n_actions


def _interleave_actions(
    action_major: sp.csr_matrix, n_states: int, n_actions: int
) -> sp.csr_matrix:
    """Reorder rows ``a * S + s`` to state-major ``s * A + a`` (an O(nnz) row gather)."""
    order = (np.arange(n_actions)[None, :] * n_states + np.arange(n_states)[:, None]).ravel()
    return action_major[order]


def _validate_stochastic(stacked: sp.csr_matrix, n_actions: int) -> None:
    """Check finiteness, non-negativity and unit row sums of the stacked matrix, then normalise."""
    stacked.sum_duplicates()
    data = stacked.data
    check_finite(data, "transitions")
    if (data < 0).any():
        entry = int(np.argmax(data < 0))
        row = int(np.searchsorted(stacked.indptr, entry, side="right") - 1)
        raise ValueError(
            f"transitions hold a negative probability {data[entry]:.6g} at state "
            f"{row // n_actions}, "
            f"action {row % n_actions}, next state {int(stacked.indices[entry])}; probabilities "
            "must be >= 0"
        )
    stacked.eliminate_zeros()
    row_sums = np.asarray(stacked.sum(axis=1)).ravel()
    empty = row_sums == 0
    if empty.any():
        row = int(np.argmax(empty))
        raise ValueError(
            f"state {row // n_actions}, action {row % n_actions} has no outgoing probability; "
            "every (state, action) row must sum to 1 (make terminal states absorbing with a "
            "self-loop)"
        )
    # Report the (state, action) of the worst row rather than the flat row index.
    error = np.abs(row_sums - 1.0)
    worst = int(np.argmax(error))
    check_probability_rows(
        row_sums,
        "transitions",
        row_label="(state, action) row",
        fix=(
            f"The worst is state {worst // n_actions}, action {worst % n_actions}. "
            "Each P(. | s, a) must be a distribution over next states: normalise each row."
        ),
    )
    stacked.data /= np.repeat(row_sums, np.diff(stacked.indptr))


def _as_features(features: npt.ArrayLike | sp.spmatrix | sp.sparray, n_states: int) -> Features:
    """Validate ``Phi``: shape ``(S, k)``, finite, in ``[0, 1]``, row norms at most 1."""
    fix = "rescale them with ap.normalize_features(features)"
    if sp.issparse(features):
        matrix = sp.csr_matrix(features, dtype=np.float64)
        matrix.sum_duplicates()
        values = matrix.data
        shape = matrix.shape
        row_norms_sq = np.asarray(matrix.multiply(matrix).sum(axis=1)).ravel()
        result: Features = matrix
    else:
        try:
            dense = np.array(features, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"features must be a numeric (S, k) array: {error}") from error
        if dense.ndim != 2:
            raise ValueError(
                f"features must have shape (S, k), got {dense.shape}; a single feature per state "
                "is features.reshape(-1, 1)"
            )
        values = dense
        shape = dense.shape
        row_norms_sq = np.einsum("ij,ij->i", dense, dense)
        result = np.ascontiguousarray(dense)
        result.setflags(write=False)
    if shape[0] != n_states:
        raise ValueError(
            f"features have {shape[0]} rows but the transitions have {n_states} states; "
            "Phi needs one row per state"
        )
    if shape[1] == 0:
        raise ValueError("features need at least one column (k >= 1)")
    check_finite(values, "features")
    if values.size and (values.min() < -FEATURE_ATOL or values.max() > 1 + FEATURE_ATOL):
        raise ValueError(
            f"features must lie in [0, 1] (found values in [{values.min():.6g}, "
            f"{values.max():.6g}]); {fix}"
        )
    if row_norms_sq.size and row_norms_sq.max() > (1 + FEATURE_ATOL) ** 2:
        state = int(np.argmax(row_norms_sq))
        raise ValueError(
            f"feature vectors must have ||phi(s)||_2 <= 1, but state {state} has norm "
            f"{np.sqrt(row_norms_sq[state]):.6g}; {fix}"
        )
    return result


def normalize_features(features: npt.ArrayLike | sp.spmatrix | sp.sparray) -> Features:
    """Map arbitrary finite features into Abbeel & Ng's range: ``[0, 1]`` and ``||phi(s)||_2 <= 1``.

    Each column is min-max scaled to ``[0, 1]`` (a constant column becomes 0; for sparse input the
    minimum is taken as 0 when the column is non-negative, so sparsity is kept), then the whole
    matrix is divided by the largest row norm if that exceeds 1. Both steps are affine per feature
    and one common scale, so any reward linear in the old features stays linear in the new ones,
    up to an additive constant (which changes no optimal policy).

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> ap.normalize_features(np.array([[0.0, 10.0], [4.0, 20.0]]))
        array([[0.        , 0.        ],
               [0.70710678, 0.70710678]])
    """
    if sp.issparse(features):
        matrix = sp.csr_matrix(features, dtype=np.float64)
        check_finite(matrix.data, "features")
        if matrix.data.size and matrix.data.min() < 0:
            raise ValueError(
                "normalize_features keeps sparse features sparse only when they are "
                "non-negative; pass a dense array to shift negative features"
            )
        column_max = np.asarray(matrix.max(axis=0).toarray()).ravel()
        scale = np.where(column_max > 0, column_max, 1.0)
        scaled = sp.csr_matrix(matrix @ sp.diags(1.0 / scale))
        norms = np.sqrt(np.asarray(scaled.multiply(scaled).sum(axis=1)).ravel())
        largest = float(norms.max()) if norms.size else 0.0
        return sp.csr_matrix(scaled / largest) if largest > 1 else scaled
    dense = np.array(features, dtype=np.float64)
    if dense.ndim != 2:
        raise ValueError(f"features must have shape (S, k), got {dense.shape}")
    check_finite(dense, "features")
    low, high = dense.min(axis=0), dense.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    scaled = (dense - low) / span
    largest = float(np.sqrt((scaled**2).sum(axis=1)).max()) if scaled.size else 0.0
    return scaled / largest if largest > 1 else scaled
