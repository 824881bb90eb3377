"""The stacked transition layout of a tabular MDP: conversion, validation and policy matrices.

Transitions are stored once, as a single ``(S * A) x S`` CSR matrix whose row ``s * A + a`` is
``P(. | s, a)`` (state-major). :func:`as_stacked_transitions` converts every accepted input
(dense ``(A, S, S)``, one sparse ``(S, S)`` matrix per action, or the stacked sparse matrix
itself) to that layout and validates it: finite, non-negative, rows summing to 1 within
:data:`apprenticeship._validation.PROBABILITY_ATOL` (then rescaled to sum to 1 exactly), in
O(nnz) time and memory. :func:`average_over_actions` is the one home of the policy transition
matrix ``P_pi = sum_a pi(a | .) P(. | ., a)``; :class:`ScaledPolicyMatrix` holds ``c P_pi`` of a
deterministic policy for the planners' sweeps, rewriting only the rows whose action changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import (
    as_real_array,
    check_finite,
    check_probability_rows,
    check_real_dtype,
)

__all__ = [
    "ScaledPolicyMatrix",
    "as_stacked_transitions",
    "average_over_actions",
    "state_action_selector",
]


# ---------------------------------------------------------------------- policy matrices
def state_action_selector(weights: np.ndarray) -> sp.csr_matrix:
    """The ``S x (S * A)`` CSR matrix with ``weights[s, a]`` at row ``s``, column ``s * A + a``.

    Multiplying the stacked ``(S * A) x S`` transitions by it averages each state's rows; with
    ``weights`` all ones it sums a flat state-action vector per state (LPAL's flow constraints).

    Example:
        >>> import numpy as np
        >>> from apprenticeship.tabular.transitions import state_action_selector
        >>> state_action_selector(np.array([[0.25, 0.75], [1.0, 0.0]])).toarray()
        array([[0.25, 0.75, 0.  , 0.  ],
               [0.  , 0.  , 1.  , 0.  ]])
    """
    n_states, n_actions = weights.shape
    size = n_states * n_actions
    return sp.csr_matrix(
        (
            weights.ravel(),
            np.arange(size, dtype=np.int64),
            np.arange(0, size + 1, n_actions, dtype=np.int64),
        ),
        shape=(n_states, size),
    )


def average_over_actions(stacked: sp.csr_matrix, probabilities: np.ndarray) -> sp.csr_matrix:
    """``M_pi(s, s2) = sum_a pi(a | s) M(s2 | s, a)`` for a state-major ``(S * A) x S`` ``M``.

    The one home of the policy transition matrix: with the model's transitions it is ``P_pi``
    (:meth:`apprenticeship.tabular.mdp.TabularMDP.policy_transition_matrix`); the soft planners also
    apply it to tilted transitions. Explicit zeros are dropped.

    Args:
        stacked: the ``(S * A) x S`` CSR matrix, row ``s * A + a``.
        probabilities: ``pi(a | s)``, shape ``(S, A)``.

    Returns:
        ``M_pi``, an ``S x S`` CSR matrix.
    """
    matrix = (state_action_selector(probabilities) @ stacked).tocsr()
    matrix.eliminate_zeros()
    return matrix


class ScaledPolicyMatrix:
    """``scale * P_pi`` of a deterministic policy, updated in place when states change action.

    Kept in preallocated arrays.

    Row ``s`` holds row ``s * A + actions[s]`` of the stacked ``(S * A) x S`` matrix, times
    ``scale`` (the planners fold the discount in: ``gamma P_pi``). Each state owns a slot as
    wide as its longest action row, the shorter rows padded with explicit zeros in column
    ``s``, so :meth:`set_actions` rewrites the changed states' slots only: O(their entries)
    instead of an O(nnz) row gather per policy. :attr:`matrix` is the CSR view of the slots,
    for mat-vecs (its explicit zeros make it unfit for factorising: use
    :meth:`apprenticeship.tabular.mdp.TabularMDP.transitions_for_actions` for that).

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.tabular.transitions import ScaledPolicyMatrix
        >>> mdp = ap.random_mdp(4, 2, 2, seed=0)
        >>> held = ScaledPolicyMatrix(mdp.transitions, 2, np.zeros(4, dtype=int), scale=0.5)
        >>> held.set_actions(np.array([1, 0, 1, 0]))
        >>> plain = 0.5 * mdp.transitions_for_actions([1, 0, 1, 0]).toarray()
        >>> bool(np.array_equal(held.matrix.toarray(), plain))
        True
    """

    def __init__(
        self, stacked: sp.csr_matrix, n_actions: int, actions: np.ndarray, scale: float = 1.0
    ) -> None:
        n_states = stacked.shape[1]
        self._stacked = stacked
        self._n_actions = n_actions
        self._scale = scale
        self._row_starts = stacked.indptr[:-1]
        self._row_lengths = np.diff(stacked.indptr)
        lengths = self._row_lengths.reshape(n_states, n_actions)
        widths = lengths[:, 0].copy()  # the longest row per state, column by column (fast)
        for action in range(1, n_actions):
            np.maximum(widths, lengths[:, action], out=widths)
        # Whether every action's row of a state is as long as its slot (no padding ever).
        self._rows_fill_slots = bool((lengths == widths[:, None]).all())
        indptr = np.zeros(n_states + 1, dtype=stacked.indptr.dtype)
        np.cumsum(widths, out=indptr[1:])
        self._slot_widths = widths
        self._slot_starts = indptr[:-1]
        self._indices = np.empty(int(indptr[-1]), dtype=stacked.indices.dtype)
        self._data = np.empty(int(indptr[-1]))
        self._actions = np.array(actions, dtype=np.int64)
        self._write(np.arange(n_states))
        self.matrix = sp.csr_matrix(
            (self._data, self._indices, indptr), shape=(n_states, n_states), copy=False
        )

    @property
    def actions(self) -> np.ndarray:
        """The policy's actions, shape ``(S,)`` (a copy)."""
        return self._actions.copy()

    def set_actions(self, actions: np.ndarray, changed: np.ndarray | None = None) -> None:
        """Switch to ``actions``; ``changed`` lists the states whose action differs, if known."""
        if changed is None:
            changed = np.flatnonzero(actions != self._actions)
        if changed.size:
            self._actions[changed] = actions[changed]
            self._write(changed)

    def _write(self, states: np.ndarray) -> None:
        """Copy the chosen rows of ``states`` (sorted) into their slots, padding with zeros."""
        rows = states * self._n_actions + self._actions[states]
        scale = self._scale
        if self._rows_fill_slots and states.size == self._slot_widths.size:
            chosen = self._stacked[rows]  # scipy's compiled row gather: the same layout
            np.copyto(self._indices, chosen.indices)
            np.multiply(chosen.data, scale, out=self._data)
            return
        widths = self._slot_widths[states]
        ends = np.cumsum(widths)
        # Entry j of the k-th slot: slot position slot_start + j, row position row_start + j.
        within_shift = np.repeat(ends - widths, widths)
        entry = np.arange(int(ends[-1]) if ends.size else 0)
        destination = entry + np.repeat(self._slot_starts[states], widths) - within_shift
        source = entry + np.repeat(self._row_starts[rows], widths) - within_shift
        if self._rows_fill_slots:
            self._indices[destination] = self._stacked.indices[source]
            self._data[destination] = scale * self._stacked.data[source]
            return
        padding = entry - within_shift >= np.repeat(self._row_lengths[rows], widths)
        source[padding] = 0
        self._indices[destination] = np.where(
            padding, np.repeat(states, widths), self._stacked.indices[source]
        )
        self._data[destination] = np.where(padding, 0.0, scale * self._stacked.data[source])


# ---------------------------------------------------------------------- conversion
def as_stacked_transitions(
    transitions: npt.ArrayLike | Sequence[Any] | sp.spmatrix | sp.sparray,
) -> tuple[sp.csr_matrix, int]:
    """Convert any accepted transition format to the validated state-major stacked CSR.

    Args:
        transitions: a dense ``(A, S, S)`` array (``transitions[a, s, s2] = P(s2 | s, a)``), a
            sequence of ``A`` sparse ``(S, S)`` matrices, or one sparse ``(S * A, S)`` matrix
            with row ``s * A + a``.

    Returns:
        ``(stacked, n_actions)``: the ``(S * A) x S`` CSR matrix and ``A``.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.tabular.transitions import as_stacked_transitions
        >>> stacked, n_actions = as_stacked_transitions(np.full((2, 3, 3), 1 / 3))
        >>> stacked.shape, n_actions
        ((6, 3), 2)
    """
    if sp.issparse(transitions):
        check_real_dtype(transitions, "transitions")
        # A copy: validation normalises in place, and the caller's matrix must stay theirs.
        stacked = sp.csr_matrix(transitions, dtype=np.float64, copy=True)
        n_rows, n_states = stacked.shape
        if n_states == 0 or n_rows % n_states != 0:
            raise ValueError(
                f"a single sparse transition matrix must have shape (S * A, S), got "
                f"{stacked.shape}; or pass a sequence of A sparse (S, S) matrices"
            )
        n_actions = n_rows // n_states
    elif isinstance(transitions, Sequence) and transitions and sp.issparse(transitions[0]):
        for action, matrix in enumerate(transitions):
            if not sp.issparse(matrix):
                raise ValueError(
                    f"transitions[{action}] is a {type(matrix).__name__}, but transitions[0] is "
                    "sparse; pass every action's matrix as scipy sparse (or one dense (A, S, S))"
                )
            check_real_dtype(matrix, f"transition matrix of action {action}")
        per_action = [sp.csr_matrix(matrix, dtype=np.float64, copy=True) for matrix in transitions]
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
        dense = as_real_array(transitions, "transitions")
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
    for array in (stacked.data, stacked.indices, stacked.indptr):
        array.setflags(write=False)  # the validated model's transitions are frozen
