"""Builders of tabular MDPs.

The paper's gridworld and highway, objectworld, random MDPs, Gymnasium toy text.
"""

from apprenticeship.worlds.gridworld import (
    gridworld,
    macrocell_features,
    macrocell_of_states,
    sample_sparse_weights,
)
from apprenticeship.worlds.highway import highway_mdp
from apprenticeship.worlds.objectworld import Objectworld, objectworld
from apprenticeship.worlds.random_mdp import random_mdp
from apprenticeship.worlds.toy_text import from_gymnasium

__all__ = [
    "Objectworld",
    "from_gymnasium",
    "gridworld",
    "highway_mdp",
    "macrocell_features",
    "macrocell_of_states",
    "objectworld",
    "random_mdp",
    "sample_sparse_weights",
]
