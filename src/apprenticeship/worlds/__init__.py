"""Builders of tabular MDPs: the paper's gridworld, random MDPs, Gymnasium toy-text models."""

from apprenticeship.worlds.gridworld import (
    gridworld,
    macrocell_features,
    macrocell_of_states,
    sample_sparse_weights,
)
from apprenticeship.worlds.random_mdp import random_mdp
from apprenticeship.worlds.toy_text import from_gymnasium

__all__ = [
    "from_gymnasium",
    "gridworld",
    "macrocell_features",
    "macrocell_of_states",
    "random_mdp",
    "sample_sparse_weights",
]
