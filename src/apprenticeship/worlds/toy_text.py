"""Tabular models of Gymnasium's toy-text environments (FrozenLake, CliffWalking, Taxi).

These environments expose their exact dynamics as ``env.unwrapped.P[s][a] = [(probability,
next_state, reward, done), ...]`` and their start distribution as
``env.unwrapped.initial_state_distrib``. Gymnasium itself is not imported here: any object with
that structure works.

**Terminal states.** A state is terminal when some transition enters it with ``done = True``
(FrozenLake's holes and goal, CliffWalking's goal, Taxi's drop-off states). The model has no
notion of episode end, so terminal states are made absorbing, in one of two ways:

* ``terminal="absorbing"`` (default): every action in a terminal state loops back to it. Its
  features keep accruing every step, as in an infinite-horizon MDP.
* ``terminal="sink"``: one extra state (index ``S``, all-zero features, absorbing) is added and
  every terminal state moves to it. A terminal state then counts exactly once, which matches
  the feature sums of recorded Gymnasium episodes that end at ``terminated``.

In Taxi a few unreachable states enter drop-off states with ``done = False``; since being
terminal is a property of the state here, those transitions end in the absorbing state too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import check_gamma
from apprenticeship.tabular.mdp import TabularMDP

TerminalMode = Literal["absorbing", "sink"]


def from_gymnasium(
    env: Any,
    features: npt.ArrayLike | sp.spmatrix | Callable[[np.ndarray], npt.ArrayLike] | None = None,
    *,
    gamma: float = 0.99,
    terminal: TerminalMode = "absorbing",
) -> TabularMDP:
    """Build a :class:`TabularMDP` from a toy-text environment's ``env.unwrapped.P``.

    Args:
        env: a Gymnasium environment (wrapped or not) with ``unwrapped.P``.
        features: ``(S, k)`` features, a callable mapping the state indices ``0..S-1`` to them,
            or ``None`` for one-hot state indicators (sparse identity).
        gamma: the discount factor.
        terminal: how terminal states are made absorbing (see the module docstring).

    Example:
        >>> import gymnasium as gym
        >>> import apprenticeship as ap
        >>> mdp = ap.from_gymnasium(gym.make("FrozenLake-v1"))
        >>> mdp.n_states, mdp.n_actions, mdp.n_features
        (16, 4, 16)
    """
    gamma = check_gamma(gamma)
    if terminal not in ("absorbing", "sink"):
        raise ValueError(f"terminal must be 'absorbing' or 'sink', got {terminal!r}")
    model = getattr(getattr(env, "unwrapped", env), "P", None)
    if not isinstance(model, dict) or not model:
        raise ValueError(
            "from_gymnasium needs a toy-text environment exposing env.unwrapped.P (a dict "
            "state -> action -> [(probability, next_state, reward, done), ...]), such as "
            "FrozenLake-v1, CliffWalking-v1 or Taxi-v3"
        )
    n_states, n_actions, row_index, col_index, probabilities, terminal_mask = _read_model(model)
    total_states = n_states + (1 if terminal == "sink" else 0)
    # Drop the recorded dynamics out of terminal states and replace them with absorption.
    keep = ~terminal_mask[row_index // n_actions]
    absorbing = np.flatnonzero(terminal_mask)
    target = absorbing if terminal == "absorbing" else np.full(absorbing.size, n_states)
    sink_rows = np.arange(n_actions) + n_states * n_actions if terminal == "sink" else np.empty(0)
    row_index = np.concatenate(
        [
            row_index[keep],
            (absorbing[:, None] * n_actions + np.arange(n_actions)).ravel(),
            sink_rows,
        ]
    ).astype(np.int64)
    col_index = np.concatenate(
        [col_index[keep], np.repeat(target, n_actions), np.full(sink_rows.size, n_states)]
    ).astype(np.int64)
    probabilities = np.concatenate(
        [probabilities[keep], np.ones(absorbing.size * n_actions + sink_rows.size)]
    )
    transitions = sp.csr_matrix(
        (probabilities, (row_index, col_index)), shape=(total_states * n_actions, total_states)
    )
    initial = np.zeros(total_states)
    start = getattr(getattr(env, "unwrapped", env), "initial_state_distrib", None)
    if start is None:
        raise ValueError("the environment has no unwrapped.initial_state_distrib to use as D")
    initial[:n_states] = np.asarray(start, dtype=np.float64)
    return TabularMDP(
        transitions,
        features=_toy_text_features(features, n_states, total_states),
        initial=initial,
        gamma=gamma,
    )


def _read_model(
    model: dict[int, Any],
) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``S``, ``A``, the recorded ``(row, column, probability)`` entries and the terminal mask."""
    n_states = len(model)
    if sorted(model) != list(range(n_states)):
        raise ValueError("env.unwrapped.P must have the states 0..S-1 as keys")
    n_actions = len(model[0])
    rows: list[int] = []
    cols: list[int] = []
    values: list[float] = []
    terminal_states: set[int] = set()
    for state in range(n_states):
        actions = model[state]
        if sorted(actions) != list(range(n_actions)):
            raise ValueError(f"state {state} does not have the actions 0..{n_actions - 1}")
        for action in range(n_actions):
            for probability, next_state, _reward, done in actions[action]:
                rows.append(state * n_actions + action)
                cols.append(int(next_state))
                values.append(float(probability))
                if done:
                    terminal_states.add(int(next_state))
    terminal_mask = np.zeros(n_states, dtype=bool)
    terminal_mask[sorted(terminal_states)] = True
    return (
        n_states,
        n_actions,
        np.asarray(rows, dtype=np.int64),
        np.asarray(cols, dtype=np.int64),
        np.asarray(values),
        terminal_mask,
    )


def _toy_text_features(
    features: npt.ArrayLike | sp.spmatrix | Callable[[np.ndarray], npt.ArrayLike] | None,
    n_states: int,
    total_states: int,
) -> np.ndarray | sp.csr_matrix:
    """One-hot by default; a callable is applied to the state indices; a sink row is all zero."""
    if features is None:
        return sp.eye(total_states, n_states, format="csr")
    if callable(features) and not sp.issparse(features):
        features = features(np.arange(n_states))
    if sp.issparse(features):
        matrix = sp.csr_matrix(features, dtype=np.float64)
        if matrix.shape[0] != n_states:
            raise ValueError(
                f"features need {n_states} rows (one per state), got {matrix.shape[0]}"
            )
        padding = sp.csr_matrix((total_states - n_states, matrix.shape[1]))
        return sp.csr_matrix(sp.vstack([matrix, padding]))
    dense = np.asarray(features, dtype=np.float64)
    if dense.ndim != 2 or dense.shape[0] != n_states:
        raise ValueError(f"features must have shape ({n_states}, k), got {dense.shape}")
    return np.vstack([dense, np.zeros((total_states - n_states, dense.shape[1]))])
