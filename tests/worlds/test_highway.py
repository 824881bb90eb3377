"""The highway: its exact model, the Gymnasium environment, and the Table 1 reproduction."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.worlds import highway

gymnasium = pytest.importorskip("gymnasium")


def test_encoding_round_trip() -> None:
    states = np.arange(highway.N_STATES)
    position, lanes = highway.decode(states)
    np.testing.assert_array_equal(highway.encode(position, lanes), states)
    assert position.max() == 4 and lanes.max() == highway.NO_CAR


def test_model_dynamics_by_hand() -> None:
    mdp = ap.highway_mdp(spawn_probability=0.25)
    assert (mdp.n_states, mdp.n_actions, mdp.n_features) == (6655, 5, 15)
    # Middle lane; a car 3 ahead in the left lane, none in the middle, one just behind on the
    # right (rel = +2, about to leave). Steering to the right lane moves one position.
    state = highway.encode([2], [[4, highway.NO_CAR, 9]])[0]
    row = mdp.transitions[state * 5 + 2].toarray().ravel()
    spawned = highway.encode([3], [[5, 0, highway.NO_CAR]])[0]
    not_spawned = highway.encode([3], [[5, highway.NO_CAR, highway.NO_CAR]])[0]
    # The right lane's car leaves; only the lane that was empty can spawn this step.
    assert row[spawned] == pytest.approx(0.25)
    assert row[not_spawned] == pytest.approx(0.75)
    assert np.count_nonzero(row) == 2
    # Two empty lanes spawn independently: four outcomes with product probabilities.
    empty = highway.encode([0], [[highway.NO_CAR, highway.NO_CAR, 2]])[0]
    outcomes = mdp.transitions[empty * 5 + 3].toarray().ravel()
    both = highway.encode([0], [[0, 0, 3]])[0]
    assert outcomes[both] == pytest.approx(0.25**2)
    assert np.count_nonzero(outcomes) == 4


def test_features() -> None:
    features = highway.highway_features().toarray() * highway.FEATURE_SCALE
    assert np.linalg.norm(features / highway.FEATURE_SCALE, axis=1).max() <= 1 + 1e-12
    np.testing.assert_array_equal(features[:, :5].sum(axis=1), 1)
    collision = highway.encode([1], [[7, highway.NO_CAR, highway.NO_CAR]])[0]  # rel 0, own lane
    assert features[collision, highway.COLLISION] == 1
    off_road = highway.encode([0], [[7, 7, 7]])[0]
    assert features[off_road, 5:].sum() == 0


def test_lane_chain_is_stationary() -> None:
    lane = highway.lane_code_distribution(0.2)
    assert lane.sum() == pytest.approx(1.0)
    # Cars take 10 steps to cross the view; an empty lane waits 1 / p = 5 steps on average.
    assert lane[highway.NO_CAR] == pytest.approx(1 / 3)
    mdp = ap.highway_mdp()
    # Traffic is independent of the own car: the start distribution's traffic is invariant.
    start = mdp.initial
    after = mdp.transition_matrix(1).T @ start
    _, lanes = highway.decode(np.arange(highway.N_STATES))
    for lane_index in range(3):
        before_marginal = np.bincount(lanes[:, lane_index], weights=start, minlength=11)
        after_marginal = np.bincount(lanes[:, lane_index], weights=after, minlength=11)
        np.testing.assert_allclose(after_marginal, before_marginal, atol=1e-12)


def test_environment_passes_the_checker_and_follows_the_model() -> None:
    from gymnasium.utils.env_checker import check_env

    import apprenticeship.envs  # noqa: F401 - registers the environment

    env = gymnasium.make("apprenticeship/Highway-v0", render_mode="rgb_array")
    check_env(env.unwrapped)
    observation, info = env.reset(seed=3)
    assert env.observation_space.contains(observation)
    assert env.render().shape == (160, 80, 3)
    mdp = env.unwrapped.model
    counts = np.zeros(highway.N_STATES)
    start = highway.encode([2], [[4, highway.NO_CAR, 9]])[0]
    for _ in range(2000):
        env.unwrapped._state = start
        _, reward, terminated, truncated, info = env.unwrapped.step(2)
        counts[info["state"]] += 1
        assert reward == 0.0 and not terminated and not truncated
    expected = mdp.transitions[start * 5 + 2].toarray().ravel()
    assert np.abs(counts / 2000 - expected).max() < 4 * np.sqrt(0.25 / 2000)
    weighted = gymnasium.make("apprenticeship/Highway-v0", reward_weights=np.eye(15)[3])
    weighted.reset(seed=0)
    _, reward, _, _, info = weighted.step(2)
    assert reward == pytest.approx(info["features"][3])
    assert gymnasium.spec("apprenticeship/Highway-v0").max_episode_steps == 1200


@pytest.mark.slow
def test_table1_reproduction(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from apprenticeship.cli import main

    out = tmp_path / "highway"
    assert main(["reproduce", "highway", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    styles = summary["styles"]
    assert set(styles) == {"nice", "nasty", "right lane nice", "right lane nasty", "middle lane"}
    for row in styles.values():
        # Every learned lane and collision feature within 0.05 of the expert's (scaled axis).
        assert np.abs(np.subtract(row["learned"], row["expert"])).max() <= 0.05
        assert sum(row["expert"][1:]) == pytest.approx(1.0)  # lateral time fractions
    # The paper's behaviour: the nasty drivers collide, the nice ones (almost) never.
    assert styles["nasty"]["learned"][0] > 0.1
    assert styles["right lane nasty"]["learned"][0] > 0.03
    assert styles["nice"]["learned"][0] < 0.01 and styles["right lane nice"]["learned"][0] < 0.01
    assert styles["middle lane"]["learned"][3] > 0.95
    assert (
        styles["right lane nice"]["learned"][4] > 0.5
        and styles["right lane nasty"]["learned"][5] > 0.5
    )
    assert (out / "table1.md").read_text().startswith("Table 1")
    pytest.importorskip("PIL")
    for slug in ("nice", "nasty", "middle_lane"):
        assert (out / f"{slug}_learned.gif").stat().st_size > 1000
        assert (out / f"{slug}_expert.gif").stat().st_size > 1000


def test_vector_observations_identify_the_state() -> None:
    from apprenticeship.envs.highway import HighwayFeatures, states_of, vector_observations

    states = np.arange(highway.N_STATES)
    vectors = vector_observations(states)
    assert vectors.shape == (highway.N_STATES, 7) and vectors.min() >= 0 and vectors.max() <= 1
    np.testing.assert_array_equal(states_of(vectors), states)
    position, lanes = highway.decode(states)
    np.testing.assert_array_equal(states_of(np.column_stack([position, lanes])), states)
    features = HighwayFeatures()(vectors)
    np.testing.assert_array_equal(features, highway.highway_features().toarray())
    with pytest.raises(ValueError, match="4 \\(discrete\\) or 7"):
        states_of(np.zeros((2, 5)))


def test_vector_environment_matches_the_model() -> None:
    from gymnasium.utils.env_checker import check_env

    import apprenticeship.envs as envs
    from apprenticeship.experiments.reproductions.highway import STYLES

    env = gymnasium.make("apprenticeship/HighwayVector-v0", reward_weights=STYLES["nice"])
    check_env(env.unwrapped)
    assert env.observation_space.shape == (7,)
    drive = envs.expert_policy(STYLES["nice"])
    model = ap.highway_mdp()
    optimal = ap.policy_iteration(model, np.asarray(STYLES["nice"])).policy.deterministic_actions
    observation, info = env.reset(seed=3)
    for _ in range(50):
        np.testing.assert_array_equal(
            envs.HighwayFeatures()(observation[None])[0], info["features"]
        )
        action = drive(observation)
        assert action == optimal[info["state"]]
        observation, reward, _, _, info = env.step(action)
        assert reward == pytest.approx(np.dot(STYLES["nice"], info["features"]))
