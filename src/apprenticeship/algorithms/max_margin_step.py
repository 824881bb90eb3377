"""Abbeel & Ng's max-margin step: ``max_{t, ||w||_2 <= 1} t`` s.t. ``w . mu_E >= w . mu_j + t``.

The optimisation is a second-order cone program. By minimax duality,
``max_{||w|| <= 1} min_j w . (mu_E - mu_j) = min_{p in conv(mu_j)} ||mu_E - p||`` when ``mu_E``
lies outside the hull, with ``w = (mu_E - p) / ||mu_E - p||``; so the nearest-point solver of
:mod:`apprenticeship.algorithms.mixing` solves it exactly (a hard-margin SVM, by contrast,
becomes infeasible once ``mu_E`` is inside the hull). Inside the hull the program's optimum is
``t <= 0``; it is reported as ``t = 0`` (the distance), which stops the outer loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from apprenticeship.algorithms.mixing import nearest_point_in_hull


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
    expert = np.asarray(mu_expert, dtype=np.float64)
    hull = nearest_point_in_hull(expert, feature_expectations)
    if hull.distance <= 1e-12 * (1.0 + float(np.linalg.norm(expert))):
        return MaxMarginStep(0.0, np.zeros_like(expert), hull.weights)
    return MaxMarginStep(hull.distance, (expert - hull.point) / hull.distance, hull.weights)
