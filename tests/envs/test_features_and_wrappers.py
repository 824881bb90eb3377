"""Feature maps for Gymnasium spaces, the w . phi reward wrapper, and tabular models as envs."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap

gymnasium = pytest.importorskip("gymnasium")
from apprenticeship.envs import FeatureRewardWrapper, TabularEnv  # noqa: E402


@pytest.mark.parametrize(
    "feature_map",
    [
        ap.RadialBasisFeatures([-1.2, -0.07], [0.6, 0.07], centers_per_dimension=4),
        ap.TileCoding([-1.2, -0.07], [0.6, 0.07], n_tilings=4, tiles_per_dimension=5),
    ],
)
def test_box_feature_maps_are_in_range(feature_map: ap.FeatureMap) -> None:
    space = gymnasium.make("MountainCar-v0").observation_space
    ap.check_feature_map(feature_map, space)
    values = feature_map(np.array([[-0.5, 0.0], [10.0, 10.0]]))  # the second is clipped
    np.testing.assert_allclose(np.linalg.norm(values, axis=1), 1.0)


def test_tile_coding_activates_one_tile_per_tiling() -> None:
    tiles = ap.TileCoding([0.0], [1.0], n_tilings=3, tiles_per_dimension=4)
    assert tiles.n_features == 12
    row = tiles(np.array([[0.3]]))[0] * np.sqrt(3)
    assert row.sum() == pytest.approx(3) and set(np.unique(row)) == {0.0, 1.0}
    for tiling in range(3):
        assert row[tiling * 4 : (tiling + 1) * 4].sum() == 1


def test_rbf_peaks_at_its_centres() -> None:
    rbf = ap.RadialBasisFeatures([0.0, 0.0], [2.0, 2.0], centers_per_dimension=3)
    values = rbf(np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0]]))
    assert values.argmax(axis=1).tolist() == [0, 8, 4]


def test_defaults_and_validation_errors() -> None:
    assert isinstance(ap.features_for_space(gymnasium.spaces.Discrete(5)), ap.OneHotFeatures)
    with pytest.raises(ValueError, match="finite"):
        ap.features_for_space(gymnasium.make("CartPole-v1").observation_space)
    bad = ap.CallableFeatures(lambda obs: np.ones((len(obs), 2)), n_features=2)
    with pytest.raises(ValueError, match="norm <= 1"):
        ap.check_feature_map(bad, np.zeros((4, 3)))
    wrong = ap.CallableFeatures(lambda obs: np.ones((len(obs), 2)) / 2, n_features=3)
    with pytest.raises(ValueError, match="declares n_features = 3"):
        ap.check_feature_map(wrong, np.zeros((4, 3)))
    negative = ap.CallableFeatures(lambda obs: -np.ones((len(obs), 1)) / 2, n_features=1)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        ap.check_feature_map(negative, np.zeros((4, 3)))


@pytest.mark.slow
def test_reward_wrapper_pays_w_dot_phi_and_its_returns_match_exact_mu() -> None:
    mdp = ap.random_mdp(12, 3, 4, gamma=0.8, seed=5)
    policy = ap.TabularPolicy(np.random.default_rng(0).dirichlet(np.ones(3), size=12))
    weights = np.array([0.5, -0.2, 0.3, 0.1])
    phi = ap.CallableFeatures(lambda obs: mdp.features[np.asarray(obs, dtype=int)], 4)
    horizon = ap.truncation_horizon(mdp.gamma, 1e-6)
    env = FeatureRewardWrapper(TabularEnv(mdp, max_episode_steps=horizon), phi, weights, gamma=0.8)
    env.action_space.seed(0)
    rng = np.random.default_rng(1)
    returns = []
    for episode in range(2000):
        observation, info = env.reset(seed=episode)
        np.testing.assert_allclose(info["features"], mdp.features[observation])
        total, discount, done = 0.0, 1.0, False
        while not done:
            action = policy.sample_actions(np.array([observation]), rng)[0]
            previous = observation
            observation, reward, terminated, truncated, info = env.step(action)
            assert reward == pytest.approx(weights @ mdp.features[previous])  # w . phi(o_t)
            assert info["env_reward"] == 0.0
            total += discount * reward
            discount *= mdp.gamma
            done = terminated or truncated
        returns.append(total)
    exact = ap.expected_return(mdp, policy, weights)
    standard_error = np.std(returns, ddof=1) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - exact) <= 4 * standard_error + 1e-6


def test_reward_wrapper_counts_the_terminal_observation_once() -> None:
    env = gymnasium.make("FrozenLake-v1", is_slippery=False)
    one_hot = ap.OneHotFeatures(16)
    weights = np.zeros(16)
    weights[[0, 1, 5]] = [0.1, 0.2, 0.5]  # state 5 is a hole: terminal
    wrapped = FeatureRewardWrapper(env, one_hot, weights, gamma=0.9)
    wrapped.reset(seed=0)
    _, first, *_ = wrapped.step(2)  # 0 -> 1
    _, second, terminated, _, _ = wrapped.step(1)  # 1 -> 5, terminated
    assert terminated
    assert first == pytest.approx(0.1)
    assert second == pytest.approx(0.2 + 0.9 * 0.5)
    wrapped.set_weights(np.ones(16) / 16)
    assert wrapped.weights.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="16 finite numbers"):
        wrapped.set_weights(np.ones(3))


def test_set_weights_reaches_vector_environments() -> None:
    mdp = ap.random_mdp(5, 2, 3, seed=0)
    phi = ap.CallableFeatures(lambda obs: mdp.features[np.asarray(obs, dtype=int)], 3)
    envs = gymnasium.vector.SyncVectorEnv(
        [lambda: FeatureRewardWrapper(TabularEnv(mdp, max_episode_steps=5), phi) for _ in range(2)]
    )
    envs.call("set_weights", np.array([1.0, 0.0, 0.0]))
    assert all(np.array_equal(w, [1.0, 0.0, 0.0]) for w in envs.get_attr("weights"))
    envs.close()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_vectorised_monte_carlo_handles_autoreset(mode: str) -> None:
    from gymnasium.vector import AutoresetMode

    from apprenticeship.envs.rollouts import monte_carlo_feature_expectations_env

    mdp = ap.random_mdp(10, 3, 4, gamma=0.7, seed=2)
    policy = ap.TabularPolicy(np.random.default_rng(3).dirichlet(np.ones(3), size=10))
    rng = np.random.default_rng(4)
    estimate = monte_carlo_feature_expectations_env(
        [lambda: TabularEnv(mdp) for _ in range(4)],
        lambda obs: policy.sample_actions(np.asarray(obs), rng),
        lambda obs: mdp.features[np.asarray(obs, dtype=int)],
        gamma=0.7,
        n_episodes=2000,
        horizon=ap.truncation_horizon(0.7, 1e-5),
        seed=0,
        autoreset_mode=AutoresetMode.NEXT_STEP if mode == "next_step" else AutoresetMode.SAME_STEP,
    )
    exact = ap.feature_expectations(mdp, policy)
    assert estimate.n_episodes == 2000
    assert (np.abs(estimate.mean - exact) <= 4 * estimate.standard_error + 1e-5).all()


def test_recorded_frozenlake_episodes_match_the_sink_model() -> None:
    from apprenticeship.envs.rollouts import (
        monte_carlo_feature_expectations_env,
        record_demonstrations,
    )

    env = gymnasium.make("FrozenLake-v1")
    mdp = ap.from_gymnasium(env, terminal="sink", gamma=0.9)
    expert = ap.policy_iteration(mdp, ap.StateRewards(np.eye(17)[15])).policy
    actions = expert.deterministic_actions
    demos = record_demonstrations(env, lambda obs: int(actions[obs]), 500, seed=0)
    assert demos.terminated.any()
    one_hot = ap.OneHotFeatures(16)
    sums = ap.discounted_feature_sums(demos, one_hot, 0.9)
    exact = ap.feature_expectations(mdp, expert)
    standard_error = sums.std(axis=0, ddof=1) / np.sqrt(len(demos))
    # Terminal states count once, as in the sink model (truncation at 100 steps costs <= 3e-4).
    assert (np.abs(sums.mean(axis=0) - exact) <= 4 * standard_error + 3e-4).all()
    estimate = monte_carlo_feature_expectations_env(
        [lambda: gymnasium.make("FrozenLake-v1") for _ in range(2)],
        lambda obs: actions[np.asarray(obs)],
        one_hot,
        gamma=0.9,
        n_episodes=500,
        horizon=100,
        seed=0,
    )
    assert (np.abs(estimate.mean - exact) <= 4 * estimate.standard_error + 3e-4).all()


def test_feature_specs() -> None:
    from apprenticeship.experiments.feature_specs import parse_feature_spec

    box = gymnasium.make("MountainCar-v0").observation_space
    assert parse_feature_spec("rbf:3", box).n_features == 9
    assert parse_feature_spec("tile:2:4", box).n_features == 32
    assert parse_feature_spec("onehot", gymnasium.spaces.Discrete(7)).n_features == 7
    with pytest.raises(ValueError, match="unknown feature spec"):
        parse_feature_spec("fourier", box)
    with pytest.raises(ValueError, match="integers"):
        parse_feature_spec("rbf:x", box)
    with pytest.raises(ValueError, match="Discrete"):
        parse_feature_spec("onehot", box)
