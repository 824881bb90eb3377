"""Per-dimension RBF features (``rbf-each``) and the default map's choice (``--features auto``)."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main
from apprenticeship.experiments.feature_specs import auto_feature_spec, parse_feature_spec
from apprenticeship.features import (
    DEFAULT_CENTERS,
    PRODUCT_FEATURE_LIMIT,
    PerDimensionRadialBasisFeatures,
    RadialBasisFeatures,
)


def box(dimensions: int, bound: float = 1.0) -> gymnasium.spaces.Box:
    return gymnasium.spaces.Box(-bound, bound, (dimensions,), np.float64)


@pytest.mark.parametrize("dimensions", [1, 2, 25, 300])
def test_values_lie_in_the_unit_interval_with_unit_norm(dimensions: int) -> None:
    rng = np.random.default_rng(dimensions)
    features = PerDimensionRadialBasisFeatures([-2.0] * dimensions, [3.0] * dimensions, 4)
    points = rng.uniform(-6.0, 7.0, size=(64, dimensions))  # many outside the bounds: clipped
    values = features(points)
    assert values.shape == (64, 4 * dimensions)
    assert values.min() > 0 and values.max() <= 1 / math.sqrt(dimensions) + 1e-12
    np.testing.assert_allclose(np.linalg.norm(values, axis=1), 1.0)
    ap.check_feature_map(features, points)


def test_the_size_grows_linearly_where_the_product_is_refused() -> None:
    for dimensions in (1, 3, 25, 1000):
        low, high = [0.0] * dimensions, [1.0] * dimensions
        assert PerDimensionRadialBasisFeatures(low, high, 5).n_features == 5 * dimensions
    with pytest.raises(ValueError, match="features"):
        RadialBasisFeatures([0.0] * 25, [1.0] * 25, 2)  # 2**25 centres
    with pytest.raises(ValueError, match="fewer centres"):
        PerDimensionRadialBasisFeatures([0.0] * 2, [1.0] * 2, 2**16)  # 131,072 features
    with pytest.raises(ValueError, match="sigma"):
        PerDimensionRadialBasisFeatures([0.0], [1.0], 3, sigma=0.0)


@pytest.mark.parametrize(("centers", "sigma"), [(1, None), (2, None), (5, None), (7, 0.3)])
def test_one_dimension_is_the_product_map(centers: int, sigma: float | None) -> None:
    points = np.linspace(-3.0, 4.0, 29)[:, None]  # past both bounds
    product = RadialBasisFeatures([-1.0], [2.0], centers, sigma)
    each = PerDimensionRadialBasisFeatures([-1.0], [2.0], centers, sigma)
    assert each.n_features == product.n_features == centers
    np.testing.assert_allclose(each(points), product(points), rtol=0, atol=1e-15)


def test_each_block_is_its_dimensions_one_dimensional_map() -> None:
    low, high = np.array([0.0, -5.0, 10.0]), np.array([1.0, 5.0, 30.0])
    points = np.random.default_rng(0).uniform(low - 1, high + 1, size=(40, 3))
    values = PerDimensionRadialBasisFeatures(low, high, 3)(points)
    for j in range(3):
        alone = RadialBasisFeatures(low[j : j + 1], high[j : j + 1], 3)(points[:, j : j + 1])
        np.testing.assert_allclose(values[:, 3 * j : 3 * j + 3], alone / math.sqrt(3))
    # 0 on [-5, 5] is the middle of the centres 0, 1/2, 1 of the unit interval (sigma = 1/2):
    # bumps exp(-(1/2)^2 / (2 (1/2)^2)) = e^-1/2, 1, e^-1/2, then divided by their norm
    at_centre = PerDimensionRadialBasisFeatures([-5.0], [5.0], 3)(np.array([[0.0]]))[0]
    block = np.array([math.exp(-0.5), 1.0, math.exp(-0.5)])
    np.testing.assert_allclose(at_centre, block / np.linalg.norm(block))


def test_the_automatic_choice_follows_the_product_size() -> None:
    largest = max(d for d in range(1, 20) if DEFAULT_CENTERS**d <= PRODUCT_FEATURE_LIMIT)
    assert auto_feature_spec(gymnasium.spaces.Discrete(6)).spec == "onehot"
    assert auto_feature_spec(box(largest)).spec == f"rbf:{DEFAULT_CENTERS}"
    choice = auto_feature_spec(box(largest + 1))
    assert choice.spec == f"rbf-each:{DEFAULT_CENTERS}"
    assert f"{DEFAULT_CENTERS ** (largest + 1):,}" in choice.reason
    assert isinstance(ap.features_for_space(box(largest)), RadialBasisFeatures)
    wide = ap.features_for_space(box(25, 3.0))
    assert isinstance(wide, PerDimensionRadialBasisFeatures)
    assert wide.n_features == DEFAULT_CENTERS * 25


def test_auto_takes_unbounded_ranges_from_the_demonstrations() -> None:
    space = gymnasium.spaces.Box(-np.inf, np.inf, (5, 5), np.float32)  # highway-env's layout
    observations = np.random.default_rng(1).normal(size=(50, 5, 5))
    features = parse_feature_spec("auto", space, observations=observations)
    assert isinstance(features, PerDimensionRadialBasisFeatures)
    assert features.n_features == 125
    flat = observations.reshape(50, 25)
    spread = flat.max(axis=0) - flat.min(axis=0)
    np.testing.assert_allclose(features.low, flat.min(axis=0) - 0.05 * spread)  # type: ignore[arg-type]
    assert parse_feature_spec("rbf-each:3", space, observations=observations).n_features == 75
    ap.check_feature_map(features, observations)


def test_unsupported_spaces_name_the_fix() -> None:
    with pytest.raises(ValueError, match="use onehot there"):
        parse_feature_spec("rbf-each", gymnasium.spaces.Discrete(4))
    tuple_space = gymnasium.spaces.Tuple((gymnasium.spaces.Discrete(2), box(2)))
    for build in (auto_feature_spec, ap.features_for_space):
        with pytest.raises(ValueError, match="FlattenObservation"):
            build(tuple_space)
    with pytest.raises(ValueError, match="FlattenObservation"):
        parse_feature_spec("rbf-each:2", gymnasium.spaces.MultiDiscrete([2, 3]))
    with pytest.raises(ValueError, match="FlattenObservation"):
        auto_feature_spec(gymnasium.spaces.MultiBinary(4))  # has n, but is not one integer
    with pytest.raises(ValueError, match="rbf-each:N"):
        parse_feature_spec("rbf-each:2:2", box(2))


def test_an_error_after_auto_is_still_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    with pytest.raises(SystemExit) as stop:
        main(["learn", "--env", "CartPole-v1", "--demos", __file__])  # not demonstrations
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("apprenticeship: error: cannot read demonstrations"), error
    assert "\n" not in error  # the choice is said only once the demonstrations are read
