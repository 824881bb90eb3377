"""Gymnasium environments of the library, registered on import (needs the gymnasium extra).

* ``apprenticeship/Highway-v0``: Abbeel & Ng's driving simulator
  (:class:`~apprenticeship.envs.highway.HighwayEnv`), truncated after 1,200 steps.
"""

from gymnasium.envs.registration import register, registry

from apprenticeship.envs.highway import HighwayEnv, render_state

if "apprenticeship/Highway-v0" not in registry:
    register(
        id="apprenticeship/Highway-v0",
        entry_point="apprenticeship.envs.highway:HighwayEnv",
        max_episode_steps=1200,
    )

__all__ = ["HighwayEnv", "render_state"]
