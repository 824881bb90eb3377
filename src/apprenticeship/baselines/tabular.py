"""Behavioural-cloning baselines (Abbeel & Ng 2004, Sec. 4.1): copying the expert's actions.

All three count the expert's actions per *group* of states and differ in the group and the rule:

* :func:`mimic_the_expert`: groups are single states; the expert's most frequent action where
  the expert was seen, uniformly random elsewhere.
* :func:`parameterized_stochastic`: groups are given (the paper: macrocells); the empirical
  action frequencies of each group.
* :func:`parameterized_majority`: groups are given; the most frequent action of each group.

Groups with no demonstrated action get the uniformly random policy; ties between equally
frequent actions go to the lowest action index. They are policies like any other, so the
library's exact evaluation measures them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import check_entries, check_positive_int
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.tabular.policies import TabularPolicy

Rule = Literal["frequencies", "majority"]


def behavioral_cloning(
    demonstrations: Demonstrations,
    n_states: int,
    n_actions: int,
    *,
    groups: npt.ArrayLike | None = None,
    rule: Rule = "frequencies",
) -> TabularPolicy:
    """A tabular policy from the expert's action counts per group of states.

    Args:
        demonstrations: trajectories with integer state observations and actions.
        n_states: the MDP's number of states.
        n_actions: the MDP's number of actions.
        groups: the group of every state, shape ``(S,)`` (default: each state its own group).
        rule: ``"frequencies"`` (empirical action distribution) or ``"majority"`` (most
            frequent action).

    Example:
        >>> import apprenticeship as ap
        >>> demos = ap.Demonstrations.from_trajectories(
        ...     [ap.Trajectory(observations=[0, 0, 1], actions=[1, 1])])
        >>> ap.behavioral_cloning(demos, 3, 2, rule="majority").probabilities
        array([[0. , 1. ],
               [0.5, 0.5],
               [0.5, 0.5]])
    """
    n_states = check_positive_int(n_states, "n_states")
    n_actions = check_positive_int(n_actions, "n_actions")
    check_entries(n_states * n_actions, "the policy table", "check n_states and n_actions")
    if rule not in ("frequencies", "majority"):
        raise ValueError(f"rule must be 'frequencies' or 'majority', got {rule!r}")
    group_of = np.arange(n_states) if groups is None else np.asarray(groups, dtype=np.int64).ravel()
    if group_of.shape != (n_states,) or (group_of.size and group_of.min() < 0):
        raise ValueError(f"groups must give a non-negative group for each of the {n_states} states")
    states, actions = _state_action_pairs(demonstrations, n_states, n_actions)
    n_groups = int(group_of.max()) + 1
    counts = np.zeros((n_groups, n_actions))
    np.add.at(counts, (group_of[states], actions), 1.0)
    seen = counts.sum(axis=1) > 0
    table = np.full((n_groups, n_actions), 1.0 / n_actions)
    if rule == "frequencies":
        table[seen] = counts[seen] / counts[seen].sum(axis=1, keepdims=True)
    else:
        table[seen] = np.eye(n_actions)[counts[seen].argmax(axis=1)]
    return TabularPolicy(table[group_of])


def mimic_the_expert(
    demonstrations: Demonstrations, n_states: int, n_actions: int
) -> TabularPolicy:
    """The expert's most frequent action in every state it visited, uniformly random elsewhere."""
    return behavioral_cloning(demonstrations, n_states, n_actions, rule="majority")


def parameterized_stochastic(
    demonstrations: Demonstrations, n_states: int, n_actions: int, groups: npt.ArrayLike
) -> TabularPolicy:
    """Per group (e.g. macrocell), the expert's empirical action frequencies."""
    return behavioral_cloning(demonstrations, n_states, n_actions, groups=groups)


def parameterized_majority(
    demonstrations: Demonstrations, n_states: int, n_actions: int, groups: npt.ArrayLike
) -> TabularPolicy:
    """Per group (e.g. macrocell), the expert's most frequent action."""
    return behavioral_cloning(demonstrations, n_states, n_actions, groups=groups, rule="majority")


def _state_action_pairs(
    demonstrations: Demonstrations, n_states: int, n_actions: int
) -> tuple[np.ndarray, np.ndarray]:
    """The (state, action) of every transition: each trajectory's observations but its last."""
    demonstrations.tabular_indices(n_states, n_actions)
    states = demonstrations.acting_observations.astype(np.int64)
    return states, demonstrations.actions.astype(np.int64)
