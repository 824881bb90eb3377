"""The projection update of Abbeel & Ng (seed steps 2-6), as a pure function."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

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
    """Project ``mu_E`` onto the segment ``[mu_bar, mu_new]``:

    ``beta = clip((mu_new - mu_bar) . (mu_E - mu_bar) / ||mu_new - mu_bar||^2, 0, 1)`` and
    ``mu_bar' = mu_bar + beta (mu_new - mu_bar)``. When ``mu_new == mu_bar`` (a zero
    denominator) the segment is a point: ``beta = 0`` and ``mu_bar`` stays.

    Example (the seed's first step):
        >>> import apprenticeship as ap
        >>> step = ap.projection_step([0.8, 0.6], [0.2, 0.2], [0.55, 0.35])
        >>> step.beta, step.mu_bar.tolist(), round(step.margin, 4)
        (1.0, [0.55, 0.35], 0.3536)
    """
    expert = np.asarray(mu_expert, dtype=np.float64)
    current = np.asarray(mu_bar, dtype=np.float64)
    new = np.asarray(mu_new, dtype=np.float64)
    direction = new - current
    denominator = float(direction @ direction)
    if denominator <= DEGENERATE_TOLERANCE * (float(expert @ expert) + 1.0):
        beta = 0.0
    else:
        beta = float(np.clip(direction @ (expert - current) / denominator, 0.0, 1.0))
    updated = current + beta * direction
    weights = expert - updated
    return ProjectionStep(updated, beta, weights, float(np.linalg.norm(weights)))
