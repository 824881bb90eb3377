"""The highway of Abbeel & Ng (2004, Sec. 4.2) as an exact, discretised tabular model.

**Road.** Five lateral positions: ``0`` off-road left, ``1`` left lane, ``2`` middle lane, ``3``
right lane, ``4`` off-road right. Other cars drive in the three lanes only.

**Cars.** Each lane holds at most one car in view, at a relative position ``rel = own - other``
in cells, from ``-7`` (seven cells ahead) to ``+2`` (two cells behind); ``rel = 0`` is a
collision when the own car is in that lane. The own car is faster than every other car, so each
step every car moves one cell back (``rel += 1``); a car at ``+2`` leaves the view. A lane with no
car in view gets a new car at ``-7`` with probability ``spawn_probability`` each step, lanes
independently. Collisions do not stop anyone (the nasty styles may hit many cars).

**Actions.** ``0`` steer to the left lane, ``1`` to the middle lane, ``2`` to the right lane,
``3`` drive off-road left, ``4`` off-road right. Steering is smooth: the car moves one lateral
position per step toward its target.

**Features** (``k = 15``): five indicators of the lateral position, then ten indicators of the
relative position ``-7 .. +2`` of the car in the own lane (all zero when there is none or when
off-road); the collision feature is ``rel = 0`` (index 12). An indicator of each kind can be on at
once, so both are scaled by ``1 / sqrt(2)`` to keep ``||phi(s)||_2 <= 1``;
:data:`FEATURE_SCALE` undoes it.

**State.** ``(position, lane_1, lane_2, lane_3)`` with each lane code ``0..9`` for
``rel = -7..2`` and ``10`` for no car: ``5 * 11^3 = 6655`` states, index
``((position * 11 + lane_1) * 11 + lane_2) * 11 + lane_3``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship.tabular.mdp import TabularMDP

N_POSITIONS = 5
N_LANES = 3
NO_CAR = 10
N_CODES = 11
N_STATES = N_POSITIONS * N_CODES**N_LANES
N_ACTIONS = 5
REL_MIN, REL_MAX = -7, 2
#: Lateral target of each action.
ACTION_TARGETS = np.array([1, 2, 3, 0, 4])
ACTION_NAMES = ("left lane", "middle lane", "right lane", "off-road left", "off-road right")
POSITION_NAMES = ("off-road left", "left lane", "middle lane", "right lane", "off-road right")
N_FEATURES = 15
#: Index of the collision feature (relative position 0 in the own lane).
COLLISION = N_POSITIONS + (0 - REL_MIN)
#: Multiply scaled features by this to get 0/1 indicators (time fractions, after (1 - gamma)).
FEATURE_SCALE = math.sqrt(2.0)


def encode(position: npt.ArrayLike, lanes: npt.ArrayLike) -> np.ndarray:
    """State indices from positions ``(n,)`` and lane codes ``(n, 3)``."""
    codes = np.asarray(lanes, dtype=np.int64).reshape(-1, N_LANES)
    index = np.asarray(position, dtype=np.int64).reshape(-1)
    for lane in range(N_LANES):
        index = index * N_CODES + codes[:, lane]
    return index


def decode(states: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(n,)`` and lane codes ``(n, 3)`` of state indices."""
    remaining = np.asarray(states, dtype=np.int64).reshape(-1).copy()
    lanes = np.empty((remaining.size, N_LANES), dtype=np.int64)
    for lane in range(N_LANES - 1, -1, -1):
        remaining, lanes[:, lane] = np.divmod(remaining, N_CODES)
    return remaining, lanes


def highway_features() -> sp.csr_matrix:
    """The ``(6655, 15)`` feature matrix described in the module docstring."""
    position, lanes = decode(np.arange(N_STATES))
    rows = [np.arange(N_STATES)]
    cols = [position]
    on_road = (position >= 1) & (position <= N_LANES)
    own_code = np.where(on_road, lanes[np.arange(N_STATES), np.clip(position - 1, 0, 2)], NO_CAR)
    has_car = own_code != NO_CAR
    rows.append(np.flatnonzero(has_car))
    cols.append(N_POSITIONS + own_code[has_car])
    row_index, col_index = np.concatenate(rows), np.concatenate(cols)
    values = np.full(row_index.size, 1.0 / FEATURE_SCALE)
    return sp.csr_matrix((values, (row_index, col_index)), shape=(N_STATES, N_FEATURES))


def highway_mdp(
    *,
    spawn_probability: float = 0.2,
    gamma: float = 0.99,
    initial: npt.ArrayLike | None = None,
) -> TabularMDP:
    """The exact highway model (see the module docstring).

    ``initial`` defaults to :func:`start_distribution` (middle lane, stationary traffic).

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.highway_mdp()
        >>> mdp.n_states, mdp.n_actions, mdp.n_features
        (6655, 5, 15)
    """
    if not 0.0 < spawn_probability <= 1.0:
        raise ValueError(f"spawn_probability must lie in (0, 1], got {spawn_probability}")
    position, lanes = decode(np.arange(N_STATES))
    # Per lane: the possible next codes and their probabilities (two outcomes when empty).
    advanced = np.where(lanes == NO_CAR, NO_CAR, lanes + 1)
    advanced = np.where(advanced > REL_MAX - REL_MIN, NO_CAR, advanced)
    empty = lanes == NO_CAR
    outcome_codes = np.stack([np.where(empty, 0, advanced), np.where(empty, NO_CAR, advanced)], -1)
    outcome_probability = np.stack(
        [np.where(empty, spawn_probability, 1.0), np.where(empty, 1.0 - spawn_probability, 0.0)], -1
    )
    rows, cols, values = [], [], []
    for action in range(N_ACTIONS):
        target = ACTION_TARGETS[action]
        new_position = position + np.sign(target - position)
        for choice in np.ndindex(2, 2, 2):
            codes = np.stack([outcome_codes[:, lane, choice[lane]] for lane in range(N_LANES)], 1)
            probability = np.prod(
                [outcome_probability[:, lane, choice[lane]] for lane in range(N_LANES)], axis=0
            )
            keep = probability > 0
            rows.append(np.flatnonzero(keep) * N_ACTIONS + action)
            cols.append(encode(new_position[keep], codes[keep]))
            values.append(probability[keep])
    transitions = sp.csr_matrix(
        (np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
        shape=(N_STATES * N_ACTIONS, N_STATES),
    )
    start = start_distribution(spawn_probability) if initial is None else initial
    return TabularMDP(transitions, highway_features(), start, gamma)


def lane_code_distribution(spawn_probability: float) -> np.ndarray:
    """The stationary distribution of one lane's code (the lane's Markov chain)."""
    chain = np.zeros((N_CODES, N_CODES))
    for code in range(NO_CAR):
        chain[code, code + 1 if code + 1 < NO_CAR else NO_CAR] = 1.0
    chain[NO_CAR, 0] = spawn_probability
    chain[NO_CAR, NO_CAR] = 1.0 - spawn_probability
    values, vectors = np.linalg.eig(chain.T)
    stationary = np.real(vectors[:, np.argmin(np.abs(values - 1.0))])
    return np.asarray(stationary / stationary.sum())


def start_distribution(spawn_probability: float = 0.2, position: int = 2) -> np.ndarray:
    """Own car at ``position`` (default the middle lane), lanes drawn from their stationary law."""
    lane = lane_code_distribution(spawn_probability)
    joint = np.einsum("i,j,k->ijk", lane, lane, lane).ravel()
    distribution = np.zeros(N_STATES)
    distribution[position * N_CODES**N_LANES : (position + 1) * N_CODES**N_LANES] = joint
    return distribution
