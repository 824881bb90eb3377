"""One component of a saved deep run as a stable-baselines3 ``model.zip``.

This is ``apprenticeship export``; the file is written by SB3's own ``save``, for users who deploy
with SB3.

The model is built with the component's network settings (layer sizes, activation, ...) as
``policy_kwargs`` on the run's environment, and its policy takes the component's parameters;
``PPO.load(path)`` (or ``SAC`` / ``DQN``) then acts as the component does. This library never
reads such a file back (SB3 unpickles parts of it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.experiments.deep_run import DeepRun

__all__ = ["export_component"]

#: Network constructor settings that are the algorithm's arguments, not ``policy_kwargs``.
_ALGORITHM_LEVEL = ("observation_space", "action_space", "lr_schedule", "use_sde")


def export_component(run: DeepRun, path: str | Path, *, component: int | None = None) -> int:
    """Write ``run``'s component ``component`` to ``path`` as an SB3 model; returns its index.

    The default component is the one of largest mixture weight.

    Raises:
        ValueError: the index is out of range, the component is random actions, or it acts
            behind observation normalisation (which a ``model.zip`` cannot carry).
    """
    from stable_baselines3 import DQN, PPO, SAC

    from apprenticeship.envs.policies import FrozenPolicy

    count = len(run.components)
    if component is None:
        component = int(np.argmax(run.result.mixture_weights))
    if not 0 <= component < count:
        raise ValueError(f"--component {component}: the run has components 0..{count - 1}")
    policy = run.components[component]
    if not isinstance(policy, FrozenPolicy):
        raise ValueError(f"pi_{component} is uniformly random actions: there is no network")
    if policy.observation_normalizer is not None:
        raise ValueError(
            f"pi_{component} acts behind observation normalisation, which a model.zip cannot "
            "carry; export a run learned without --normalize"
        )
    network = policy.network
    settings: dict[str, Any] = {
        key: value
        for key, value in network._get_constructor_parameters().items()
        if key not in _ALGORITHM_LEVEL
    }
    algorithm = {"ppo": PPO, "sac": SAC, "dqn": DQN}[run.description.learner]
    env = run.make_env()
    try:
        model = algorithm("MlpPolicy", env, policy_kwargs=settings, device="cpu", verbose=0)
        model.policy.load_state_dict(network.state_dict(), strict=True)
        if hasattr(model, "q_net_target"):
            model.q_net_target.load_state_dict(model.q_net.state_dict())
        model.save(Path(path))
    finally:
        env.close()
    return component
