"""The worked example: the tutorial's 2-D feature space, computed with the library.

The run itself is :func:`apprenticeship.projection` or :func:`apprenticeship.max_margin` over a
:class:`apprenticeship.ReplayInnerLoop` of the responses the person placed; the geometry of each
iteration (the segment, the orthogonal projection, the hull and its nearest point, ``w``) comes
from :func:`apprenticeship.projection_step`, :func:`apprenticeship.max_margin_step` and
:func:`apprenticeship.nearest_point_in_hull`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

import apprenticeship as ap
from apprenticeship.playground.limits import (
    MAX_WORKED_RESPONSES,
    get_choice,
    get_float,
    get_points,
    get_vector,
)

#: The numbers of the tutorial's worked example.
SEED_EXAMPLE: dict[str, Any] = {
    "mu_expert": [0.8, 0.6],
    "mu_0": [0.2, 0.2],
    "responses": [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]],
    "eps": 0.1,
    "algorithm": "projection",
}


def worked_example(body: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a worked-example request and compute every iteration's geometry."""
    expert = np.array(get_vector(body, "mu_expert", 2, -10.0, 10.0))
    start = np.array(get_vector(body, "mu_0", 2, -10.0, 10.0))
    responses = np.array(get_points(body, "responses", 1, MAX_WORKED_RESPONSES, 2))
    eps = get_float(body, "eps", 0.1, 0.0, 10.0)
    algorithm = get_choice(body, "algorithm", "projection", ("projection", "max_margin"))
    inner = ap.ReplayInnerLoop(start, list(responses))
    run = ap.projection if algorithm == "projection" else ap.max_margin
    result = run(expert, inner, eps=eps, max_iterations=len(responses))
    mus = result.feature_expectations
    iterations = []
    for record in result.history:
        index = record.iteration
        hull = ap.nearest_point_in_hull(expert, mus[: index + 1])
        entry: dict[str, Any] = {
            "iteration": index,
            "mu": record.feature_expectations.tolist(),
            "margin": record.margin,
            "answered_weights": None if record.weights is None else record.weights.tolist(),
            "hull": convex_hull_2d(mus[: index + 1]),
            "hull_point": hull.point.tolist(),
            "hull_weights": hull.weights.tolist(),
            "hull_distance": hull.distance,
        }
        if algorithm == "projection":
            entry.update(_projection_geometry(expert, result, index))
        else:
            step = ap.max_margin_step(expert, mus[: index + 1])
            entry["next_weights"] = step.weights.tolist()
            entry["support_point"] = hull.point.tolist()
        iterations.append(entry)
    return {
        "algorithm": algorithm,
        "mu_expert": expert.tolist(),
        "eps": eps,
        "iterations": iterations,
        "margins": result.margins,
        "converged": result.converged,
        "stop_reason": result.stop_reason,
        "mixture_weights": result.mixture_weights.tolist(),
        "mixture_point": result.mixture_feature_expectations.tolist(),
        "guarantee": result.guarantee,
        "responses_used": result.iterations,
    }


def _projection_geometry(
    expert: np.ndarray, result: ap.ApprenticeshipResult, index: int
) -> dict[str, Any]:
    """Projection's ``mu_bar``, the segment it was projected onto and the unclipped foot."""
    record = result.history[index]
    assert record.mu_bar is not None
    mu_bar = record.mu_bar
    margin = record.margin
    geometry: dict[str, Any] = {
        "mu_bar": mu_bar.tolist(),
        "next_weights": ((expert - mu_bar) / margin).tolist() if margin > 0 else [0.0, 0.0],
        "beta": record.beta,
    }
    if index > 0:
        previous = result.history[index - 1].mu_bar
        assert previous is not None
        step = ap.projection_step(expert, previous, record.feature_expectations)
        direction = record.feature_expectations - previous
        length = float(direction @ direction)
        raw = float(direction @ (expert - previous) / length) if length > 0 else 0.0
        geometry.update(
            {
                "segment": [previous.tolist(), record.feature_expectations.tolist()],
                "beta_unclipped": raw,
                "foot": (previous + raw * direction).tolist(),
                "step_margin": step.margin,
            }
        )
    return geometry


def convex_hull_2d(points: np.ndarray) -> list[list[float]]:
    """The vertices of the convex hull of 2-D points, counter-clockwise (Andrew's chain)."""
    unique = sorted({(float(x), float(y)) for x, y in points})
    if len(unique) <= 2:
        return [list(point) for point in unique]

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for point in unique:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], point) <= 0:
            lower.pop()
        lower.append(point)
    upper: list[tuple[float, float]] = []
    for point in reversed(unique):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], point) <= 0:
            upper.pop()
        upper.append(point)
    return [list(point) for point in lower[:-1] + upper[:-1]]
