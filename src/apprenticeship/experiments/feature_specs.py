"""Feature specifications: the ``--features`` spellings of a Gymnasium run, and ``auto``.

The spellings: ``auto`` (the default: what :func:`auto_feature_spec` picks for the
observation space), ``onehot`` (``Discrete`` observations), ``rbf`` or ``rbf:N`` (``N`` centres
per dimension, default 5, ``N ** d`` features), ``rbf-each`` or ``rbf-each:N`` (``N`` centres
along each dimension, ``N * d`` features:
:class:`~apprenticeship.features.PerDimensionRadialBasisFeatures`), ``tile`` or ``tile:T:N``
(``T`` tilings of ``N`` tiles per dimension, default 8 and 8), or the name of a feature set
written for a known task (:mod:`apprenticeship.envs.task_features`: ``cartpole``, ``acrobot``,
``mountaincar``, ``pendulum``). ``rbf``, ``rbf-each`` and ``tile`` need a range per dimension: the
observation space's bounds, then ``low``/``high`` where given (``inf`` keeps a bound open), and
the bounds still infinite are taken from the demonstrations' observations
(:func:`~apprenticeship.features.range_from_data`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from apprenticeship.features import (
    DEFAULT_CENTERS,
    PRODUCT_FEATURE_LIMIT,
    FeatureMap,
    OneHotFeatures,
    PerDimensionRadialBasisFeatures,
    RadialBasisFeatures,
    TileCoding,
    check_feature_map,
    is_discrete_space,
    product_fits,
    range_from_data,
    unsupported_space_message,
)

__all__ = [
    "AUTO_FEATURES",
    "FeatureChoice",
    "auto_feature_spec",
    "feature_map_for_environment",
    "parse_feature_spec",
]


#: The feature specification that lets the observation space choose (:func:`auto_feature_spec`).
AUTO_FEATURES = "auto"


@dataclass(frozen=True)
class FeatureChoice:
    """The feature specification ``auto`` resolved to for a space, and why.

    Attributes:
        spec: a concrete specification (``onehot``, ``rbf:5`` or ``rbf-each:5``).
        reason: one sentence saying why (shown by ``learn``).
    """

    spec: str
    reason: str


def auto_feature_spec(observation_space: Any) -> FeatureChoice:
    """What ``--features auto`` means for ``observation_space``.

    ``onehot`` for a ``Discrete`` space; for a ``Box`` of ``d`` dimensions, ``rbf:5`` (``5 ** d``
    features) while that is at most
    :data:`~apprenticeship.features.PRODUCT_FEATURE_LIMIT`, else ``rbf-each:5`` (``5 d``): the
    rule of :func:`~apprenticeship.features.features_for_space`.

    Raises:
        ValueError: any other space, naming the fixes.
    """
    if is_discrete_space(observation_space):
        return FeatureChoice("onehot", f"a Discrete({int(observation_space.n)}) observation")
    if not (hasattr(observation_space, "low") and hasattr(observation_space, "high")):
        raise ValueError(unsupported_space_message(observation_space))
    dimensions = int(np.asarray(observation_space.low).size)
    product = DEFAULT_CENTERS**dimensions
    if product_fits(dimensions):
        return FeatureChoice(
            f"rbf:{DEFAULT_CENTERS}",
            f"{dimensions} observation numbers: a grid of {product:,} centres (at most "
            f"{PRODUCT_FEATURE_LIMIT})",
        )
    return FeatureChoice(
        f"rbf-each:{DEFAULT_CENTERS}",
        f"{dimensions} observation numbers: rbf:{DEFAULT_CENTERS} would make {product:,} "
        f"features, more than {PRODUCT_FEATURE_LIMIT}; {DEFAULT_CENTERS} centres along each "
        f"number make {DEFAULT_CENTERS * dimensions:,}",
    )


def parse_feature_spec(
    spec: str,
    observation_space: Any,
    low: Any = None,
    high: Any = None,
    *,
    observations: Any = None,
) -> FeatureMap:
    """Build a feature map from a specification (``auto``, ``rbf-each:5``, ...: see the module).

    ``rbf``/``rbf-each``/``tile`` bounds: ``low``/``high`` where finite, else the space's, and
    the ones still infinite from ``observations`` (when given).
    """
    from apprenticeship.envs.task_features import NAMED_FEATURES, named_features

    if spec in NAMED_FEATURES:
        return named_features(spec)
    if spec == AUTO_FEATURES:
        spec = auto_feature_spec(observation_space).spec
    name, *numbers = spec.split(":")
    try:
        values = [int(number) for number in numbers]
    except ValueError as error:
        raise ValueError(f"feature spec {spec!r}: numbers must be integers") from error
    if name == "onehot" and not values:
        if not hasattr(observation_space, "n"):
            raise ValueError(
                "onehot features need a Discrete observation space; for a Box space use rbf "
                "(e.g. rbf:5), rbf-each (e.g. rbf-each:5, for many dimensions), tile (e.g. "
                f"tile:8:8), auto or a named feature set ({', '.join(NAMED_FEATURES)})"
            )
        return OneHotFeatures(int(observation_space.n))
    if name in ("rbf", "rbf-each", "tile"):
        lower, upper = _range(name, observation_space, low, high, observations)
        if name == "rbf" and len(values) <= 1:
            return RadialBasisFeatures(lower, upper, *(values or [DEFAULT_CENTERS]))
        if name == "rbf-each" and len(values) <= 1:
            return PerDimensionRadialBasisFeatures(lower, upper, *(values or [DEFAULT_CENTERS]))
        if name == "tile" and len(values) in (0, 2):
            tilings, tiles = values or [8, 8]
            return TileCoding(lower, upper, n_tilings=tilings, tiles_per_dimension=tiles)
    raise ValueError(
        f"unknown feature spec {spec!r}: use auto, onehot, rbf, rbf:N, rbf-each, rbf-each:N, "
        f"tile, tile:TILINGS:TILES or a named feature set ({', '.join(NAMED_FEATURES)})"
    )


def _range(name: str, space: Any, low: Any, high: Any, observations: Any) -> tuple[Any, Any]:
    """The given bounds over the space's, the open ones then taken from ``observations``."""
    if not (hasattr(space, "low") and hasattr(space, "high")):
        fix = "use onehot there" if hasattr(space, "n") else unsupported_space_message(space)
        raise ValueError(f"{name} features need a Box observation space; {fix}")
    lower = np.array(space.low, dtype=np.float64).reshape(-1)
    upper = np.array(space.high, dtype=np.float64).reshape(-1)
    for given, bound in ((low, lower), (high, upper)):
        if given is None:
            continue
        values = np.asarray(given, dtype=np.float64).reshape(-1)
        if values.size not in (1, bound.size):
            raise ValueError(
                f"the feature range has {values.size} dimensions; the observations have "
                f"{bound.size}: give one LOW:HIGH for all or one per dimension"
            )
        bound[:] = np.where(np.isfinite(values), values, bound)
    if observations is not None and not (np.isfinite(lower).all() and np.isfinite(upper).all()):
        lower, upper = range_from_data(lower, upper, observations)
    return lower, upper


def feature_map_for_environment(
    env_id: str, spec: str, low: Any, high: Any, observations: np.ndarray
) -> tuple[FeatureMap, FeatureChoice | None]:
    """The feature map ``spec`` names, checked on observations, and what ``auto`` chose.

    On the demonstrations' observations and on samples of the observation space.
    """
    import gymnasium

    probe = gymnasium.make(env_id)
    try:
        from apprenticeship.envs.task_features import NAMED_FEATURES, named_features

        if spec in NAMED_FEATURES:
            named_features(spec, env_id)  # refuses a set written for another task
        space = probe.observation_space
        choice = auto_feature_spec(space) if spec == AUTO_FEATURES else None
        spec = spec if choice is None else choice.spec
        features = parse_feature_spec(spec, space, low, high, observations=observations)
        check_feature_map(features, observations)
        check_feature_map(features, space)
    finally:
        probe.close()
    return features, choice
