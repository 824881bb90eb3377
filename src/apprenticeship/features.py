"""Feature maps ``phi(observation)`` for Gymnasium environments, in Abbeel & Ng's range.

A feature map declares ``n_features`` and maps a batch of observations, shape ``(n, ...)``, to
features of shape ``(n, k)`` in ``[0, 1]`` with ``||phi||_2 <= 1`` (the assumption behind the
apprenticeship guarantee). Built in:

* :class:`OneHotFeatures` for ``Discrete`` spaces;
* :class:`RadialBasisFeatures` for bounded ``Box`` spaces: Gaussian bumps on a grid of centres,
  normalised to unit length (``N ** d`` features: a product over the ``d`` dimensions);
* :class:`PerDimensionRadialBasisFeatures` for bounded ``Box`` spaces of many dimensions: ``N``
  Gaussian bumps along each dimension, concatenated (``N * d`` features);
* :class:`TileCoding` for bounded ``Box`` spaces: several offset grids, one active tile each,
  scaled by ``1 / sqrt(n_tilings)``;
* :class:`CallableFeatures` for a user function.

:func:`check_feature_map` validates any map on a sample of observations from a space and raises a
``ValueError`` naming what is wrong. Gymnasium is not imported here: spaces are duck-typed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import FEATURE_ATOL, check_positive_int

# Defined in type_aliases; importable from here as before.
from apprenticeship.type_aliases import FeatureFunction as FeatureFunction


@runtime_checkable
class FeatureMap(Protocol):
    """Anything with ``n_features`` that maps ``(n, ...)`` observations to ``(n, k)`` features."""

    @property
    def n_features(self) -> int:
        """The number of features ``k``."""

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The features of a batch of observations: ``(n, ...)`` to ``(n, k)``."""


@dataclass(frozen=True)
class OneHotFeatures:
    """The indicator of a ``Discrete(n)`` observation.

    Example:
        >>> import apprenticeship as ap
        >>> ap.OneHotFeatures(3)(np.array([2, 0]))
        array([[0., 0., 1.],
               [1., 0., 0.]])
    """

    n: int

    def __post_init__(self) -> None:
        check_positive_int(self.n, "n")

    @property
    def n_features(self) -> int:
        """The number of features: ``n``."""
        return self.n

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """One-hot rows of the integer observations, shape ``(n_observations, n)``.

        Raises:
            ValueError: an observation lies outside ``[0, n)``.
        """
        index = np.asarray(observations).reshape(-1)
        if index.size and (index.min() < 0 or index.max() >= self.n):
            raise ValueError(f"one-hot observations must lie in [0, {self.n})")
        return np.eye(self.n)[index.astype(np.int64)]


#: The most features an RBF or tile-coding map may have: every observation gets a dense row of
#: them. The defaults fit up to 6 dimensions (RBF: 5**6 = 15,625 centres) and 4 (tile coding:
#: 8 tilings of 8**4 tiles, 32,768).
MAX_FEATURES = 2**16


def check_feature_count(count: int, what: str, dimensions: int) -> None:
    """Refuse a feature map of more than :data:`MAX_FEATURES` features, before building it.

    ``count`` is a Python int: it cannot overflow.
    """
    if count > MAX_FEATURES:
        raise ValueError(
            f"{what} over {dimensions} dimensions make {count:,} features, more than the "
            f"{MAX_FEATURES:,} a feature map may have (each observation gets a dense row of "
            "them); use fewer centres or tiles per dimension"
        )


def _bounds(low: npt.ArrayLike, high: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    lower = np.asarray(low, dtype=np.float64).reshape(-1)
    upper = np.asarray(high, dtype=np.float64).reshape(-1)
    if lower.shape != upper.shape or lower.size == 0:
        raise ValueError("low and high must be non-empty arrays of the same shape")
    if not (np.isfinite(lower).all() and np.isfinite(upper).all()) or (upper <= lower).any():
        raise ValueError(
            "low and high must be finite with high > low in every dimension; for unbounded Box "
            "spaces (e.g. velocities) pass the range you expect to see, or take it from the "
            "demonstrations (apprenticeship.features.range_from_data)"
        )
    return lower, upper


def _unit_cube(observations: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Observations scaled into ``[0, 1]^d`` (clipped outside the bounds)."""
    points = np.asarray(observations, dtype=np.float64).reshape(-1, low.size)
    return np.clip((points - low) / (high - low), 0.0, 1.0)


@dataclass(frozen=True)
class RadialBasisFeatures:
    """Gaussian radial basis functions on a regular grid over ``[low, high]``.

    ``centers_per_dimension ** d`` centres; width ``sigma`` (default: the grid spacing) in the
    unit cube; each feature vector is divided by its Euclidean norm, so ``||phi||_2 = 1`` and
    every entry lies in ``(0, 1]``.
    """

    low: npt.ArrayLike
    high: npt.ArrayLike
    centers_per_dimension: int = 5
    sigma: float | None = None
    _centers: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lower, upper = _bounds(self.low, self.high)
        count = check_positive_int(self.centers_per_dimension, "centers_per_dimension")
        check_feature_count(count**lower.size, f"{count} RBF centres per dimension", lower.size)
        centers = np.array(list(itertools.product(_centre_grid(count), repeat=lower.size)))
        object.__setattr__(self, "low", lower)
        object.__setattr__(self, "high", upper)
        object.__setattr__(self, "_centers", centers)
        object.__setattr__(self, "sigma", _width(self.sigma, count))

    @property
    def n_features(self) -> int:
        """The number of features: one per centre."""
        return int(self._centers.shape[0])

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The Gaussian bumps of the observations, shape ``(n, n_features)``.

        The observations are first rescaled to the unit cube.
        """
        points = _unit_cube(observations, self.low, self.high)  # type: ignore[arg-type]
        assert self.sigma is not None
        bumps = _bumps(points, self._centers, self.sigma)
        return np.asarray(bumps / np.linalg.norm(bumps, axis=1, keepdims=True))


def _bumps(points: np.ndarray, centers: np.ndarray, sigma: float) -> np.ndarray:
    """``exp(-||x - c||^2 / (2 sigma^2))`` for each point and centre, in chunks of rows.

    ``points`` is ``(n, d)``, ``centers`` ``(k, d)``; the ``(rows, k, d)`` differences stay
    within about 128 MiB.
    """
    bumps = np.empty((points.shape[0], centers.shape[0]))
    rows = max(1, 2**24 // max(1, centers.size))
    for start in range(0, points.shape[0], rows):
        chunk = points[start : start + rows]
        squared = ((chunk[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
        bumps[start : start + rows] = np.exp(-squared / (2.0 * sigma**2))
    return bumps


def _centre_grid(count: int) -> np.ndarray:
    """``count`` evenly spaced centres on ``[0, 1]`` (one at ``0.5``)."""
    return np.linspace(0.0, 1.0, count) if count > 1 else np.array([0.5])


def _width(sigma: float | None, count: int) -> float:
    """``sigma``, or the grid spacing of ``count`` centres; refused unless positive."""
    width = sigma if sigma is not None else 1.0 / max(count - 1, 1)
    if not width > 0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    return float(width)


@dataclass(frozen=True)
class PerDimensionRadialBasisFeatures:
    """``centers_per_dimension`` Gaussian bumps along each dimension, concatenated.

    Each dimension is rescaled to ``[0, 1]`` by ``[low, high]`` and gets the one-dimensional
    bumps of :class:`RadialBasisFeatures` (the same centres and width ``sigma``), normalised to
    unit length; the ``d`` blocks are divided by ``sqrt(d)``, so ``||phi||_2 = 1`` and every
    entry lies in ``(0, 1 / sqrt(d)]``. ``N * d`` features instead of ``N ** d``: a reward
    ``w . phi`` is then a sum of one function per dimension (no interactions between
    dimensions), which is what keeps it small on observations of many numbers. On one
    dimension it is :class:`RadialBasisFeatures` with the same arguments.

    Example:
        >>> import apprenticeship as ap
        >>> ap.PerDimensionRadialBasisFeatures([0.0] * 25, [1.0] * 25, 5).n_features
        125
    """

    low: npt.ArrayLike
    high: npt.ArrayLike
    centers_per_dimension: int = 5
    sigma: float | None = None

    def __post_init__(self) -> None:
        lower, upper = _bounds(self.low, self.high)
        count = check_positive_int(self.centers_per_dimension, "centers_per_dimension")
        check_feature_count(count * lower.size, f"{count} RBF centres along each", lower.size)
        object.__setattr__(self, "low", lower)
        object.__setattr__(self, "high", upper)
        object.__setattr__(self, "sigma", _width(self.sigma, count))

    @property
    def n_features(self) -> int:
        """The number of features: ``centers_per_dimension * d``."""
        return int(self.centers_per_dimension * np.asarray(self.low).size)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The bumps of every dimension, shape ``(n, n_features)``, dimension by dimension.

        Columns ``j * N .. (j + 1) * N - 1`` are dimension ``j``'s ``N`` centres.
        """
        lower, upper = np.asarray(self.low), np.asarray(self.high)
        points = _unit_cube(observations, lower, upper)
        assert self.sigma is not None
        grid = _centre_grid(self.centers_per_dimension)
        bumps = _bumps(points.reshape(-1, 1), grid[:, None], self.sigma)
        bumps /= np.linalg.norm(bumps, axis=1, keepdims=True)
        return np.asarray(bumps.reshape(points.shape[0], -1) / math.sqrt(lower.size))


@dataclass(frozen=True)
class TileCoding:
    """``n_tilings`` offset grids of ``tiles_per_dimension ** d`` tiles, one active tile each.

    Each grid is offset by a fraction of a tile; the active tiles are scaled by
    ``1 / sqrt(n_tilings)`` (so ``||phi||_2 = 1``).
    """

    low: npt.ArrayLike
    high: npt.ArrayLike
    n_tilings: int = 8
    tiles_per_dimension: int = 8

    def __post_init__(self) -> None:
        lower, upper = _bounds(self.low, self.high)
        tilings = check_positive_int(self.n_tilings, "n_tilings")
        tiles = check_positive_int(self.tiles_per_dimension, "tiles_per_dimension")
        check_feature_count(
            tilings * tiles**lower.size,
            f"{tilings} tilings of {tiles} tiles per dimension",
            lower.size,
        )
        object.__setattr__(self, "low", lower)
        object.__setattr__(self, "high", upper)

    @property
    def n_features(self) -> int:
        """The number of features: ``n_tilings * tiles_per_dimension ** d``."""
        dimensions = np.asarray(self.low).size
        return int(self.n_tilings * self.tiles_per_dimension**dimensions)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The tile indicators of the observations, shape ``(n, n_features)``."""
        lower, upper = np.asarray(self.low), np.asarray(self.high)
        points = _unit_cube(observations, lower, upper)
        n_points, dimensions = points.shape
        tiles = self.tiles_per_dimension
        per_tiling = tiles**dimensions
        features = np.zeros((n_points, self.n_features))
        strides = tiles ** np.arange(dimensions - 1, -1, -1)
        for tiling in range(self.n_tilings):
            offset = tiling / (self.n_tilings * tiles)
            cells = np.clip(np.floor((points + offset) * tiles).astype(np.int64), 0, tiles - 1)
            features[np.arange(n_points), tiling * per_tiling + cells @ strides] = 1.0
        return features / math.sqrt(self.n_tilings)


@dataclass(frozen=True)
class CallableFeatures:
    """A user function ``(n, ...) -> (n, k)`` with its declared ``k``."""

    function: Callable[[np.ndarray], npt.ArrayLike]
    n_features: int

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """``function(observations)`` as a float64 array."""
        return np.asarray(self.function(observations), dtype=np.float64)


#: The fraction of the observed spread added on each side of a range taken from data.
DATA_RANGE_MARGIN = 0.05


def range_from_data(
    low: npt.ArrayLike,
    high: npt.ArrayLike,
    observations: npt.ArrayLike,
    *,
    margin: float = DATA_RANGE_MARGIN,
) -> tuple[np.ndarray, np.ndarray]:
    """``low`` and ``high`` with their non-finite entries taken from ``observations``.

    Only the dimensions whose bound is infinite (or NaN) change: there the bound becomes the
    observations' minimum (maximum) minus (plus) ``margin`` times their spread, at least
    ``margin`` itself when a dimension is constant. Finite bounds stay as given. Features built
    on the result still clip observations outside it into ``[0, 1]``.

    Example:
        >>> low, high = range_from_data([0.0, -np.inf], [1.0, np.inf], [[0.5, -2.0], [0.5, 2.0]])
        >>> low.tolist(), high.tolist()
        ([0.0, -2.2], [1.0, 2.2])
    """
    lower = np.array(low, dtype=np.float64).reshape(-1)
    upper = np.array(high, dtype=np.float64).reshape(-1)
    if lower.shape != upper.shape:
        raise ValueError("low and high must have the same shape")
    given = np.asarray(observations, dtype=np.float64)
    points = given.reshape(given.shape[0], -1) if given.ndim > 1 else given.reshape(-1, 1)
    if points.size == 0 or points.shape[1] != lower.size:
        raise ValueError(
            f"observations of {lower.size} dimensions are needed to take the feature range from "
            f"data, got an array of shape {given.shape}"
        )
    if not np.isfinite(points).all():
        raise ValueError("observations must be finite to take the feature range from them")
    if not margin >= 0:
        raise ValueError(f"margin must be non-negative, got {margin}")
    smallest, largest = points.min(axis=0), points.max(axis=0)
    pad = np.maximum(margin * (largest - smallest), margin if margin > 0 else 1e-6)
    lower = np.where(np.isfinite(lower), lower, smallest - pad)
    upper = np.where(np.isfinite(upper), upper, largest + pad)
    return lower, upper


def parse_feature_range(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as ``(low, high)`` arrays, from ``LOW:HIGH``, ``L1:H1,L2:H2,...`` or JSON.

    ``LOW:HIGH`` applies to every dimension, ``L1:H1,L2:H2,...`` gives one pair per dimension,
    or a JSON list of ``[low, high]`` pairs; ``inf``/``-inf`` keep a bound open.

    Example:
        >>> parse_feature_range("-1:1,-3:3")
        (array([-1., -3.]), array([1., 3.]))
    """
    import json

    shown = text if len(text) <= 80 else text[:77] + "..."

    try:
        if text.strip().startswith("["):
            pairs = [(float(a), float(b)) for a, b in json.loads(text)]
        else:
            pairs = [(float(a), float(b)) for a, b in (part.split(":") for part in text.split(","))]
    except (ValueError, TypeError, RecursionError) as error:  # RecursionError: deep nesting
        raise ValueError(
            f"feature range {shown!r}: use LOW:HIGH, L1:H1,L2:H2,... or a JSON list of "
            "[low, high] pairs"
        ) from error
    if not pairs:
        raise ValueError(f"feature range {shown!r} is empty")
    low, high = np.array(pairs, dtype=np.float64).T
    if (high <= low).any():
        raise ValueError(f"feature range {shown!r}: every HIGH must exceed its LOW")
    return low, high


#: The most features the default map of a ``Box`` space may have as a product over dimensions
#: (:class:`RadialBasisFeatures`); beyond it the default is
#: :class:`PerDimensionRadialBasisFeatures`. Apprenticeship learning's iteration bound and the
#: demonstrations its sample bound asks for both grow as ``k log k`` in the number of features
#: ``k`` (Abbeel & Ng 2004, Theorems 1 and 2), while a deep run makes about ten iterations from
#: about ten demonstrations: a default past a few hundred features cannot be estimated or
#: matched there. With the default 5 centres, products fit up to 3 dimensions (125
#: features; 4 would make 625): any limit from 125 to 624 makes the same choice.
PRODUCT_FEATURE_LIMIT = 256

#: The RBF centres per dimension of the default ``Box`` map.
DEFAULT_CENTERS = 5


def product_fits(dimensions: int, centers_per_dimension: int = DEFAULT_CENTERS) -> bool:
    """Whether ``centers_per_dimension ** dimensions`` is at most :data:`PRODUCT_FEATURE_LIMIT`.

    The rule of the default ``Box`` map (:func:`features_for_space`, ``learn --features auto``).
    """
    return int(centers_per_dimension) ** int(dimensions) <= PRODUCT_FEATURE_LIMIT


def features_for_space(
    space: Any, *, observations: npt.ArrayLike | None = None, **options: Any
) -> FeatureMap:
    """The default map for a space: one-hot for ``Discrete``, RBF for a ``Box``.

    For a ``Box`` of ``d`` dimensions: :class:`RadialBasisFeatures` (``N ** d`` features, ``N``
    the ``centers_per_dimension`` option, default :data:`DEFAULT_CENTERS`) while that is at
    most :data:`PRODUCT_FEATURE_LIMIT`, else :class:`PerDimensionRadialBasisFeatures` (``N * d``);
    ``options`` go to either. A ``Box`` with unbounded dimensions needs ``observations`` (e.g.
    the demonstrations'): those dimensions take their range from the data
    (:func:`range_from_data`).

    Raises:
        ValueError: a space that is neither ``Discrete`` nor ``Box`` (the message names the fix),
            or unbounded dimensions without ``observations``.
    """
    if is_discrete_space(space):
        return OneHotFeatures(int(space.n))
    if hasattr(space, "low") and hasattr(space, "high"):
        low, high = space.low, space.high
        if observations is not None:
            low, high = range_from_data(low, high, observations)
        count = options.setdefault("centers_per_dimension", DEFAULT_CENTERS)
        if product_fits(np.asarray(low).size, count):
            return RadialBasisFeatures(low, high, **options)
        return PerDimensionRadialBasisFeatures(low, high, **options)
    raise ValueError(unsupported_space_message(space))


def is_discrete_space(space: Any) -> bool:
    """Whether ``space`` is like ``Discrete(n)``: one integer of ``n`` values (not MultiBinary)."""
    return hasattr(space, "n") and tuple(getattr(space, "shape", None) or ()) == ()


def unsupported_space_message(space: Any) -> str:
    """Why ``space`` has no built-in feature map, and the fixes."""
    return (
        f"no built-in feature map for the observation space {space!r}: the built-in maps need "
        "a Discrete space (onehot) or a Box (rbf, rbf-each, tile); flatten a Dict, Tuple or "
        "MultiDiscrete space into a Box with gymnasium.wrappers.FlattenObservation, or pass "
        "your own FeatureMap (e.g. CallableFeatures)"
    )


def check_feature_map(
    feature_map: FeatureMap,
    observations: np.ndarray | Any,
    *,
    n_samples: int = 256,
    seed: int = 0,
) -> None:
    """Validate ``feature_map`` on observations, or on ``n_samples`` drawn from a space.

    Raises ``ValueError`` if the output is not ``(n, n_features)``, not finite, outside
    ``[0, 1]`` or of norm above 1.
    """
    if hasattr(observations, "sample") and hasattr(observations, "seed"):
        space = observations
        space.seed(seed)
        batch = np.array([space.sample() for _ in range(n_samples)])
    else:
        batch = np.asarray(observations)
    values = np.asarray(feature_map(batch), dtype=np.float64)
    expected = (batch.shape[0], feature_map.n_features)
    if values.shape != expected:
        raise ValueError(
            f"the feature map returned shape {values.shape} for {batch.shape[0]} observations; "
            f"it declares n_features = {feature_map.n_features}, so {expected} was expected"
        )
    if not np.isfinite(values).all():
        raise ValueError("the feature map returned NaN or infinite values")
    if values.min() < -FEATURE_ATOL or values.max() > 1 + FEATURE_ATOL:
        raise ValueError(
            f"features must lie in [0, 1], got [{values.min():.4g}, {values.max():.4g}]; "
            "rescale them (see apprenticeship.normalize_features for the tabular case)"
        )
    norms = np.linalg.norm(values, axis=1)
    if norms.max() > 1 + FEATURE_ATOL:
        raise ValueError(f"feature vectors must have norm <= 1, found {norms.max():.4g}")
