"""
Bring your own Gymnasium environment and demonstrations
=======================================================

Any Gymnasium environment works with the library's outer loop: give it a feature map ``phi``
of observations, demonstrations (recorded from any policy: here a scripted one), and an inner
loop that answers a reward ``w . phi`` with a policy. Here a tiny corridor environment written
on the spot, the expert walking right, one-hot features, and stable-baselines3's PPO as the
inner loop on a deliberately tiny budget (at most three iterations of 1,024 steps), so the
example runs in seconds; real tasks need far more steps (see the deep-inner-loop benchmarks).
"""

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
from gymnasium import spaces

import apprenticeship as ap
from apprenticeship.envs.rollouts import record_demonstrations
from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop, StableBaselinesSettings


class Corridor(gym.Env):
    """Cells 0..6; actions left / right; the episode ends on reaching cell 6."""

    def __init__(self, length: int = 7) -> None:
        self.length = length
        self.observation_space = spaces.Discrete(length)
        self.action_space = spaces.Discrete(2)
        self.position = 0

    def reset(self, *, seed=None, options=None):
        """Start at the left end."""
        super().reset(seed=seed)
        self.position = 0
        return self.position, {}

    def step(self, action):
        """Move right for action 1, else left; the right end pays 1 and ends the episode."""
        self.position = int(np.clip(self.position + (1 if action == 1 else -1), 0, self.length - 1))
        at_goal = self.position == self.length - 1
        return self.position, float(at_goal), at_goal, False, {}


features = ap.OneHotFeatures(7)
ap.check_feature_map(features, Corridor().observation_space)
demos = record_demonstrations(Corridor(), lambda observation: 1, 10, seed=0, max_steps=50)
mu_expert = ap.empirical_feature_expectations(demos, features, 0.9)
print(f"{len(demos)} demonstrations of {len(demos[0])} steps; mu_E = {np.round(mu_expert, 3)}")

settings = StableBaselinesSettings(
    learner="ppo", n_envs=1, timesteps=1024, evaluation_episodes=3, horizon=50,
    learner_kwargs={"n_steps": 256, "n_epochs": 4},
)  # fmt: skip
inner = StableBaselinesInnerLoop(Corridor, features, settings, gamma=0.9, seed=0)
result = ap.projection(mu_expert, inner, eps=0.05, max_iterations=3, seed=0, gamma=0.9)
print(result)

# %%
# ``mu_E`` against each response's ``mu_i``: the learner moves its visits towards the goal.
figure, axis = plt.subplots(figsize=(7, 3.5), layout="constrained")
width = 0.8 / (result.iterations + 2)
cells = np.arange(7)
axis.bar(cells, mu_expert, width=width, color="black", label="expert mu_E")
for i, mu in enumerate(result.feature_expectations):
    axis.bar(cells + (i + 1) * width, mu, width=width, label=f"mu_{i}")
axis.set_xlabel("corridor cell (one-hot feature)")
axis.set_ylabel("discounted visits")
axis.legend(fontsize=8)
plt.show()
