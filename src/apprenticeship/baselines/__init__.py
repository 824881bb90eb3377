"""Imitation baselines that learn no reward: behavioural cloning and GAIL.

The paper's tabular behavioural-cloning family (:mod:`.tabular`), and, with the ``deep`` extra,
behavioural cloning with a policy network (:mod:`.cloning`) and GAIL (:mod:`.gail`), which import
torch and are not imported here.
"""

from apprenticeship.baselines.tabular import (
    behavioral_cloning,
    mimic_the_expert,
    parameterized_majority,
    parameterized_stochastic,
)

__all__ = [
    "behavioral_cloning",
    "mimic_the_expert",
    "parameterized_majority",
    "parameterized_stochastic",
]
