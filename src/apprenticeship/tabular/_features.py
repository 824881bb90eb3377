"""Tabular features ``Phi``: validation, normalisation and the two ways features are read.

**Features** are either state features ``phi(s)`` (``Phi`` of shape ``(S, k)``) or state-action
features ``phi(s, a)`` (stored as ``(S * A, k)`` in the state-major row order of the stacked
transitions, row ``s * A + a``). State features are the special case ``phi(s, a) = phi(s)``, and
every function of the library treats them so.

:class:`TabularFeatures` holds a validated ``Phi`` with the model's sizes and answers the three
questions the rest of the engine asks of it:

* :meth:`TabularFeatures.rows`: the feature rows of given states (and actions);
* :meth:`TabularFeatures.expected`: an occupancy measure turned into feature expectations ``mu``
  (the one place this happens; :meth:`TabularFeatures.expected_under_policy` does it from a state
  occupancy and a stationary policy);
* :meth:`TabularFeatures.weighted`: ``Phi w``, the reward of feature weights ``w``.

Nothing here imports the MDP: :class:`apprenticeship.tabular.mdp.TabularMDP` builds one and
delegates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import (
    FEATURE_ATOL,
    as_index_array,
    as_real_array,
    check_finite,
    check_real_dtype,
)

#: Features: a dense ``(S, k)`` array or a scipy sparse ``(S, k)`` CSR matrix (scipy is untyped,
#: hence ``Any``).
Features: TypeAlias = Any


@dataclass(frozen=True, eq=False, repr=False)
class TabularFeatures:
    """A validated feature matrix ``Phi`` of a tabular model with ``S`` states and ``A`` actions.

    Args:
        matrix: ``Phi``, dense or scipy sparse, every entry in ``[0, 1]`` and every row of norm
            at most 1: ``(S, k)`` state features, or ``(S * A, k)`` (row ``s * A + a``) or a
            dense ``(S, A, k)`` array of state-action features. With ``A == 1`` both read as
            state features. A dense input is copied read-only, a dense ``(S, A, k)`` flattened.
        n_states: ``S``.
        n_actions: ``A``.

    Attributes:
        state_action: whether the features are ``phi(s, a)`` rather than ``phi(s)`` (set from
            the number of rows).

    Example:
        >>> import numpy as np
        >>> from apprenticeship.tabular._features import TabularFeatures
        >>> by_action = TabularFeatures(np.eye(2)[None].repeat(3, 0), n_states=3, n_actions=2)
        >>> by_action.state_action, by_action.matrix.shape, by_action.n_features
        (True, (6, 2), 2)
    """

    matrix: Features
    n_states: int
    n_actions: int
    state_action: bool = field(init=False)

    def __post_init__(self) -> None:
        matrix, state_action = _validated(self.matrix, self.n_states, self.n_actions)
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "state_action", state_action)

    @property
    def n_features(self) -> int:
        """``k``, the number of features."""
        return int(self.matrix.shape[1])

    @cached_property
    def is_identity(self) -> bool:
        """Whether ``Phi`` is the identity (then weights and rewards coincide)."""
        matrix = self.matrix
        n_rows = matrix.shape[0]
        if n_rows != self.n_features:
            return False
        if sp.issparse(matrix):
            identity = sp.identity(n_rows, format="csr")
            return bool((matrix != identity).nnz == 0)
        return bool(np.array_equal(matrix, np.eye(n_rows)))

    @property
    def nbytes(self) -> int:
        """Bytes held by ``Phi`` (data and index arrays for a sparse matrix)."""
        matrix = self.matrix
        if sp.issparse(matrix):
            return int(matrix.data.nbytes + matrix.indices.nbytes + matrix.indptr.nbytes)
        return int(matrix.nbytes)

    def weighted(self, weights: np.ndarray) -> np.ndarray:
        """``Phi w``: ``(S,)`` for state features, ``(S, A)`` for state-action features."""
        rewards = np.asarray(self.matrix @ weights, dtype=np.float64)
        if self.state_action:
            return rewards.reshape(self.n_states, self.n_actions)
        return rewards

    def rows(self, states: npt.ArrayLike, actions: npt.ArrayLike | None = None) -> np.ndarray:
        """Dense feature rows for arrays of state (and action) indices, shape ``(n, k)``.

        Args:
            states: state indices, shape ``(n,)``.
            actions: action indices, shape ``(n,)``: required with state-action features
                (row ``i`` is then ``phi(states[i], actions[i])``); with state features they are
                checked and otherwise ignored, since ``phi(s, a) = phi(s)``.

        Returns:
            The feature rows, shape ``(n, k)``.
        """
        index = as_index_array(states, "states", self.n_states)
        if actions is not None or self.state_action:
            if actions is None:
                raise ValueError(
                    "this MDP has state-action features phi(s, a); pass actions=... as well "
                    "as states to features_of"
                )
            chosen = as_index_array(actions, "actions", self.n_actions)
            if chosen.shape != index.shape:
                raise ValueError(
                    f"states and actions must have the same shape, got {index.shape} and "
                    f"{chosen.shape}"
                )
            if self.state_action:
                index = index * self.n_actions + chosen
        rows = self.matrix[index]
        return rows.toarray() if sp.issparse(rows) else np.asarray(rows)

    def expected(self, occupancy: npt.ArrayLike) -> np.ndarray:
        """Features weighted by an occupancy measure, ``sum phi * occupancy``, shape ``(k,)``.

        This is the one place where an occupancy becomes feature expectations ``mu``.

        Args:
            occupancy: a state occupancy ``d``, shape ``(S,)``, giving ``sum_s d(s) phi(s)``
                (state features only); or a state-action occupancy ``x``, shape ``(S, A)``,
                giving ``sum_{s,a} x(s, a) phi(s, a)`` (either kind of features; for state
                features that is ``sum_s (sum_a x(s, a)) phi(s)``).

        Returns:
            The weighted feature sum, shape ``(k,)``.
        """
        weights = as_real_array(occupancy, "occupancy")
        check_finite(weights, "occupancy")
        n_states, n_actions = self.n_states, self.n_actions
        if weights.shape == (n_states, n_actions):
            if self.state_action:
                weights = weights.reshape(n_states * n_actions)
            else:
                weights = weights.sum(axis=1)
        elif weights.shape != (n_states,):
            raise ValueError(
                f"occupancy must have shape ({n_states},) (states) or ({n_states}, {n_actions}) "
                f"(state-action pairs), got {weights.shape}"
            )
        elif self.state_action:
            raise ValueError(
                "this MDP has state-action features phi(s, a): pass a state-action occupancy of "
                f"shape ({n_states}, {n_actions}), e.g. ap.state_action_occupancy(mdp, policy)"
            )
        return np.asarray(self.matrix.T @ weights, dtype=np.float64).ravel()

    def expected_under_policy(self, occupancy: np.ndarray, probabilities: np.ndarray) -> np.ndarray:
        """``mu`` of a stationary policy from its state occupancy ``d``, shape ``(k,)``.

        ``Phi^T d`` for state features; ``sum_{s,a} d(s) pi(a | s) phi(s, a)`` for state-action
        features (through :meth:`expected` on the state-action occupancy ``d(s) pi(a | s)``).

        Args:
            occupancy: the policy's discounted state occupancy ``d``, shape ``(S,)``.
            probabilities: the policy's ``pi(a | s)``, shape ``(S, A)``.

        Returns:
            ``mu``, shape ``(k,)``.
        """
        if self.state_action:
            return self.expected(occupancy[:, None] * probabilities)
        return self.expected(occupancy)

    def state_action_matrix(self) -> sp.csr_matrix:
        """``Phi`` with one row per state-action pair, ``(S * A, k)`` CSR (row ``s * A + a``).

        State-action features as they are; state features repeated once per action
        (``phi(s, a) = phi(s)``). Then ``x @ matrix`` is ``mu`` for a flat state-action
        occupancy ``x``, as in the linear program of LPAL.

        Example:
            >>> import numpy as np
            >>> from apprenticeship.tabular._features import TabularFeatures
            >>> TabularFeatures(np.eye(2), n_states=2, n_actions=2).state_action_matrix().toarray()
            array([[1., 0.],
                   [1., 0.],
                   [0., 1.],
                   [0., 1.]])
        """
        matrix = sp.csr_matrix(self.matrix)
        if self.state_action:
            return matrix
        return sp.csr_matrix(matrix[np.repeat(np.arange(self.n_states), self.n_actions)])


def _validated(
    features: npt.ArrayLike | sp.spmatrix | sp.sparray, n_states: int, n_actions: int
) -> tuple[Features, bool]:
    """Validate ``Phi`` and tell its kind: ``(features, state_action)``.

    ``S`` rows are state features; ``S * A`` rows (or a dense ``(S, A, k)`` array, flattened
    here) state-action features in state-major order. With ``A == 1`` both read as state
    features. Every entry must be finite and in ``[0, 1]``, every row of norm at most 1.
    """
    fix = "rescale them with ap.normalize_features(features)"
    n_pairs = n_states * n_actions
    if sp.issparse(features):
        check_real_dtype(features, "features")
        # A copy: the caller's matrix must neither be changed here nor change the model later.
        matrix = sp.csr_matrix(features, dtype=np.float64, copy=True)
        matrix.sum_duplicates()
        values = matrix.data
        shape = matrix.shape
        row_norms_sq = np.asarray(matrix.multiply(matrix).sum(axis=1)).ravel()
        result: Features = matrix
    else:
        dense = as_real_array(features, "features", copy=True)
        if dense.ndim == 3:
            if dense.shape[:2] != (n_states, n_actions):
                raise ValueError(
                    f"3-D features are state-action features of shape (S, A, k) = "
                    f"({n_states}, {n_actions}, k), got {dense.shape}; index them as "
                    "features[state, action, feature]"
                )
            dense = dense.reshape(n_pairs, dense.shape[2])
        elif dense.ndim != 2:
            raise ValueError(
                f"features must have shape (S, k) (state features), or (S * A, k) or (S, A, k) "
                f"(state-action features), got {dense.shape}; a single feature per state is "
                "features.reshape(-1, 1)"
            )
        values = dense
        shape = dense.shape
        row_norms_sq = np.einsum("ij,ij->i", dense, dense)
        result = np.ascontiguousarray(dense)
        result.setflags(write=False)
    if shape[0] not in (n_states, n_pairs):
        raise ValueError(
            f"features have {shape[0]} rows but the MDP has {n_states} states and {n_actions} "
            f"actions; Phi needs one row per state ({n_states} rows: state features phi(s)) or "
            f"one row per state-action pair ({n_pairs} rows, row s * A + a: state-action "
            "features phi(s, a))"
        )
    state_action = shape[0] != n_states
    if shape[1] == 0:
        raise ValueError("features need at least one column (k >= 1)")
    check_finite(values, "features")
    if values.size and (values.min() < -FEATURE_ATOL or values.max() > 1 + FEATURE_ATOL):
        raise ValueError(
            f"features must lie in [0, 1] (found values in [{values.min():.6g}, "
            f"{values.max():.6g}]); {fix}"
        )
    if row_norms_sq.size and row_norms_sq.max() > (1 + FEATURE_ATOL) ** 2:
        row = int(np.argmax(row_norms_sq))
        norm = np.sqrt(row_norms_sq[row])
        if state_action:
            raise ValueError(
                f"feature vectors must have ||phi(s, a)||_2 <= 1, but state {row // n_actions}, "
                f"action {row % n_actions} has norm {norm:.6g}; {fix}"
            )
        raise ValueError(
            f"feature vectors must have ||phi(s)||_2 <= 1, but state {row} has norm "
            f"{norm:.6g}; {fix}"
        )
    if sp.issparse(result):
        for array in (result.data, result.indices, result.indptr):
            array.setflags(write=False)
    return result, state_action


def normalize_features(features: npt.ArrayLike | sp.spmatrix | sp.sparray) -> Features:
    """Map arbitrary finite features into Abbeel & Ng's range: ``[0, 1]`` and ``||phi(s)||_2 <= 1``.

    Each column is min-max scaled to ``[0, 1]`` (a constant column becomes 0; for sparse input the
    minimum is taken as 0 when the column is non-negative, so sparsity is kept), then the whole
    matrix is divided by the largest row norm if that exceeds 1. Both steps are affine per feature
    and one common scale, so any reward linear in the old features stays linear in the new ones,
    up to an additive constant (which changes no optimal policy).

    Rows may be states ``(S, k)`` or state-action pairs ``(S * A, k)``; a dense ``(S, A, k)``
    array of state-action features is normalised over all its ``S * A`` rows and keeps its shape.

    Args:
        features: the raw features, dense or scipy sparse.

    Returns:
        The normalised features, of the input's shape (sparse stays sparse).

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> ap.normalize_features(np.array([[0.0, 10.0], [4.0, 20.0]]))
        array([[0.        , 0.        ],
               [0.70710678, 0.70710678]])
    """
    if sp.issparse(features):
        check_real_dtype(features, "features")
        matrix = sp.csr_matrix(features, dtype=np.float64, copy=True)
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
    dense = as_real_array(features, "features", copy=True)
    if dense.ndim == 3:
        flat = normalize_features(dense.reshape(-1, dense.shape[2]))
        return np.asarray(flat).reshape(dense.shape)
    if dense.ndim != 2:
        raise ValueError(
            f"features must have shape (S, k), (S * A, k) or (S, A, k), got {dense.shape}"
        )
    check_finite(dense, "features")
    low, high = dense.min(axis=0), dense.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    scaled = (dense - low) / span
    largest = float(np.sqrt((scaled**2).sum(axis=1)).max()) if scaled.size else 0.0
    return scaled / largest if largest > 1 else scaled
