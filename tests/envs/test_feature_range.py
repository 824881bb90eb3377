"""Feature ranges taken from demonstrations (or given) for unbounded ``Box`` dimensions."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.envs.experts import scripted_expert
from apprenticeship.envs.rollouts import record_demonstrations
from apprenticeship.experiments.feature_specs import parse_feature_spec
from apprenticeship.features import parse_feature_range, range_from_data


@pytest.fixture(scope="module")
def cartpole_demos() -> ap.Demonstrations:
    env = gymnasium.make("CartPole-v1")
    return record_demonstrations(env, scripted_expert("cartpole-balance"), 2, seed=0,
                                 max_steps=100)  # fmt: skip


def test_only_infinite_bounds_come_from_data() -> None:
    data = np.array([[0.2, -1.0, 7.0], [0.4, 3.0, 7.0]])
    low, high = range_from_data([0.0, -np.inf, -np.inf], [1.0, np.inf, np.inf], data)
    # dim 0 finite: kept; dim 1: min/max -1, 3 with 5% of the spread 4 = 0.2 each side;
    # dim 2 constant: a margin of 0.05 each side keeps high > low.
    np.testing.assert_allclose(low, [0.0, -1.2, 6.95])
    np.testing.assert_allclose(high, [1.0, 3.2, 7.05])
    with pytest.raises(ValueError, match="dimensions"):
        range_from_data([0.0, 0.0], [1.0, 1.0], np.zeros((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        range_from_data([-np.inf], [np.inf], [[np.nan]])


def test_cartpole_rbf_without_data_is_the_old_error(cartpole_demos: ap.Demonstrations) -> None:
    space = gymnasium.make("CartPole-v1").observation_space
    with pytest.raises(ValueError, match="finite"):
        ap.features_for_space(space)
    features = ap.features_for_space(space, observations=cartpole_demos.observations,
                                     centers_per_dimension=3)  # fmt: skip
    assert features.n_features == 3**4
    np.testing.assert_allclose(features.low[[0, 2]], space.low[[0, 2]])  # type: ignore[attr-defined]
    assert np.isfinite(features.low).all()  # type: ignore[attr-defined]
    ap.check_feature_map(features, cartpole_demos.observations)
    ap.check_feature_map(features, space)  # huge sampled velocities clip into [0, 1]


@pytest.mark.parametrize("spec", ["rbf", "rbf:3", "tile", "tile:2:4"])
def test_feature_specs_on_cartpole_stay_in_range(
    spec: str, cartpole_demos: ap.Demonstrations
) -> None:
    space = gymnasium.make("CartPole-v1").observation_space
    features = parse_feature_spec(spec, space, observations=cartpole_demos.observations)
    values = features(cartpole_demos.observations)
    assert values.min() >= 0 and values.max() <= 1 + 1e-12
    assert np.linalg.norm(values, axis=1).max() <= 1 + 1e-12
    ap.check_feature_map(features, space)


def test_explicit_range_wins_where_finite(cartpole_demos: ap.Demonstrations) -> None:
    space = gymnasium.make("CartPole-v1").observation_space
    low, high = parse_feature_range("-1:1,-2:2,-inf:inf,-3:3")
    features = parse_feature_spec("rbf:2", space, low, high,
                                  observations=cartpole_demos.observations)  # fmt: skip
    np.testing.assert_allclose(features.low[[0, 1, 3]], [-1, -2, -3])  # type: ignore[attr-defined]
    assert features.low[2] == pytest.approx(space.low[2])  # type: ignore[attr-defined]
    one = parse_feature_spec("rbf:2", space, *parse_feature_range("-5:5"))
    np.testing.assert_allclose(one.low, -5)  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="4"):
        parse_feature_spec("rbf", space, *parse_feature_range("-1:1,-2:2"))


@pytest.mark.parametrize("text", ["", "1", "1:a", "2:1", "[[1]]"])
def test_malformed_ranges_are_clear_errors(text: str) -> None:
    with pytest.raises(ValueError, match="range"):
        parse_feature_range(text)
    assert parse_feature_range("[[0, 1], [-2, 2]]")[1].tolist() == [1.0, 2.0]
