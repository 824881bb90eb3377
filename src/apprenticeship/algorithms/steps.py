"""The pure update steps of Abbeel & Ng's outer loops (Sec. 3), which the driver's rules call.

**Projection** (seed steps 2-6): :func:`projection_step` projects ``mu_E`` onto the segment from
``mu_bar`` to the newest ``mu``.

**Max-margin** (:func:`max_margin_step`): ``max_{t, ||w||_2 <= 1} t`` s.t.
``w . mu_E >= w . mu_j + t``. The optimisation is a second-order cone program. By minimax
duality, ``max_{||w|| <= 1} min_j w . (mu_E - mu_j) = min_{p in conv(mu_j)} ||mu_E - p||`` when
``mu_E`` lies outside the hull, with ``w = (mu_E - p) / ||mu_E - p||``; so the nearest-point
solver of :mod:`apprenticeship.algorithms.mixing` solves it exactly (a hard-margin SVM, by
contrast, becomes infeasible once ``mu_E`` is inside the hull). Inside the hull the program's
optimum is ``t <= 0``; it is reported as ``t = 0`` (the distance), which stops the outer loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import as_float_vector, check_squarable, stable_norm
from apprenticeship.algorithms.mixing import nearest_point_in_hull

#: ``||mu_new - mu_bar||^2`` below this (relative to ``||mu_E||^2 + 1``) counts as no movement.
DEGENERATE_TOLERANCE = 1e-24


@dataclass(frozen=True)
class ProjectionStep:
    """The new ``mu_bar``, the step ``beta`` in ``[0, 1]``, and the next margin and weights.

    ``weights`` is ``w = mu_E - mu_bar`` and ``margin`` is ``t = ||w||_2``.
    """

    mu_bar: np.ndarray
    beta: float
    weights: np.ndarray
    margin: float


def projection_step(
    mu_expert: npt.ArrayLike, mu_bar: npt.ArrayLike, mu_new: npt.ArrayLike
) -> ProjectionStep:
    """Project ``mu_E`` onto the segment ``[mu_bar, mu_new]``.

    The step is
    ``beta = clip((mu_new - mu_bar) . (mu_E - mu_bar) / ||mu_new - mu_bar||^2, 0, 1)`` and
    ``mu_bar' = mu_bar + beta (mu_new - mu_bar)``. When ``mu_new == mu_bar`` (a zero
    denominator) the segment is a point: ``beta = 0`` and ``mu_bar`` stays.

    Example (the first step of the tutorial's worked example):
        >>> import apprenticeship as ap
        >>> step = ap.projection_step([0.8, 0.6], [0.2, 0.2], [0.55, 0.35])
        >>> step.beta, step.mu_bar.tolist(), round(step.margin, 4)
        (1.0, [0.55, 0.35], 0.3536)
    """
    expert = _feature_vector(mu_expert, "mu_expert")
    current = _feature_vector(mu_bar, "mu_bar", expert.shape[0])
    new = _feature_vector(mu_new, "mu_new", expert.shape[0])
    # beta in units of the largest magnitude, so that it does not depend on the inputs' scale
    # (squares of entries near 1e-160 would underflow).
    scale = _scale_of(expert, current, new)
    direction = (new - current) / scale
    denominator = float(direction @ direction)
    unit_expert = expert / scale
    if denominator <= DEGENERATE_TOLERANCE * (float(unit_expert @ unit_expert) + 1.0):
        beta = 0.0
    else:
        gain = float(direction @ (unit_expert - current / scale))
        beta = float(np.clip(gain / denominator, 0.0, 1.0))
    updated = current + beta * (new - current)
    weights = expert - updated
    return ProjectionStep(updated, beta, weights, stable_norm(weights))


@dataclass(frozen=True)
class MaxMarginStep:
    """The margin ``t``, the unit weights ``w`` (zero when ``t = 0``) and the hull weights."""

    margin: float
    weights: np.ndarray
    hull_weights: np.ndarray


def max_margin_step(mu_expert: npt.ArrayLike, feature_expectations: npt.ArrayLike) -> MaxMarginStep:
    """Solve the max-margin program against the rows of ``feature_expectations`` (the ``mu_j``).

    Example:
        >>> import apprenticeship as ap
        >>> step = ap.max_margin_step([0.8, 0.6], [[0.2, 0.2]])
        >>> round(step.margin, 4), step.weights.round(4).tolist()
        (0.7211, [0.8321, 0.5547])
    """
    expert = _feature_vector(mu_expert, "mu_expert")
    hull = nearest_point_in_hull(expert, feature_expectations)
    points = np.asarray(feature_expectations, dtype=np.float64)
    if hull.distance <= 1e-12 * max(stable_norm(expert), float(np.abs(points).max())):
        return MaxMarginStep(0.0, np.zeros_like(expert), hull.weights)
    return MaxMarginStep(hull.distance, (expert - hull.point) / hull.distance, hull.weights)


def _scale_of(*vectors: np.ndarray) -> float:
    """The largest magnitude among ``vectors`` (1 when they are all zero)."""
    largest = max(float(np.abs(vector).max()) if vector.size else 0.0 for vector in vectors)
    return largest if largest > 0.0 else 1.0


def _feature_vector(values: npt.ArrayLike, name: str, length: int | None = None) -> np.ndarray:
    """A finite 1-D float vector small enough to square (the steps form dot products)."""
    vector = as_float_vector(values, name, length)
    check_squarable(vector, name)
    return vector
