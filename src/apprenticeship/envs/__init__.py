"""Gymnasium environments of the library (needs the gymnasium extra).

* ``apprenticeship/Highway-v0``: Abbeel & Ng's driving simulator
  (:class:`~apprenticeship.envs.highway.HighwayEnv`), truncated after 1,200 steps.
* ``apprenticeship/HighwayVector-v0``: the same with ``Box`` observations for neural learners;
  :class:`~apprenticeship.envs.highway.HighwayFeatures` maps either observation to ``phi``.

Both are registered by ``import apprenticeship`` (as soon as gymnasium is imported too, in
either order), so ``gym.make("apprenticeship/Highway-v0")``
needs no import of this package.

Also :class:`TabularEnv` (any tabular model as an environment) and
:class:`FeatureRewardWrapper` (reward ``w . phi`` for the inner loop; :func:`feature_rewards`
gives the same rewards for stored transitions), and the test-time perturbations
:class:`ExecutionNoise` (random actions executed at a given rate) and :class:`StartBounds`
(wider start distributions of the classic-control environments).
"""

from apprenticeship._registration import register_environments
from apprenticeship.envs.highway import HighwayEnv, HighwayFeatures, expert_policy, render_state
from apprenticeship.envs.perturbations import ExecutionNoise, StartBounds
from apprenticeship.envs.tabular import TabularEnv
from apprenticeship.envs.wrappers import FeatureRewardWrapper, feature_rewards

register_environments()

__all__ = [
    "ExecutionNoise",
    "FeatureRewardWrapper",
    "HighwayEnv",
    "HighwayFeatures",
    "StartBounds",
    "TabularEnv",
    "expert_policy",
    "feature_rewards",
    "render_state",
]
