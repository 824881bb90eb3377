"""Random sparse MDPs for tests and benchmarks."""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from apprenticeship._validation import as_generator, check_entries, check_positive_int
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.type_aliases import SeedLike


def random_mdp(
    n_states: int,
    n_actions: int,
    n_features: int,
    *,
    branching: int = 3,
    gamma: float = 0.95,
    seed: SeedLike = None,
    uniform_initial: bool = False,
) -> TabularMDP:
    """A random MDP: each ``(s, a)`` moves to ``branching`` distinct random next states.

    Next states are drawn without replacement, with Dirichlet(1) probabilities. Features are
    ``U[0, 1]`` scaled by ``1 / sqrt(k)``, so they lie in ``[0, 1]`` with ``||phi(s)||_2 <= 1``.
    ``D`` is Dirichlet(1) over all states (or uniform with ``uniform_initial=True``).

    Args:
        n_states: the number of states ``S``.
        n_actions: the number of actions ``A``.
        n_features: the number of features ``k``.
        branching: the distinct next states of each ``(s, a)``.
        gamma: the discount factor.
        seed: an int or a ``numpy.random.Generator``; the same seed gives the same MDP.
        uniform_initial: a uniform ``D`` instead of a Dirichlet(1) one.

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.random_mdp(50, 3, 4, branching=2, seed=0)
        >>> mdp.transitions.nnz
        300
    """
    n_states = check_positive_int(n_states, "n_states")
    n_actions = check_positive_int(n_actions, "n_actions")
    n_features = check_positive_int(n_features, "n_features")
    branching = check_positive_int(branching, "branching")
    fix = "ask for fewer states, actions, features or successors"
    per_row = n_states if branching * 4 >= n_states else branching  # the sampler's keys per row
    check_entries(n_states * n_actions * per_row, "the transitions", fix)
    check_entries(n_states * n_features, "the features", fix)
    if branching > n_states:
        raise ValueError(f"branching ({branching}) cannot exceed n_states ({n_states})")
    rng = as_generator(seed)
    n_rows = n_states * n_actions
    # Distinct next states per row: the top-`branching` of random keys (vectorised, no loop).
    if branching * 4 >= n_states:
        next_states = np.argsort(rng.random((n_rows, n_states)), axis=1)[:, :branching]
    else:
        next_states = _distinct_samples(rng, n_rows, n_states, branching)
    probabilities = rng.dirichlet(np.ones(branching), size=n_rows)
    transitions = sp.csr_matrix(
        (
            probabilities.ravel(),
            (np.repeat(np.arange(n_rows), branching), next_states.ravel()),
        ),
        shape=(n_rows, n_states),
    )
    features = rng.random((n_states, n_features)) / math.sqrt(n_features)
    initial = (
        np.full(n_states, 1.0 / n_states) if uniform_initial else rng.dirichlet(np.ones(n_states))
    )
    return TabularMDP(transitions, features=features, initial=initial, gamma=gamma)


def _distinct_samples(
    rng: np.random.Generator, n_rows: int, n_states: int, branching: int
) -> np.ndarray:
    """``branching`` distinct integers in ``[0, n_states)`` per row, redrawing rows with repeats."""
    samples = rng.integers(0, n_states, size=(n_rows, branching))
    while True:
        ordered = np.sort(samples, axis=1)
        repeated = (ordered[:, 1:] == ordered[:, :-1]).any(axis=1)
        if not repeated.any():
            return samples
        samples[repeated] = rng.integers(0, n_states, size=(int(repeated.sum()), branching))
