"""Levine, Popovic & Koltun's objectworld (NIPS 2011), a benchmark whose true reward is nonlinear.

**Layout.** ``size x size`` cells (default 32), state ``s = row * size + col`` with row 0 at the
top. Each cell independently holds an object with probability ``placement_probability`` (default
0.05). Every object has an *outer* and an *inner* colour, each drawn uniformly from
``n_colours`` colours (default 2), numbered from 0 here: the paper's "colour 1" is colour 0 and its
"colour 2" is colour 1. Colours beyond the first two only act as distractors. The random draws,
in order: one uniform number per cell (an object where it is below ``placement_probability``),
then the outer colours of all objects, then their inner colours, so one ``seed`` fixes the layout.

**Actions.** ``0 = stay, 1 = up (row - 1), 2 = down (row + 1), 3 = left (col - 1), 4 = right
(col + 1)``. The chosen action happens with probability ``success_probability`` (default 0.7);
otherwise one of the other four happens, each with probability ``(1 - success_probability) / 4``.
A move into the border wall leaves the agent in place. ``gamma = 0.9``; ``D`` is uniform.

**Distance.** Distances are Euclidean between cell centres, and "within distance ``d``" means
*strictly* closer than ``d``, as in the authors' released code (``objectworldfeatures.m`` tests
``distance < d``): so "within distance 1" is "on the cell itself" and "within distance 2" is the
3 x 3 block around the cell. With no object of some colour, nothing is within any distance of it.

**Features** (the paper's "discrete" set). For each kind (inner, outer), each colour ``c`` and each
``d = 1, ..., size``, the indicator "an object whose inner (outer) colour is ``c`` lies within
distance ``d``": ``k = 2 * n_colours * size`` features, at column
``(kind * n_colours + c) * size + (d - 1)`` with ``kind`` 0 for inner and 1 for outer (see
:meth:`Objectworld.feature_index`). The released code uses ``d = 1, ..., size - 1``; the extra
``d = size`` column is nearly always 1. The indicators are divided by ``sqrt(k)``, so every entry
lies in ``[0, 1 / sqrt(k)]`` and every row has ``||phi(s)||_2 <= 1`` as :class:`TabularMDP`
requires; :meth:`Objectworld.indicators` gives the 0/1 matrix back. The features are stored dense
(``S x k`` float64: 1 MiB at the default size), since most indicators are 1.

**True reward** (Sec. 5 of the paper, the released code's default reward tree, which tests the
*outer* colour): ``+1`` in cells within distance 3 of outer colour 0 *and* within distance 2 of
outer colour 1; ``-1`` in cells within distance 3 of outer colour 0 only; ``0`` elsewhere. It is a
logical function of two features, not a linear one, and is returned as a state reward vector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy import ndimage

from apprenticeship._validation import as_generator, check_positive_int, check_real
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.type_aliases import SeedLike
from apprenticeship.worlds.grid import grid_transitions

STAY, UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3, 4
#: Row and column offsets of the five moves, indexed by action.
MOVES = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]])

#: Feature kinds, the first index of :meth:`Objectworld.feature_index`.
INNER, OUTER = 0, 1

#: The true reward's two distance thresholds (Levine et al. 2011): outer colour 0 within 3,
#: outer colour 1 within 2.
REWARD_DISTANCES = (3, 2)


@dataclass(frozen=True, repr=False)
class Objectworld:
    """An objectworld instance: the model, its true reward and its object layout.

    Attributes:
        mdp: the :class:`TabularMDP` (5 actions, distance-indicator features, uniform ``D``).
        true_reward: the published true state reward, shape ``(S,)``, values in ``{-1, 0, 1}``.
            Pass it to the planners as ``ap.StateRewards(world.true_reward)``: a bare array is
            ambiguous when ``S == k`` (e.g. ``size = 8`` with 2 colours).
        object_states: the state (cell) index of every object, increasing, shape ``(M,)``.
        inner_colours: the inner colour of every object, shape ``(M,)``, in ``[0, n_colours)``.
        outer_colours: the outer colour of every object, shape ``(M,)``, in ``[0, n_colours)``.
        size: the side of the grid.
        n_colours: the number of colours.

    The arrays are stored read-only; the constructor checks that they agree with each other and
    with ``mdp``. Build instances with :func:`objectworld`.
    """

    mdp: TabularMDP
    true_reward: np.ndarray
    object_states: np.ndarray
    inner_colours: np.ndarray
    outer_colours: np.ndarray
    size: int
    n_colours: int

    def __post_init__(self) -> None:
        size = check_positive_int(self.size, "size")
        n_colours = check_positive_int(self.n_colours, "n_colours", minimum=2)
        n_states = size * size
        if not isinstance(self.mdp, TabularMDP):
            raise ValueError(f"mdp must be a TabularMDP, got {type(self.mdp).__name__}")
        if (self.mdp.n_states, self.mdp.n_actions) != (n_states, len(MOVES)):
            raise ValueError(
                f"mdp has {self.mdp.n_states} states and {self.mdp.n_actions} actions, but a "
                f"{size} x {size} objectworld needs {n_states} states and {len(MOVES)} actions"
            )
        reward = np.array(self.true_reward, dtype=np.float64)
        if reward.shape != (n_states,) or not np.isfinite(reward).all():
            raise ValueError(
                f"true_reward must be {n_states} finite numbers (one per cell), got shape "
                f"{reward.shape}"
            )
        states = _as_index_array(self.object_states, "object_states", n_states)
        if (np.diff(states) <= 0).any():
            raise ValueError("object_states must be strictly increasing (one object per cell)")
        colours = []
        for name in ("inner_colours", "outer_colours"):
            values = _as_index_array(getattr(self, name), name, n_colours)
            if values.shape != states.shape:
                raise ValueError(
                    f"{name} has {values.shape[0]} entries but there are {states.shape[0]} "
                    "objects; give one colour per object"
                )
            colours.append(values)
        for name, array in zip(
            ("true_reward", "object_states", "inner_colours", "outer_colours"),
            (reward, states, *colours),
            strict=True,
        ):
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "n_colours", n_colours)

    @property
    def n_objects(self) -> int:
        """The number of objects ``M``."""
        return int(self.object_states.shape[0])

    @property
    def object_positions(self) -> np.ndarray:
        """``(row, col)`` of every object, shape ``(M, 2)``."""
        return np.stack(np.divmod(self.object_states, self.size), axis=1)

    @property
    def feature_scale(self) -> float:
        """The factor ``1 / sqrt(k)`` applied to the 0/1 indicators to form ``mdp.features``."""
        return 1.0 / math.sqrt(self.mdp.n_features)

    def indicators(self) -> np.ndarray:
        """The unscaled 0/1 distance indicators, a boolean ``(S, k)`` array."""
        return np.asarray(self.mdp.features) > 0

    def feature_index(self, colour: int, distance: int, *, outer: bool) -> int:
        """The column of the indicator "an object of this inner/outer colour within ``distance``".

        Args:
            colour: the colour, in ``[0, n_colours)``.
            distance: the distance ``d``, in ``[1, size]``.
            outer: True for the outer colour, False for the inner colour.

        Example:
            >>> from apprenticeship.worlds.objectworld import objectworld
            >>> world = objectworld(8, seed=0)
            >>> world.feature_index(0, 1, outer=False), world.feature_index(1, 3, outer=True)
            (0, 26)
        """
        if not 0 <= colour < self.n_colours:
            raise ValueError(f"colour must lie in [0, {self.n_colours}), got {colour}")
        if not 1 <= distance <= self.size:
            raise ValueError(f"distance must lie in [1, {self.size}], got {distance}")
        kind = OUTER if outer else INNER
        return (kind * self.n_colours + colour) * self.size + (distance - 1)

    def __repr__(self) -> str:
        return (
            f"Objectworld(size={self.size}, n_colours={self.n_colours}, "
            f"n_objects={self.n_objects}, n_features={self.mdp.n_features})"
        )


def objectworld(
    size: int = 32,
    *,
    n_colours: int = 2,
    placement_probability: float = 0.05,
    success_probability: float = 0.7,
    gamma: float = 0.9,
    seed: SeedLike = None,
) -> Objectworld:
    """Build a random objectworld and its true reward (see the module docstring).

    Building is vectorised: one Euclidean distance transform per colour.

    Args:
        size: the side ``N`` of the ``N x N`` grid.
        n_colours: the number of colours, at least 2 (the true reward uses colours 0 and 1).
        placement_probability: the chance that a cell holds an object, in ``[0, 1]``.
        success_probability: the chance that the chosen action happens, in ``[0, 1]``.
        gamma: the discount factor.
        seed: an int or a ``numpy.random.Generator``; the same seed gives the same layout.

    Example:
        >>> from apprenticeship.worlds.objectworld import objectworld
        >>> world = objectworld(seed=0)
        >>> world.mdp.n_states, world.mdp.n_actions, world.mdp.n_features
        (1024, 5, 128)
        >>> sorted(set(world.true_reward.tolist())) <= [-1.0, 0.0, 1.0]
        True
    """
    size = check_positive_int(size, "size")
    try:
        n_colours = check_positive_int(n_colours, "n_colours", minimum=2)
    except ValueError as error:
        raise ValueError(
            f"{error}; the true reward is defined by colours 0 and 1 (extra colours are "
            "distractors)"
        ) from error
    placement_probability = check_real(
        placement_probability,
        "placement_probability",
        minimum=0,
        maximum=1,
        wording="a probability in [0, 1]",
    )
    success_probability = check_real(
        success_probability,
        "success_probability",
        minimum=0,
        maximum=1,
        wording="a probability in [0, 1]",
    )
    rng = as_generator(seed)
    n_states = size * size
    object_states = np.flatnonzero(rng.random(n_states) < placement_probability)
    outer_colours = rng.integers(0, n_colours, size=object_states.shape[0])
    inner_colours = rng.integers(0, n_colours, size=object_states.shape[0])

    features, true_reward = _features_and_reward(
        size, object_states, inner_colours, outer_colours, n_colours
    )
    mdp = TabularMDP(
        _transitions(size, success_probability),
        features=features,
        initial=np.full(n_states, 1.0 / n_states),
        gamma=gamma,
    )
    return Objectworld(
        mdp=mdp,
        true_reward=true_reward,
        object_states=object_states,
        inner_colours=inner_colours,
        outer_colours=outer_colours,
        size=size,
        n_colours=n_colours,
    )


def _features_and_reward(
    size: int,
    object_states: np.ndarray,
    inner_colours: np.ndarray,
    outer_colours: np.ndarray,
    n_colours: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The scaled distance-indicator features ``(S, k)`` and the true reward ``(S,)``."""
    # squared[kind][:, c]: exact squared distance from every cell to the nearest object of that
    # inner (kind 0) or outer (kind 1) colour; -1 where no object has that colour.
    squared = [
        _nearest_squared_distances(size, object_states, colours, n_colours)
        for colours in (inner_colours, outer_colours)
    ]
    thresholds = np.arange(1, size + 1, dtype=np.int64) ** 2
    blocks = [
        (sq[:, c, None] >= 0) & (sq[:, c, None] < thresholds[None, :])
        for sq in squared
        for c in range(n_colours)
    ]
    indicators = np.concatenate(blocks, axis=1)
    features = indicators / math.sqrt(indicators.shape[1])

    outer = squared[OUTER]
    near_first = (outer[:, 0] >= 0) & (outer[:, 0] < REWARD_DISTANCES[0] ** 2)
    near_second = (outer[:, 1] >= 0) & (outer[:, 1] < REWARD_DISTANCES[1] ** 2)
    true_reward = np.where(near_first & near_second, 1.0, np.where(near_first, -1.0, 0.0))
    return features, true_reward


def _transitions(size: int, success_probability: float) -> sp.csr_matrix:
    """The stacked ``(S * 5, S)`` CSR: intended move ``p``, each other move ``(1 - p) / 4``."""
    n_actions = len(MOVES)
    # probability[a, m]: chance that choosing a results in move m.
    probability = np.full((n_actions, n_actions), (1.0 - success_probability) / (n_actions - 1))
    probability[np.diag_indices(n_actions)] = success_probability
    return grid_transitions(size, MOVES, probability)


def _nearest_squared_distances(
    size: int, object_states: np.ndarray, colours: np.ndarray, n_colours: int
) -> np.ndarray:
    """Exact squared Euclidean distance to the nearest object of each colour, shape ``(S, C)``.

    Uses the nearest-object indices of an exact Euclidean distance transform, then squares the
    integer offsets, so threshold tests ``squared < d^2`` carry no round-off. ``-1`` marks a
    colour that no object has.
    """
    n_states = size * size
    rows, cols = np.divmod(np.arange(n_states, dtype=np.int64), size)
    result = np.full((n_states, n_colours), -1, dtype=np.int64)
    for colour in range(n_colours):
        cells = object_states[colours == colour]
        if cells.size == 0:
            continue
        empty = np.ones(n_states, dtype=bool)
        empty[cells] = False
        nearest = ndimage.distance_transform_edt(
            empty.reshape(size, size), return_distances=False, return_indices=True
        )
        nearest_rows = nearest[0].ravel().astype(np.int64)
        nearest_cols = nearest[1].ravel().astype(np.int64)
        result[:, colour] = (nearest_rows - rows) ** 2 + (nearest_cols - cols) ** 2
    return result


def _as_index_array(values: object, name: str, upper: int) -> np.ndarray:
    """A 1-D int64 copy of ``values`` with every entry in ``[0, upper)``."""
    array = np.array(values)
    if array.ndim != 1 or (array.size and not np.issubdtype(array.dtype, np.integer)):
        raise ValueError(f"{name} must be a 1-D integer array, got {array.dtype} {array.shape}")
    array = array.astype(np.int64)
    if array.size and (array.min() < 0 or array.max() >= upper):
        raise ValueError(
            f"{name} must lie in [0, {upper}), got values in [{array.min()}, {array.max()}]"
        )
    return array
