"""Successor inverse RL on tabular models: MaxEnt / MCE IRL and deep MaxEnt IRL.

MaxEnt / maximum causal entropy IRL learns linear rewards; deep MaxEnt IRL a numpy network reward.
"""

from apprenticeship.irl.deep_maxent import DeepMaxEntResult, DeepMaxEntStep, deep_maxent_irl
from apprenticeship.irl.maxent import MaxEntIterate, MaxEntResult, maxent_dual, maxent_irl

__all__ = [
    "DeepMaxEntResult",
    "DeepMaxEntStep",
    "MaxEntIterate",
    "MaxEntResult",
    "deep_maxent_irl",
    "maxent_dual",
    "maxent_irl",
]
