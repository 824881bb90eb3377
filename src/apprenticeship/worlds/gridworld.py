"""Abbeel & Ng's gridworld (Sec. 4.1) and its sparse random true reward.

**Layout.** ``size x size`` cells, state ``s = row * size + col`` with row 0 at the top. The grid
is split into non-overlapping ``macrocell_size x macrocell_size`` macrocells, numbered row-major;
feature ``j`` is the indicator of macrocell ``j`` (so ``||phi(s)||_2 = 1``). Defaults: 128 x 128
with 16 x 16 macrocells, i.e. an 8 x 8 arrangement of 64 features.

**Actions.** ``0 = north (up), 1 = east, 2 = south, 3 = west``.

**Noise.** With probability ``1 - slip`` the intended move happens; with probability ``slip`` the
move is drawn uniformly from the four compass moves, *including* the intended one (so the
intended move happens with probability ``1 - slip + slip / 4 = 0.775`` at ``slip = 0.3``). Pass
``slip_includes_intended=False`` to draw the random move from the three other moves instead.

**Walls.** The grid's border is a wall: a move that would leave the grid leaves the agent in
place. There are no interior walls.

**Start.** ``D`` is uniform over all cells.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from apprenticeship._validation import check_entries, check_positive_int, check_real
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.worlds.grid import grid_transitions

NORTH, EAST, SOUTH, WEST = 0, 1, 2, 3
#: Row and column offsets of the compass moves, indexed by action.
MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]])


def gridworld(
    size: int = 128,
    macrocell_size: int = 16,
    *,
    slip: float = 0.3,
    slip_includes_intended: bool = True,
    gamma: float = 0.99,
) -> TabularMDP:
    """Build the paper's gridworld as a sparse :class:`TabularMDP` (see the module docstring).

    Building is vectorised (build times: ``docs/performance.md``).

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld()
        >>> mdp.n_states, mdp.n_actions, mdp.n_features
        (16384, 4, 64)
    """
    size = check_positive_int(size, "size")
    macrocell_size = check_positive_int(macrocell_size, "macrocell_size")
    if size % macrocell_size:
        raise ValueError(
            f"size ({size}) must be a multiple of macrocell_size ({macrocell_size}) so the "
            "macrocells tile the grid"
        )
    slip = check_real(slip, "slip", minimum=0.0, maximum=1.0, wording="a probability in [0, 1]")
    n_states = size * size
    n_actions = len(MOVES)
    # probability[a, m]: chance that intending a results in move m.
    if slip_includes_intended:
        probability = np.full((n_actions, n_actions), slip / n_actions)
        probability[np.diag_indices(n_actions)] += 1.0 - slip
    else:
        probability = np.full((n_actions, n_actions), slip / (n_actions - 1))
        probability[np.diag_indices(n_actions)] = 1.0 - slip
    transitions = grid_transitions(size, MOVES, probability)
    return TabularMDP(
        transitions,
        features=macrocell_features(size, macrocell_size),
        initial=np.full(n_states, 1.0 / n_states),
        gamma=gamma,
    )


def macrocell_of_states(size: int = 128, macrocell_size: int = 16) -> np.ndarray:
    """The macrocell index of every state, shape ``(size * size,)`` (a state grouping)."""
    rows, cols = np.divmod(np.arange(size * size, dtype=np.int64), size)
    per_side = size // macrocell_size
    return (rows // macrocell_size) * per_side + cols // macrocell_size


def macrocell_features(size: int = 128, macrocell_size: int = 16) -> sp.csr_matrix:
    """Sparse ``(size^2, (size / macrocell_size)^2)`` macrocell indicator features."""
    cells = macrocell_of_states(size, macrocell_size)
    n_features = (size // macrocell_size) ** 2
    n_states = size * size
    return sp.csr_matrix(
        (np.ones(n_states), (np.arange(n_states), cells)), shape=(n_states, n_features)
    )


def sample_sparse_weights(
    n_features: int, rng: np.random.Generator, *, zero_probability: float = 0.9
) -> np.ndarray:
    """The paper's true reward: sparse random weights with ``||w||_1 = 1``.

    Each weight is 0 with probability ``zero_probability``, else ``U[0, 1]``; then the weights
    are normalised.

    A draw with every weight zero (probability ``0.9^64 = 0.1%`` for 64 features) carries no
    reward and is redrawn, so the result always sums to 1.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> w = ap.sample_sparse_weights(64, np.random.default_rng(0))
        >>> float(round(w.sum(), 12)), bool((w >= 0).all())
        (1.0, True)
    """
    n_features = check_positive_int(n_features, "n_features")
    check_entries(n_features, f"{n_features:,} weights", "ask for fewer features")
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator, e.g. numpy.random.default_rng(0)")
    if not 0.0 <= zero_probability < 1.0:
        raise ValueError(f"zero_probability must lie in [0, 1), got {zero_probability}")
    while True:
        nonzero = rng.random(n_features) >= zero_probability
        weights = np.where(nonzero, rng.random(n_features), 0.0)
        total = weights.sum()
        if total > 0:
            return np.asarray(weights / total)
