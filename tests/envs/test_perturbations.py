"""The covariate-shift wrappers: execution noise and wider starts."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from apprenticeship.envs.perturbations import ExecutionNoise, StartBounds  # noqa: E402


def rollout(env: gymnasium.Env, actions: list[int], seed: int) -> tuple[np.ndarray, list[bool]]:
    observation, _ = env.reset(seed=seed)
    observations, replaced = [observation], []
    for action in actions:
        observation, _, terminated, truncated, info = env.step(action)
        observations.append(observation)
        replaced.append(info.get("random_action", False))
        if terminated or truncated:
            break
    return np.array(observations), replaced


class Recorder(gymnasium.Wrapper):  # type: ignore[type-arg]
    """Records the actions the environment executes."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []

    def step(self, action: np.ndarray):  # type: ignore[no-untyped-def]
        self.actions.append(np.asarray(action))
        return self.env.step(action)


def test_no_noise_is_the_environment_itself() -> None:
    actions = [0, 2, 1, 2, 2, 0] * 5
    plain, _ = rollout(gymnasium.make("MountainCar-v0"), actions, seed=4)
    wrapped, replaced = rollout(ExecutionNoise(gymnasium.make("MountainCar-v0"), 0.0), actions, 4)
    np.testing.assert_array_equal(plain, wrapped)
    assert not any(replaced)


def test_the_replaced_fraction_is_the_probability_and_seeded_resets_repeat() -> None:
    env = ExecutionNoise(gymnasium.make("CartPole-v1", max_episode_steps=10_000), 0.25, seed=3)
    observation, _ = env.reset(seed=0)
    replaced = []
    for _ in range(4_000):
        observation, _, terminated, truncated, info = env.step(int(observation[2] > 0))
        replaced.append(info["random_action"])
        if terminated or truncated:
            observation, _ = env.reset()
    # binomial(4000, 0.25): sd 27.4 replacements; 5 sd either side
    assert abs(sum(replaced) - 1_000) < 5 * 27.4
    first = rollout(env, [0, 1] * 10, seed=7)
    again = rollout(env, [0, 1] * 10, seed=7)
    np.testing.assert_array_equal(first[0], again[0])
    assert first[1] == again[1] and any(first[1])
    other = rollout(ExecutionNoise(gymnasium.make("CartPole-v1"), 0.25, seed=4), [0, 1] * 10, 7)
    assert other[1] != first[1]  # the wrapper's own seed matters too


def test_a_replaced_action_is_uniform_over_the_actions() -> None:
    # With probability 1 every action is random: the three come up about equally often.
    inner = Recorder(gymnasium.make("MountainCar-v0"))
    env = ExecutionNoise(inner, 1.0, seed=0)
    env.reset(seed=0)
    for _ in range(3_000):
        env.step(2)
    counts = np.bincount([int(a) for a in inner.actions], minlength=3)
    assert counts.sum() == 3_000 and (np.abs(counts - 1_000) < 5 * 25.8).all()


def test_box_actions_are_drawn_inside_the_bounds() -> None:
    inner = Recorder(gymnasium.make("Pendulum-v1"))
    env = ExecutionNoise(inner, 1.0, seed=0)
    env.reset(seed=0)
    for _ in range(500):
        env.step(np.array([0.0], dtype=np.float32))
    values = np.concatenate(inner.actions)
    assert values.min() >= -2.0 and values.max() <= 2.0 and values.std() > 1.0


def test_bad_noise_settings_are_refused() -> None:
    with pytest.raises(ValueError, match=r"probability must be in \[0, 1\]"):
        ExecutionNoise(gymnasium.make("CartPole-v1"), 1.5)
    multi = gymnasium.make("CartPole-v1")
    multi.action_space = gymnasium.spaces.MultiBinary(2)
    with pytest.raises(ValueError, match="supports Discrete and bounded Box"):
        ExecutionNoise(multi, 0.1)


@pytest.mark.parametrize(
    ("env_id", "low", "high"),
    [("MountainCar-v0", -1.0, 0.0), ("Acrobot-v1", -0.5, 0.5), ("CartPole-v1", -0.2, 0.2)],
)
def test_start_bounds_widen_the_starts(env_id: str, low: float, high: float) -> None:
    env = StartBounds(gymnasium.make(env_id), low, high)
    default = gymnasium.make(env_id)
    starts, default_starts = [], []
    for seed in range(200):
        env.reset(seed=seed)
        default.reset(seed=seed)
        starts.append(np.array(env.unwrapped.state, dtype=float).reshape(-1))
        default_starts.append(np.array(default.unwrapped.state, dtype=float).reshape(-1))
    first = np.array(starts)[:, 0]  # MountainCar's position, the others' first variable
    assert first.min() >= low and first.max() <= high
    assert first.max() - first.min() > 0.8 * (high - low)  # the whole range is used
    default_first = np.array(default_starts)[:, 0]
    assert default_first.max() - default_first.min() < 0.3 * (high - low)
    # options the caller gives win over the wrapper's
    env.reset(seed=0, options={"low": -0.55, "high": -0.45})
    assert env_id != "MountainCar-v0" or -0.55 <= env.unwrapped.state[0] <= -0.45


def test_start_bounds_need_low_below_high() -> None:
    with pytest.raises(ValueError, match="finite low < high"):
        StartBounds(gymnasium.make("CartPole-v1"), 0.2, -0.2)
