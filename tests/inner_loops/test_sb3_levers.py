"""The deep inner loop's levers.

Pretraining, Monte Carlo standard errors with adaptive episodes, and the adaptive step budget. Tiny
budgets: every test runs in seconds.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import apprenticeship as ap

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from apprenticeship.envs import TabularEnv  # noqa: E402
from apprenticeship.envs.policies import FrozenPolicy  # noqa: E402
from apprenticeship.envs.rollouts import (  # noqa: E402
    monte_carlo_feature_expectations_env,
    record_demonstrations,
)
from apprenticeship.inner_loops.sb3 import (  # noqa: E402
    RewardPlateau,
    StableBaselinesInnerLoop,
    train_adaptively,
)
from apprenticeship.inner_loops.sb3_replay import (  # noqa: E402
    add_demonstrations_to_replay_buffer,
    relabel_replay_buffer,
)
from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings  # noqa: E402


def cartpole_expert(observation: np.ndarray) -> int:
    x, x_dot, theta, theta_dot = observation
    return int(3.0 * theta + theta_dot + 0.1 * x + 0.3 * x_dot > 0)


def cartpole_features() -> ap.RadialBasisFeatures:
    return ap.RadialBasisFeatures(low=[-2.4, -2.0, -0.21, -2.5], high=[2.4, 2.0, 0.21, 2.5],
                                  centers_per_dimension=2)  # fmt: skip


def agreement(policy: Any, demos: ap.Demonstrations) -> float:
    return float(np.mean(policy(demos.acting_observations) == demos.actions))


# ---------------------------------------------------------------------- pretraining
def test_pretraining_fits_the_demonstrations_and_is_pi_0(monkeypatch: pytest.MonkeyPatch) -> None:
    torch.set_num_threads(1)
    demos = record_demonstrations(gym.make("CartPole-v1"), cartpole_expert, 2, seed=0,
                                  max_steps=150)  # fmt: skip
    settings = StableBaselinesSettings(
        n_envs=2, timesteps=64, evaluation_episodes=2, horizon=50,
        learner_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    )  # fmt: skip
    plain = StableBaselinesInnerLoop(lambda: gym.make("CartPole-v1"), cartpole_features(),
                                     settings, seed=0)  # fmt: skip
    untrained = plain.new_model(0)
    pretraining = dataclasses.replace(settings, pretrain_epochs=40, pretrain_batch_size=32)
    inner = StableBaselinesInnerLoop(lambda: gym.make("CartPole-v1"), cartpole_features(),
                                     pretraining, seed=0, demonstrations=demos)  # fmt: skip
    pi_0 = inner.initial_policy()
    # The likelihood of the demonstrated actions rose, and the fitted policy agrees with them.
    losses = inner.pretrain_losses
    assert len(losses) == 40 and losses[-1] < 0.5 * losses[0]
    before = agreement(FrozenPolicy(untrained.policy), demos)
    assert agreement(pi_0, demos) >= 0.95 > before + 0.05
    # pi_0 is the model the first warm best response continues from.
    model_parameters = [p.detach().clone() for p in inner.model.policy.parameters()]
    frozen = list(pi_0.network.parameters())  # type: ignore[attr-defined]
    assert all(torch.equal(a, b) for a, b in zip(model_parameters, frozen, strict=True))
    built = []
    monkeypatch.setattr(inner, "new_model", lambda at: built.append(at))
    result = ap.projection(
        ap.empirical_feature_expectations(demos, inner.features, inner.gamma),
        inner, eps=0.0, max_iterations=1, seed=0,
    )  # fmt: skip
    assert built == []  # the warm start trained the pretrained model, built no other
    assert repr(result.policies[0]) == "FrozenPolicy(ActorCriticPolicy)"
    assert result.history[1].statistics["environment_steps"] == 64


def test_sac_pretraining_fits_the_actor_mean() -> None:
    torch.set_num_threads(1)
    env = gym.make("Pendulum-v1")
    demos = record_demonstrations(
        env, lambda o: np.clip([-2.0 * o[2]], -2.0, 2.0).astype(np.float32), 2, seed=0,
        max_steps=60,
    )  # fmt: skip
    settings = StableBaselinesSettings(
        learner="sac", n_envs=1, timesteps=64, evaluation_episodes=1, horizon=20,
        learner_kwargs={"learning_starts": 16, "buffer_size": 500},
    )  # fmt: skip
    features = ap.RadialBasisFeatures(low=[-1, -1, -8], high=[1, 1, 8], centers_per_dimension=2)
    untrained = StableBaselinesInnerLoop(lambda: gym.make("Pendulum-v1"), features, settings,
                                         seed=0)  # fmt: skip
    pretraining = dataclasses.replace(settings, pretrain_epochs=60, pretrain_learning_rate=3e-3)
    inner = StableBaselinesInnerLoop(lambda: gym.make("Pendulum-v1"), features, pretraining,
                                     seed=0, demonstrations=demos)  # fmt: skip
    fitted = inner.initial_policy()
    random_actor = FrozenPolicy(untrained.new_model(0).policy)
    observations, actions = demos.acting_observations, demos.actions.reshape(-1)

    def error(policy: Any) -> float:
        return float(np.mean(np.abs(policy(observations).reshape(-1) - actions)))

    assert inner.pretrain_losses[-1] < inner.pretrain_losses[0]
    assert error(fitted) < 0.5 * error(random_actor)


def test_margin_loss_is_dqfds_closed_form() -> None:
    from stable_baselines3 import PPO

    from apprenticeship.envs.policies import action_margin_loss

    q_values = torch.tensor([[1.0, 0.5, 0.0], [1.0, 0.5, 0.0], [2.0, 0.0, 0.0]])

    class Fixed:  # a DQNPolicy's q_net, reduced to fixed values
        def q_net(self, observations: Any) -> Any:
            return q_values

    demonstrated = torch.tensor([0, 2, 0])
    # max(1.0, 0.5 + 0.8, 0.0 + 0.8) - 1.0; max(1.8, 1.3, 0.0) - 0.0; every gap >= 0.8: 0
    np.testing.assert_allclose(
        action_margin_loss(Fixed(), None, demonstrated, 0.8).numpy(), [0.3, 1.8, 0.0], atol=1e-6
    )
    model = PPO("MlpPolicy", gym.make("CartPole-v1"), device="cpu")
    with pytest.raises(TypeError, match="ActorCriticPolicy has no Q-network"):
        action_margin_loss(model.policy, torch.zeros((1, 4)), demonstrated[:1])


def test_dqn_pretraining_makes_the_demonstrated_actions_greedy() -> None:
    torch.set_num_threads(1)
    demos = record_demonstrations(gym.make("CartPole-v1"), cartpole_expert, 2, seed=0)
    settings = StableBaselinesSettings(
        learner="dqn", n_envs=1, timesteps=64, evaluation_episodes=1, horizon=20,
        learner_kwargs={"learning_starts": 16, "buffer_size": 500},
    )  # fmt: skip
    untrained = StableBaselinesInnerLoop(lambda: gym.make("CartPole-v1"), cartpole_features(),
                                         settings, seed=0)  # fmt: skip
    inner = StableBaselinesInnerLoop(lambda: gym.make("CartPole-v1"), cartpole_features(),
                                     dataclasses.replace(settings, pretrain_epochs=30), seed=0,
                                     demonstrations=demos)  # fmt: skip
    fitted = inner.initial_policy()
    observations, actions = demos.acting_observations, demos.actions.reshape(-1)

    def error(policy: Any) -> float:
        return float(np.mean(policy(observations).reshape(-1) != actions))

    assert error(fitted) < 0.5 * error(FrozenPolicy(untrained.new_model(0).policy))
    assert inner.pretrain_losses[-1] < 0.5 * inner.pretrain_losses[0]
    policy = inner.model.policy
    online, target = policy.q_net.state_dict(), policy.q_net_target.state_dict()
    for name in online:
        assert torch.equal(online[name], target[name])  # TD targets start from the fitted values
    # The values stay on the margin's scale (a likelihood would push logits apart unbounded).
    with torch.no_grad():
        q_values = policy.q_net(torch.as_tensor(observations, dtype=torch.float32)).numpy()
    gaps = np.abs(q_values[:, 1] - q_values[:, 0])
    assert np.median(gaps) < 5 * 0.8


# ---------------------------------------------------------------------- Monte Carlo errors
class CoinFlip(gym.Env[int, int]):
    """A coin: reset shows heads (1) or tails (0) with probability 1/2; one step ends it.

    The step shows the same side again. With one-hot features and gamma 1/2 an episode's
    discounted sum is 1.5 on the side shown: each feature is 1.5 * Bernoulli(1/2), sd 0.75.
    """

    observation_space = gym.spaces.Discrete(2)
    action_space = gym.spaces.Discrete(1)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.side = int(self.np_random.integers(2))
        return self.side, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        return self.side, 0.0, True, False, {}


def zeros(observations: np.ndarray) -> np.ndarray:
    return np.zeros(len(observations), dtype=np.int64)


def test_deterministic_dynamics_and_policy_give_a_standard_error_of_zero() -> None:
    chain = np.array([[[0, 1, 0], [0, 0, 1], [0, 0, 1]]], dtype=float)  # one action, 0 -> 1 -> 2
    mdp = ap.TabularMDP(chain, np.eye(3), [1.0, 0.0, 0.0], 0.9)
    estimate = monte_carlo_feature_expectations_env(
        [lambda: TabularEnv(mdp, max_episode_steps=20)] * 2, zeros,
        ap.OneHotFeatures(3), gamma=0.9, n_episodes=6, horizon=20, seed=0,
    )  # fmt: skip
    assert estimate.n_episodes == 6
    assert np.array_equal(estimate.standard_error, np.zeros(3))
    assert estimate.return_standard_error(np.ones(3)) == 0.0


def test_the_coin_flip_standard_error_is_the_closed_form() -> None:
    estimate = monte_carlo_feature_expectations_env(
        [CoinFlip] * 4, zeros, ap.OneHotFeatures(2), gamma=0.5, n_episodes=800, horizon=5, seed=3
    )
    sums = estimate.episode_sums
    assert sums is not None and sums.shape == (800, 2)
    assert set(np.unique(sums)) == {0.0, 1.5}
    # The estimator is the sample sd over sqrt(n); its expectation is 0.75 / sqrt(n).
    assert np.allclose(estimate.standard_error, sums.std(axis=0, ddof=1) / math.sqrt(800))
    assert np.allclose(estimate.standard_error, 0.75 / math.sqrt(800), rtol=0.05)
    # w . mu with w = (1, -1): per-episode returns are +/- 1.5, sd 1.5.
    assert estimate.return_standard_error([1.0, -1.0]) == pytest.approx(
        1.5 / math.sqrt(800), rel=0.05
    )
    # w = (1, 1): every episode returns 1.5, so the exact standard error is 0, while the bound
    # sum_j |w_j| se_j that holds without the per-episode sums is 2 * 0.75 / sqrt(n).
    assert estimate.return_standard_error([1.0, 1.0]) == pytest.approx(0.0, abs=1e-12)
    bound = ap.MonteCarloEstimate(estimate.mean, estimate.standard_error, 800, 5, 0.0)
    assert bound.return_standard_error([1.0, 1.0]) == pytest.approx(1.5 / math.sqrt(800), rel=0.05)


def coin_settings(**options: Any) -> StableBaselinesSettings:
    return StableBaselinesSettings(n_envs=2, evaluation_episodes=10, horizon=5, **options)


def coin_inner(**options: Any) -> StableBaselinesInnerLoop:
    return StableBaselinesInnerLoop(CoinFlip, ap.OneHotFeatures(2), coin_settings(**options),
                                    gamma=0.5)  # fmt: skip


def test_episodes_grow_until_the_standard_error_reaches_its_target() -> None:
    rng = np.random.default_rng(0)
    # pi_0 answers no w: the target is on ||se||_2 = 0.75 sqrt(2) / sqrt(n), n >= 113 for 0.1.
    response = coin_inner(max_evaluation_episodes=2_000, mu_standard_error_target=0.1).evaluate(
        zeros, rng
    )
    episodes = response.statistics["mu_episodes"]
    assert response.standard_error is not None
    assert float(np.linalg.norm(response.standard_error)) <= 0.1
    assert 100 <= episodes <= 400
    capped = coin_inner(max_evaluation_episodes=40, mu_standard_error_target=0.01).evaluate(
        zeros, rng
    )
    assert capped.statistics["mu_episodes"] == 40
    fixed = coin_inner().evaluate(zeros, rng)
    assert fixed.statistics["mu_episodes"] == 10
    assert fixed.standard_error is not None and fixed.standard_error.shape == (2,)
    with pytest.raises(ValueError, match="needs mu_standard_error_target"):
        coin_settings(max_evaluation_episodes=40)


# ---------------------------------------------------------------------- adaptive budget
def scripted(means: list[float], trend: RewardPlateau, window: int) -> Any:
    """A fake ``learn(n)`` feeding ``trend`` one window of reward ``means[i]`` per ``window`` steps.

    Returns it and the step counter.
    """
    used = [0]

    def learn(steps: int) -> None:
        for _ in range(steps // window):
            mean = means[min(used[0] // window, len(means) - 1)]
            used[0] += window
            if not trend({"rewards": np.full(window, mean)}, {}):
                return

    return learn, lambda: used[0]


@pytest.mark.parametrize(
    ("means", "patience", "expected_steps", "extensions"),
    [
        ([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0], None, 800, 4),  # climbs to the cap
        ([0.1, 0.2, 0.3, 0.4, 0.45, 0.45, 0.45, 0.45], None, 600, 2),  # levels off: stops
        ([0.5, 0.5, 0.5, 0.5, 0.5, 0.5], None, 400, 0),  # flat: the base budget only
        ([0.5, 0.4, 0.3, 0.2, 0.1], 2, 300, 0),  # falling: patience stops within the base
    ],
)
def test_the_budget_extends_while_climbing_and_stops_on_a_plateau(
    means: list[float], patience: int | None, expected_steps: int, extensions: int
) -> None:
    trend = RewardPlateau(patience, check_every=100, min_improvement=0.01, normalized=None)
    learn, used = scripted(means, trend, 100)
    done = train_adaptively(learn, trend, used, timesteps=400, max_timesteps=800, chunk=100)
    assert (used(), done) == (expected_steps, extensions)


def test_the_inner_loop_reports_the_extended_steps() -> None:
    torch.set_num_threads(1)
    mdp = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)
    settings = StableBaselinesSettings(
        n_envs=2, timesteps=128, max_timesteps=512, check_every=64, min_improvement=0.0,
        evaluation_episodes=2, horizon=30,
        learner_kwargs={"n_steps": 32, "batch_size": 64, "n_epochs": 1},
    )  # fmt: skip
    inner = StableBaselinesInnerLoop(lambda: TabularEnv(mdp, max_episode_steps=30),
                                     ap.OneHotFeatures(6), settings, gamma=0.9, seed=0)  # fmt: skip
    response = inner.best_response(np.eye(6)[0], np.random.default_rng(0))
    steps, extensions = response.statistics["environment_steps"], response.statistics["extensions"]
    assert 128 <= steps <= 512 and steps == 128 + 64 * extensions
    assert response.statistics["return_on_w"] == pytest.approx(response.feature_expectations[0])
    with pytest.raises(ValueError, match="max_timesteps"):
        dataclasses.replace(settings, timesteps=100, max_timesteps=50)


# ---------------------------------------------------------------------- command line
def test_learn_command_exposes_the_levers(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from apprenticeship.cli import main

    torch.set_num_threads(1)
    env = gym.make("CartPole-v1")
    record_demonstrations(env, cartpole_expert, 2, seed=0, max_steps=100).save(
        tmp_path / "expert.npz"
    )
    out = tmp_path / "run"
    arguments = ["learn", "--env", "CartPole-v1", "--demos", str(tmp_path / "expert.npz"),
                 "--features", "rbf:2", "--timesteps", "128", "--max-timesteps", "256",
                 "--n-envs", "2", "--max-iterations", "1", "--mu-episodes", "2",
                 "--mu-max-episodes", "6", "--mu-target", "0.0001", "--pretrain-epochs", "3",
                 "--scaled-eps", "0", "--out", str(out), "--no-plots", "--json"]  # fmt: skip
    assert main(arguments) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["pretrain_epochs"] == 3 and 128 <= summary["environment_steps"] <= 256
    result = ap.ApprenticeshipResult.load(out)
    assert result.policies[0] == "FrozenPolicy(ActorCriticPolicy)"  # pi_0: the fitted actor
    # The target is out of reach: every mu used the cap of 6 episodes; t has its error.
    assert [r.statistics["mu_episodes"] for r in result.history] == [6.0, 6.0]
    assert summary["margin_standard_error"] == result.history[-1].margin_standard_error > 0


# ---------------------------------------------------------------------- relabelled replay buffer
def relabelling_dqn(
    demonstrations: ap.Demonstrations | None = None, **options: Any
) -> StableBaselinesInnerLoop:
    """DQN on CartPole (episodes terminate) that only collects: learning starts after 10,000.

    ``demonstrations`` are replayed (``replay_demonstrations``) in every new buffer.
    """
    settings = StableBaselinesSettings(
        learner="dqn", n_envs=2, timesteps=200, evaluation_episodes=1, horizon=10,
        learner_kwargs={"learning_starts": 10_000, "buffer_size": 1_000},
        replay_demonstrations=demonstrations is not None, **options,
    )  # fmt: skip
    return StableBaselinesInnerLoop(lambda: gym.make("CartPole-v1"), cartpole_features(),
                                    settings, gamma=0.9, seed=0,
                                    demonstrations=demonstrations)  # fmt: skip


def buffer_rewards_under(inner: StableBaselinesInnerLoop, weights: np.ndarray) -> np.ndarray:
    """The wrapper's reward definition applied to every stored transition, by hand."""
    buffer = inner.model.replay_buffer
    rows = buffer.size()
    observations = buffer.observations[:rows].reshape(-1, 4)
    following = buffer.next_observations[:rows].reshape(-1, 4)
    terminated = (buffer.dones[:rows] * (1 - buffer.timeouts[:rows])).reshape(-1) > 0
    phi, phi_next = inner.features(observations), inner.features(following)
    return (phi @ weights + 0.9 * terminated * (phi_next @ weights)).reshape(rows, -1)


def test_relabelled_buffer_keeps_its_transitions_with_the_new_w_rewards() -> None:
    inner = relabelling_dqn(relabel_replay_buffer=True)
    rng = np.random.default_rng(0)
    first_w = np.linspace(-1.0, 1.0, inner.n_features)
    inner.best_response(first_w, rng)
    buffer = inner.model.replay_buffer
    rows = buffer.size()
    assert rows * 2 == 200
    terminated = buffer.dones[:rows] * (1 - buffer.timeouts[:rows])
    assert terminated.sum() >= 2  # random actions end CartPole episodes: the terminal term counts
    # What the wrapper gave while training equals the definition applied to the stored data.
    np.testing.assert_allclose(buffer.rewards[:rows], buffer_rewards_under(inner, first_w),
                               rtol=1e-5, atol=1e-6)  # fmt: skip
    kept = buffer.observations[:rows].copy()
    second_w = np.cos(np.arange(inner.n_features))
    inner.best_response(second_w, rng)
    assert buffer.size() == 2 * rows  # nothing emptied: the first w's transitions are still there
    np.testing.assert_array_equal(buffer.observations[:rows], kept)
    expected = buffer_rewards_under(inner, second_w)
    assert not np.allclose(expected[:rows], buffer_rewards_under(inner, first_w)[:rows])
    np.testing.assert_allclose(buffer.rewards[: 2 * rows], expected, rtol=1e-5, atol=1e-6)
    # Without the option the buffer holds the second w's transitions only.
    emptied = relabelling_dqn()
    emptied.best_response(first_w, rng)
    emptied.best_response(second_w, rng)
    assert emptied.model.replay_buffer.size() == rows


def test_a_relabelling_checkpoint_restores_the_buffer(tmp_path) -> None:  # type: ignore[no-untyped-def]
    inner = relabelling_dqn(relabel_replay_buffer=True)
    inner.best_response(np.full(inner.n_features, 0.3), np.random.default_rng(0))
    inner.save_checkpoint(tmp_path / "inner")
    restored = relabelling_dqn(relabel_replay_buffer=True)
    restored.load_checkpoint(tmp_path / "inner")
    before, after = inner.model.replay_buffer, restored.model.replay_buffer
    assert (after.pos, after.full) == (before.pos, before.full) == (100, False)
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(after, name), getattr(before, name))


def test_relabelling_refuses_ppo() -> None:
    with pytest.raises(ValueError, match="PPO has none"):
        StableBaselinesSettings(learner="ppo", relabel_replay_buffer=True)


# ---------------------------------------------------------------------- demonstrations, replayed
def cartpole_demonstrations() -> ap.Demonstrations:
    """One terminated episode and one truncated after 7 steps: 17 transitions.

    The first always pushes right, the second is the balancing expert's. 17 is odd, so 2 columns
    leave a partial last row.
    """
    env = gym.make("CartPole-v1")
    falling = record_demonstrations(env, lambda observation: 1, 1, seed=3)
    balancing = record_demonstrations(env, cartpole_expert, 1, seed=4, max_steps=7)
    env.close()
    assert falling[0].terminated and balancing[0].truncated and not balancing[0].terminated
    demos = ap.Demonstrations.from_trajectories([falling[0], balancing[0]])
    assert demos.n_transitions % 2 == 1
    return demos


def test_demonstrations_enter_the_buffer_as_transitions_with_w_rewards() -> None:
    demos = cartpole_demonstrations()
    n = demos.n_transitions
    rows = (n + 1) // 2
    for relabel in (True, False):
        inner = relabelling_dqn(demos, relabel_replay_buffer=relabel)
        first_w = np.linspace(-1.0, 1.0, inner.n_features)
        inner.best_response(first_w, np.random.default_rng(0))
        buffer = inner.model.replay_buffer
        assert buffer.size() == rows + 100  # the demonstrations' rows, then 200 own steps
        flat = buffer.observations[:rows].reshape(-1, 4)
        np.testing.assert_allclose(flat[:n], demos.acting_observations, rtol=1e-6)
        np.testing.assert_allclose(flat[n], demos.acting_observations[0], rtol=1e-6)  # padding
        following = buffer.next_observations[:rows].reshape(-1, 4)[:n]
        ends = np.cumsum(demos.lengths) - 1
        last_observations = demos.observations[demos.offsets[1:] + np.arange(len(demos))]
        np.testing.assert_allclose(following[ends], last_observations, rtol=1e-6)
        np.testing.assert_array_equal(buffer.actions[:rows].reshape(-1)[:n], demos.actions)
        dones = buffer.dones[:rows].reshape(-1)[:n]
        timeouts = buffer.timeouts[:rows].reshape(-1)[:n]
        assert np.flatnonzero(dones).tolist() == ends.tolist()
        assert np.flatnonzero(timeouts).tolist() == [ends[1]]  # only the truncated episode
        expected = buffer_rewards_under(inner, first_w)
        np.testing.assert_allclose(buffer.rewards[: buffer.size()], expected, rtol=1e-5, atol=1e-6)
        # The next w: kept and relabelled, or stored again in the emptied buffer.
        second_w = np.cos(np.arange(inner.n_features))
        inner.best_response(second_w, np.random.default_rng(0))
        assert buffer.size() == (rows + 200 if relabel else rows + 100)
        np.testing.assert_allclose(buffer.observations[:rows].reshape(-1, 4)[:n],
                                   demos.acting_observations, rtol=1e-6)  # fmt: skip
        expected = buffer_rewards_under(inner, second_w)
        np.testing.assert_allclose(buffer.rewards[: buffer.size()], expected, rtol=1e-5, atol=1e-6)


def test_demonstrated_box_actions_are_stored_scaled_as_sb3_stores_them() -> None:
    from stable_baselines3 import SAC

    env = gym.make("Pendulum-v1")
    model = SAC("MlpPolicy", env, buffer_size=10, learning_starts=10, device="cpu", seed=0)
    observations = np.tile(np.array([[1.0, 0.0, 0.5]]), (4, 1))
    demos = ap.Demonstrations.from_trajectories(
        [ap.Trajectory(observations=observations, actions=[[-2.0], [0.0], [2.0]])]
    )
    assert add_demonstrations_to_replay_buffer(model.replay_buffer, demos, env.action_space) == 3
    np.testing.assert_allclose(model.replay_buffer.actions[:3, 0, 0], [-1.0, 0.0, 1.0])
    assert model.replay_buffer.pos == 3 and not model.replay_buffer.full
    long = ap.Demonstrations.from_trajectories(
        [ap.Trajectory(observations=np.tile(observations[:1], (12, 1)), actions=np.zeros((11, 1)))]
    )
    with pytest.raises(ValueError, match="raise buffer_size"):
        add_demonstrations_to_replay_buffer(model.replay_buffer, long, env.action_space)
    env.close()


def test_learn_command_stops_within_the_margins_noise(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from apprenticeship.cli import main

    env = gym.make("CartPole-v1")
    record_demonstrations(env, cartpole_expert, 3, seed=0, max_steps=30).save(
        tmp_path / "expert.npz"
    )
    common = ["learn", "--env", "CartPole-v1", "--demos", str(tmp_path / "expert.npz"),
              "--features", "rbf:2", "--timesteps", "64", "--n-envs", "2", "--mu-episodes", "2",
              "--max-iterations", "1", "--scaled-eps", "0", "--no-plots", "--json"]  # fmt: skip
    # pi_0's margin is within 1e6 standard errors of eps: no best response is trained.
    assert main([*common, "--stop-within-noise", "1e6", "--out", str(tmp_path / "a")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["stop_reason"], summary["iterations"]) == ("within noise", 0)
    assert summary["environment_steps"] == 0 and summary["margin_standard_error"] > 0
    assert main([*common, "--stop-within-noise", "0", "--out", str(tmp_path / "b")]) == 0
    assert json.loads(capsys.readouterr().out)["stop_reason"] == "max_iterations"


def test_learn_command_pretrains_dqn_and_replays_demonstrations_in_a_relabelled_buffer(
    tmp_path, capsys
) -> None:  # type: ignore[no-untyped-def]
    import json

    from apprenticeship.cli import main
    from apprenticeship.data.storage import CommittedDirectory
    from apprenticeship.experiments.learn_gym import RUN_KIND

    torch.set_num_threads(1)
    env = gym.make("CartPole-v1")
    demos = record_demonstrations(env, cartpole_expert, 2, seed=0, max_steps=25)
    demos.save(tmp_path / "expert.npz")
    out = tmp_path / "run"
    arguments = ["learn", "--env", "CartPole-v1", "--demos", str(tmp_path / "expert.npz"),
                 "--features", "rbf:2", "--inner", "dqn", "--relabel-replay-buffer",
                 "--replay-demonstrations", "--pretrain-epochs", "2", "--timesteps", "64",
                 "--n-envs", "2", "--max-iterations", "1", "--mu-episodes", "1",
                 "--scaled-eps", "0", "--out", str(out), "--no-plots", "--json"]  # fmt: skip
    assert main(arguments) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["relabel_replay_buffer"] and summary["replay_demonstrations"]
    assert summary["pretrain_epochs"] == 2
    pi_0 = ap.ApprenticeshipResult.load(out).policies[0]
    assert pi_0 == "FrozenPolicy(DQNPolicy)"  # the Q-network fitted to the demonstrations
    stored = CommittedDirectory.open(out, RUN_KIND).read_npz("inner/replay_buffer.npz")
    # 50 demonstrated transitions in 25 rows of 2 columns, then the learner's 64 steps.
    assert stored["observations"].shape[:2] == (25 + 32, 2)
    np.testing.assert_allclose(stored["observations"][:25].reshape(-1, 4),
                               demos.acting_observations, rtol=1e-6)  # fmt: skip
    np.testing.assert_array_equal(stored["actions"][:25].reshape(-1), demos.actions)


def test_replay_demonstrations_refuse_ppo() -> None:
    with pytest.raises(ValueError, match="PPO has none"):
        StableBaselinesSettings(learner="ppo", replay_demonstrations=True)


def test_buffers_without_next_observations_are_refused_by_name() -> None:
    from stable_baselines3 import DQN

    demos = cartpole_demonstrations()
    for name in ("relabel_replay_buffer", "replay_demonstrations"):
        with pytest.raises(ValueError, match=f"{name} needs the stored next observations"):
            StableBaselinesSettings(
                learner="dqn", learner_kwargs={"optimize_memory_usage": True}, **{name: True}
            )
    env = gym.make("CartPole-v1")
    buffer = DQN(
        "MlpPolicy",
        env,
        buffer_size=10,
        optimize_memory_usage=True,
        replay_buffer_kwargs={"handle_timeout_termination": False},
        device="cpu",
    ).replay_buffer
    assert not hasattr(buffer, "next_observations")  # SB3 reads them off the next row
    with pytest.raises(ValueError, match="cannot relabel a ReplayBuffer"):
        relabel_replay_buffer(buffer, cartpole_features(), np.ones(81), (4,), gamma=0.9)
    with pytest.raises(ValueError, match="cannot store demonstrations in a ReplayBuffer"):
        add_demonstrations_to_replay_buffer(buffer, demos, env.action_space)
    env.close()
