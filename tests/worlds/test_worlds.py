"""The paper's gridworld, the sparse weight sampler, random MDPs and Gymnasium toy-text models."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import apprenticeship as ap


@pytest.fixture(scope="module")
def paper_grid() -> ap.TabularMDP:
    return ap.gridworld()


def test_gridworld_has_the_papers_structure(paper_grid: ap.TabularMDP) -> None:
    mdp = paper_grid
    assert (mdp.n_states, mdp.n_actions, mdp.n_features, mdp.gamma) == (16_384, 4, 64, 0.99)
    np.testing.assert_allclose(mdp.initial, 1 / 16_384)
    features = mdp.features
    assert sp.issparse(features)
    # Indicator features: exactly one 1 per state, each macrocell holds 16 x 16 = 256 states.
    assert features.nnz == 16_384 and (features.data == 1).all()
    np.testing.assert_array_equal(np.asarray(features.sum(axis=0)).ravel(), 256)
    np.testing.assert_array_equal(features.indices, ap.macrocell_of_states(128, 16))
    np.testing.assert_allclose(np.asarray(mdp.transitions.sum(axis=1)).ravel(), 1.0, atol=1e-14)


def test_gridworld_noise_and_walls(paper_grid: ap.TabularMDP) -> None:
    size = 128
    interior = 40 * size + 70
    north, east, south, west = 0, 1, 2, 3
    row = paper_grid.transition_matrix(east)[interior].toarray().ravel()
    # Intended move 0.7 + 0.3 / 4; each other compass move 0.3 / 4.
    assert row[interior + 1] == pytest.approx(0.775)
    for neighbour in (interior - size, interior + size, interior - 1):
        assert row[neighbour] == pytest.approx(0.075)
    assert row[interior] == 0.0
    # Top-left corner, moving north: the wall keeps the agent in place for north and west moves.
    corner = paper_grid.transition_matrix(north)[0].toarray().ravel()
    assert corner[0] == pytest.approx(0.775 + 0.075)
    assert corner[1] == pytest.approx(0.075) and corner[size] == pytest.approx(0.075)
    assert paper_grid.transition_matrix(west)[0].toarray().ravel()[0] == pytest.approx(0.85)
    assert paper_grid.transition_matrix(south)[0].toarray().ravel()[size] == pytest.approx(0.775)


def test_gridworld_slip_excluding_intended() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4, slip=0.3, slip_includes_intended=False)
    row = mdp.transition_matrix(1)[3 * 8 + 3].toarray().ravel()
    assert row[3 * 8 + 4] == pytest.approx(0.7)
    assert row[2 * 8 + 3] == pytest.approx(0.1)


def test_gridworld_argument_errors() -> None:
    with pytest.raises(ValueError, match="multiple of macrocell_size"):
        ap.gridworld(size=10, macrocell_size=4)
    with pytest.raises(ValueError, match="slip must be a probability"):
        ap.gridworld(size=8, macrocell_size=4, slip=1.5)


def test_sparse_weights_follow_the_paper() -> None:
    rng = np.random.default_rng(0)
    draws = np.array([ap.sample_sparse_weights(64, rng) for _ in range(2000)])
    np.testing.assert_allclose(draws.sum(axis=1), 1.0)
    assert (draws >= 0).all()
    # About 10% of the weights are non-zero (slightly more: all-zero draws are redrawn).
    assert 0.09 < (draws > 0).mean() < 0.11
    again = np.array([ap.sample_sparse_weights(64, np.random.default_rng(0)) for _ in range(2)])
    np.testing.assert_array_equal(again[0], again[1])
    with pytest.raises(TypeError, match=r"numpy\.random\.Generator"):
        ap.sample_sparse_weights(64, 0)  # type: ignore[arg-type]


def test_random_mdp_is_reproducible_and_valid() -> None:
    first = ap.random_mdp(200, 3, 5, branching=4, seed=11)
    second = ap.random_mdp(200, 3, 5, branching=4, seed=np.random.default_rng(11))
    assert (first.transitions != second.transitions).nnz == 0
    np.testing.assert_array_equal(first.features, second.features)
    assert np.diff(first.transitions.indptr).tolist() == [4] * 600
    assert first.features.max() <= 1 / np.sqrt(5)
    with pytest.raises(ValueError, match="branching"):
        ap.random_mdp(3, 2, 2, branching=4)


gymnasium = pytest.importorskip("gymnasium")


@pytest.mark.parametrize("name", ["FrozenLake-v1", "CliffWalking-v1", "Taxi-v4"])
def test_toy_text_models_match_the_environment(name: str) -> None:
    env = gymnasium.make(name)
    model = env.unwrapped.P
    mdp = ap.from_gymnasium(env)
    terminal = {s2 for s in model for a in model[s] for (_, s2, _, done) in model[s][a] if done}
    assert mdp.n_states == env.observation_space.n and mdp.n_actions == env.action_space.n
    assert mdp.n_features == mdp.n_states  # one-hot
    np.testing.assert_allclose(mdp.initial, env.unwrapped.initial_state_distrib)
    for state in range(mdp.n_states):
        for action in range(mdp.n_actions):
            row = mdp.transitions[state * mdp.n_actions + action].toarray().ravel()
            if state in terminal:
                assert row[state] == 1.0  # absorbing
                continue
            expected = np.zeros(mdp.n_states)
            for probability, next_state, _, _ in model[state][action]:
                expected[next_state] += probability
            np.testing.assert_allclose(row, expected, atol=1e-12)


def test_frozen_lake_sink_counts_terminal_states_once() -> None:
    env = gymnasium.make("FrozenLake-v1", is_slippery=False)
    mdp = ap.from_gymnasium(env, terminal="sink", gamma=0.9)
    assert mdp.n_states == 17 and mdp.n_features == 16
    # Walk right from the start: 0 -> 1 -> 2 -> 3 -> 7 (down), 7 is a hole.
    right, down = 2, 1
    actions = np.full(17, right)
    actions[3] = down
    policy = ap.TabularPolicy.deterministic(actions, 4)
    mu = ap.feature_expectations(mdp, policy)
    expected = np.zeros(16)
    for t, state in enumerate([0, 1, 2, 3, 7]):
        expected[state] += 0.9**t
    np.testing.assert_allclose(mu, expected, atol=1e-12)
    # The same episode recorded as a terminated trajectory gives the same empirical mu.
    demos = ap.Demonstrations.from_trajectories(
        [
            ap.Trajectory(
                observations=[0, 1, 2, 3, 7], actions=[2, 2, 2, 1], terminated=True, truncated=False
            )
        ]
    )
    np.testing.assert_allclose(
        ap.empirical_feature_expectations(demos, mdp.features[:16], 0.9), expected
    )


def test_from_gymnasium_custom_features_and_errors() -> None:
    env = gymnasium.make("FrozenLake-v1")
    rows, cols = np.divmod(np.arange(16), 4)
    mdp = ap.from_gymnasium(
        env, features=lambda s: np.stack([rows[s] / 3, cols[s] / 3], 1) / np.sqrt(2)
    )
    assert mdp.n_features == 2
    with pytest.raises(ValueError, match=r"env\.unwrapped\.P"):
        ap.from_gymnasium(gymnasium.make("CartPole-v1"))
    with pytest.raises(ValueError, match="terminal must be"):
        ap.from_gymnasium(env, terminal="reset")  # type: ignore[arg-type]
