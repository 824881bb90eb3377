"""Moves on a square grid with walls at the border: the transitions gridworld and objectworld share.

A ``size x size`` grid has state ``s = row * size + col`` with row 0 at the top. A *move* is a
``(row, col)`` offset; one that would leave the grid leaves the agent in place. Each world names
its own actions (their order and number differ) and says, per action, how likely each move is;
:func:`grid_transitions` turns that into the stacked ``(S * A, S)`` transition matrix.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp


def move_outcomes(size: int, moves: npt.ArrayLike) -> np.ndarray:
    """``outcome[m, s]``: the cell reached from ``s`` by move ``m`` (walls keep the agent in place).

    Example:
        >>> from apprenticeship.worlds.grid import move_outcomes
        >>> move_outcomes(2, [[0, 1], [1, 0]])  # east, south on a 2 x 2 grid
        array([[1, 1, 3, 3],
               [2, 3, 2, 3]])
    """
    offsets = np.asarray(moves, dtype=np.int64)
    rows, cols = np.divmod(np.arange(size * size, dtype=np.int64), size)
    return np.stack(
        [
            np.clip(rows + dr, 0, size - 1) * size + np.clip(cols + dc, 0, size - 1)
            for dr, dc in offsets
        ]
    )


def grid_transitions(
    size: int, moves: npt.ArrayLike, move_probabilities: np.ndarray
) -> sp.csr_matrix:
    """The stacked ``(S * A, S)`` CSR transitions of a grid (row ``s * A + a``).

    Args:
        size: the side of the grid.
        moves: the ``(M, 2)`` row and column offsets of the moves.
        move_probabilities: ``(A, M)``: the chance that choosing action ``a`` results in move
            ``m``; each row sums to 1.

    Returns:
        The transitions; moves blocked by a wall add their probability to staying in place
        (duplicate entries are summed by the constructor).

    Example:
        >>> import numpy as np
        >>> from apprenticeship.worlds.grid import grid_transitions
        >>> grid_transitions(1, [[0, 1]], np.ones((1, 1))).toarray()  # one cell: always stay
        array([[1.]])
    """
    n_states = size * size
    n_actions, n_moves = move_probabilities.shape
    outcome = move_outcomes(size, moves)
    shape = (n_states, n_actions, n_moves)
    row_index = np.broadcast_to(
        np.arange(n_states * n_actions, dtype=np.int64).reshape(n_states, n_actions, 1), shape
    )
    column_index = np.broadcast_to(outcome.T[:, None, :], shape)
    values = np.broadcast_to(move_probabilities[None, :, :], shape)
    keep = values.ravel() > 0
    return sp.csr_matrix(
        (values.ravel()[keep], (row_index.ravel()[keep], column_index.ravel()[keep])),
        shape=(n_states * n_actions, n_states),
    )
