"""Policies over Gymnasium observations: random actions, frozen networks, frozen normalisers."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from apprenticeship.envs.policies import (  # noqa: E402
    FrozenPolicy,
    ObservationNormalizer,
    RandomPolicy,
)


def test_random_policy_samples_one_action_per_observation_reproducibly() -> None:
    space = gymnasium.spaces.Discrete(3)
    first = RandomPolicy(space, seed=4)(np.zeros((20, 2)))
    assert first.shape == (20,) and set(first.tolist()) <= {0, 1, 2}
    np.testing.assert_array_equal(RandomPolicy(space, seed=4)(np.zeros((20, 2))), first)
    assert repr(RandomPolicy(space, seed=0)) == "RandomPolicy()"


def test_observation_normalizer_standardises_and_clips() -> None:
    normalizer = ObservationNormalizer(np.array([1.0, -1.0]), np.array([3.0, 1.0]), 2.0, 1.0)
    out = normalizer(np.array([[3.0, -1.0], [-9.0, 0.5]]))
    assert out.dtype == np.float32
    # (o - mean) / sqrt(var + epsilon) = (o - mean) / 2 for the first feature, / sqrt(2) next.
    np.testing.assert_allclose(out, [[1.0, 0.0], [-2.0, 1.5 / np.sqrt(2.0)]], rtol=1e-6)


class ConstantNetwork:
    def predict(self, observations: Any, deterministic: bool = True) -> tuple[Any, None]:
        return np.full(len(observations), 7 if deterministic else 8), None


def test_frozen_policy_normalises_then_predicts() -> None:
    normalizer = ObservationNormalizer(np.zeros(1), np.ones(1), 5.0, 0.0)
    policy = FrozenPolicy(ConstantNetwork(), observation_normalizer=normalizer)
    np.testing.assert_array_equal(policy(np.zeros((3, 1))), [7, 7, 7])
    assert FrozenPolicy(ConstantNetwork(), deterministic=False)(np.zeros((2, 1))).tolist() == [8, 8]
    assert repr(policy) == "FrozenPolicy(ConstantNetwork)"


def test_the_deep_inner_loop_module_still_offers_the_policies() -> None:
    pytest.importorskip("stable_baselines3")
    from apprenticeship.inner_loops import sb3

    assert sb3.FrozenPolicy is FrozenPolicy and sb3.RandomPolicy is RandomPolicy
