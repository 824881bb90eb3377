"""Tabular policies: stationary ``pi(a | s)`` and Abbeel & Ng's mixtures of policies."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import (
    PROBABILITY_ATOL,
    as_distribution,
    as_index_array,
    as_real_array,
    check_finite,
    check_positive_int,
    check_probability_rows,
)


class TabularPolicy:
    """A stationary stochastic policy: an ``S x A`` row-stochastic matrix ``pi(a | s)``.

    Rows must sum to 1 within ``1e-6`` and are then rescaled to sum to 1 exactly. The
    probabilities are stored read-only.

    Example:
        >>> import apprenticeship as ap
        >>> policy = ap.TabularPolicy.deterministic([1, 0, 1], n_actions=2)
        >>> policy.probabilities
        array([[0., 1.],
               [1., 0.],
               [0., 1.]])
        >>> policy.deterministic_actions
        array([1, 0, 1])
    """

    def __init__(self, probabilities: npt.ArrayLike) -> None:
        table = as_real_array(probabilities, "policy probabilities", copy=True)
        if table.ndim != 2 or 0 in table.shape:
            raise ValueError(
                f"policy probabilities must have shape (S, A) with S, A >= 1, got {table.shape}"
            )
        check_finite(table, "policy probabilities")
        if (table < 0).any():
            state = int(np.argmax((table < 0).any(axis=1)))
            raise ValueError(
                f"policy probabilities are negative in state {state}; they must be >= 0"
            )
        row_sums = table.sum(axis=1)
        check_probability_rows(
            row_sums, "policy probabilities", row_label="state", fix="Normalise each state's row."
        )
        table /= row_sums[:, None]
        table.setflags(write=False)
        self._probabilities = table

    @classmethod
    def deterministic(cls, actions: npt.ArrayLike, n_actions: int) -> TabularPolicy:
        """The policy that takes ``actions[s]`` in state ``s`` with probability 1."""
        n_actions = check_positive_int(n_actions, "n_actions")
        chosen = np.asarray(actions)
        if chosen.ndim != 1 or not np.issubdtype(chosen.dtype, np.integer):
            raise ValueError(
                f"actions must be a 1-D integer array, got {chosen.dtype} {chosen.shape}"
            )
        if chosen.size and (chosen.min() < 0 or chosen.max() >= n_actions):
            raise ValueError(
                f"actions must lie in [0, {n_actions}), got [{chosen.min()}, {chosen.max()}]"
            )
        table = np.zeros((chosen.shape[0], n_actions))
        table[np.arange(chosen.shape[0]), chosen] = 1.0
        return cls(table)

    @classmethod
    def uniform(cls, n_states: int, n_actions: int) -> TabularPolicy:
        """The uniformly random policy (Abbeel & Ng's usual ``pi_0``)."""
        n_states = check_positive_int(n_states, "n_states")
        n_actions = check_positive_int(n_actions, "n_actions")
        return cls(np.full((n_states, n_actions), 1.0 / n_actions))

    @property
    def probabilities(self) -> np.ndarray:
        """``pi(a | s)``, shape ``(S, A)``, read-only."""
        return self._probabilities

    @property
    def n_states(self) -> int:
        """The number of states."""
        return int(self._probabilities.shape[0])

    @property
    def n_actions(self) -> int:
        """The number of actions."""
        return int(self._probabilities.shape[1])

    @cached_property
    def deterministic_actions(self) -> np.ndarray | None:
        """The action of each state if the policy is deterministic, else ``None``."""
        actions = self._probabilities.argmax(axis=1)
        if np.all(self._probabilities[np.arange(self.n_states), actions] == 1.0):
            actions.setflags(write=False)
            return actions
        return None

    def sample_actions(self, states: npt.ArrayLike, rng: np.random.Generator) -> np.ndarray:
        """Draw one action for each state in ``states`` (vectorised inverse-CDF sampling)."""
        index = as_index_array(states, "states", self.n_states)
        actions = self.deterministic_actions
        if actions is not None:
            return np.asarray(actions[index], dtype=np.int64)
        cumulative = np.cumsum(self._probabilities[index], axis=1)
        draws = rng.random(index.shape[0]) * cumulative[:, -1]
        chosen = (cumulative <= draws[:, None]).sum(axis=1)
        return np.minimum(chosen, self.n_actions - 1).astype(np.int64)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TabularPolicy):
            return NotImplemented
        return bool(np.array_equal(self._probabilities, other._probabilities))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        kind = "deterministic" if self.deterministic_actions is not None else "stochastic"
        return f"TabularPolicy(n_states={self.n_states}, n_actions={self.n_actions}, {kind})"


class MixturePolicy:
    """A mixture of policies: one component drawn at ``t = 0``, followed for the whole episode.

    Component ``i`` is drawn with probability ``lambda_i`` ONCE, as in Abbeel & Ng (2004). Its
    feature expectations are ``sum_i lambda_i mu(pi_i)``, which is what makes the mixture match
    ``mu_E``.

    Components with zero weight are kept (so indices stay aligned with the policies an algorithm
    produced) but are never drawn.

    Example:
        >>> import apprenticeship as ap
        >>> left = ap.TabularPolicy.deterministic([0, 0], n_actions=2)
        >>> right = ap.TabularPolicy.deterministic([1, 1], n_actions=2)
        >>> ap.MixturePolicy([left, right], [0.25, 0.75]).weights
        array([0.25, 0.75])
    """

    def __init__(self, policies: Sequence[TabularPolicy], weights: npt.ArrayLike) -> None:
        components = list(policies)
        if not components:
            raise ValueError("a mixture needs at least one component policy")
        for index, policy in enumerate(components):
            if not isinstance(policy, TabularPolicy):
                raise ValueError(
                    f"mixture component {index} is a {type(policy).__name__}, not a TabularPolicy"
                )
        shape = (components[0].n_states, components[0].n_actions)
        for index, policy in enumerate(components):
            if (policy.n_states, policy.n_actions) != shape:
                raise ValueError(
                    f"mixture component {index} has shape {(policy.n_states, policy.n_actions)}, "
                    f"component 0 has {shape}; all components must share the MDP's (S, A)"
                )
        clipped = as_real_array(weights, "mixture weights lambda")
        if clipped.ndim == 1 and clipped.size == len(components):
            # Solver output may carry round-off negatives such as -1e-17.
            clipped = np.where((clipped < 0) & (clipped > -PROBABILITY_ATOL), 0.0, clipped)
        self._weights = as_distribution(clipped, "mixture weights lambda", len(components))
        self._weights.setflags(write=False)
        self._policies = tuple(components)

    @property
    def policies(self) -> tuple[TabularPolicy, ...]:
        """The component policies ``pi_i``."""
        return self._policies

    @property
    def weights(self) -> np.ndarray:
        """The mixture weights ``lambda`` on the simplex, read-only."""
        return self._weights

    @property
    def n_states(self) -> int:
        """The number of states."""
        return self._policies[0].n_states

    @property
    def n_actions(self) -> int:
        """The number of actions."""
        return self._policies[0].n_actions

    def expectation(self, function: Callable[[TabularPolicy], np.ndarray]) -> np.ndarray:
        """``sum_i lambda_i function(pi_i)`` over the components drawn with positive weight.

        The mixture's value of any quantity linear in the episode's policy (occupancy,
        ``mu``, ``V``).
        """
        return np.asarray(
            sum(
                weight * function(component)
                for weight, component in zip(self._weights, self._policies, strict=True)
                if weight > 0
            )
        )

    def sample_components(self, n_episodes: int, rng: np.random.Generator) -> np.ndarray:
        """Draw the component followed in each of ``n_episodes`` episodes."""
        n_episodes = check_positive_int(n_episodes, "n_episodes", minimum=0)
        return rng.choice(len(self._policies), size=n_episodes, p=self._weights)

    def __repr__(self) -> str:
        weights = ", ".join(f"{weight:.3g}" for weight in self._weights)
        return f"MixturePolicy(n_components={len(self._policies)}, weights=[{weights}])"


#: Anything the evaluation and sampling functions accept as a tabular policy.
Policy = TabularPolicy | MixturePolicy
