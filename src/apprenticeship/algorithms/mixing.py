"""The minimum-norm point of a convex hull (Wolfe's algorithm) and the mixture weights.

``min_{lambda in simplex} ||mu_E - sum_i lambda_i mu_i||_2`` is the QP that gives Abbeel & Ng's
mixture policy; its value is also, by minimax duality, the max-margin step's ``t`` whenever that
is positive. Wolfe's (1976) algorithm solves it exactly in finitely many steps, with a few small
least-squares solves per step; it is written here because the problem is tiny (a few hundred
points at most) and a general QP solver would be a heavy dependency for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import (
    as_float_vector,
    as_real_array,
    check_finite,
    check_real,
    check_squarable,
    stable_norm,
)


@dataclass(frozen=True)
class HullProjection:
    """The point of ``conv(points)`` nearest to ``target``: weights, the point, its distance."""

    weights: np.ndarray
    point: np.ndarray
    distance: float


def nearest_point_in_hull(
    target: npt.ArrayLike, points: npt.ArrayLike, *, tol: float = 1e-12
) -> HullProjection:
    """Project ``target`` onto the convex hull of the rows of ``points`` (Wolfe's algorithm).

    Returns simplex weights ``lambda`` (one per row), the nearest point ``lambda @ points`` and
    ``||target - point||_2``. ``tol`` is relative to the squared scale of the problem.

    Example:
        >>> import apprenticeship as ap
        >>> hull = ap.nearest_point_in_hull([1.0, 1.0], [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
        >>> hull.point.round(6).tolist(), round(hull.distance, 12)
        ([1.0, 1.0], 0.0)
    """
    goal = as_float_vector(target, "target")
    vertices = np.atleast_2d(as_real_array(points, "points"))
    if vertices.ndim != 2 or vertices.shape[0] == 0 or vertices.shape[1] != goal.shape[0]:
        raise ValueError(
            f"points must be an (n, {goal.shape[0]}) array with n >= 1, got {vertices.shape}"
        )
    check_finite(vertices, "points")
    check_squarable(goal, "target")
    check_squarable(vertices, "points")
    tol = check_real(tol, "tol", minimum=0, strict=True)
    # In units of the largest magnitude: Wolfe's squares neither underflow (inputs near 1e-160)
    # nor overflow, and the answer does not depend on the scale of the inputs.
    scale = max(float(np.abs(goal).max()), float(np.abs(vertices).max()))
    if scale == 0.0:
        scale = 1.0
    shifted = vertices / scale - goal / scale  # find the min-norm point of conv(shifted)
    weights = _wolfe(shifted, tol)
    point = weights @ vertices
    return HullProjection(weights, point, stable_norm(goal - point))


def mixture_or_initial_policy(
    weights: npt.ArrayLike,
    mu_expert: npt.ArrayLike,
    feature_expectations: npt.ArrayLike,
    initial_standard_error: float | None,
    z: float,
) -> np.ndarray:
    """Mixture ``weights``, or all weight on ``pi_0`` where they do not beat it beyond the noise.

    With Monte Carlo ``mu``'s the hull's nearest point can lie closer to ``mu_E`` than ``mu_0``
    only by the estimates' noise; the guarantee then says no more for the mixture than for
    ``pi_0``, and a worse policy may carry weight. So the mixture is kept only where its
    distance to ``mu_E`` is below ``t_0 = ||mu_E - mu_0||`` by more than ``z`` standard errors
    of ``t_0`` (``initial_standard_error``, iteration 0's ``margin_standard_error``); otherwise
    the weights become ``(1, 0, ..., 0)``. Without a standard error (exact ``mu``) the
    weights are returned unchanged.

    Example:
        >>> mixture_or_initial_policy([0.5, 0.5], [1.0, 0.0], [[0.0, 0.0], [2.0, 0.0]], 0.6, 1.96)
        array([1., 0.])
        >>> mixture_or_initial_policy([0.5, 0.5], [1.0, 0.0], [[0.0, 0.0], [2.0, 0.0]], 0.1, 1.96)
        array([0.5, 0.5])
    """
    lam = as_float_vector(weights, "weights")
    goal = as_float_vector(mu_expert, "mu_expert")
    mus = np.atleast_2d(as_real_array(feature_expectations, "feature_expectations"))
    if mus.shape != (lam.shape[0], goal.shape[0]):
        raise ValueError(
            f"feature_expectations must be ({lam.shape[0]}, {goal.shape[0]}): one mu per "
            f"weight, got {mus.shape}"
        )
    z = check_real(z, "z", minimum=0)
    if initial_standard_error is None:
        return lam
    initial = float(np.linalg.norm(goal - mus[0]))
    mixed = float(np.linalg.norm(goal - lam @ mus))
    if initial - mixed > z * float(initial_standard_error):
        return lam
    kept = np.zeros_like(lam)
    kept[0] = 1.0
    return kept


def _wolfe(points: np.ndarray, tol: float) -> np.ndarray:
    """Wolfe's min-norm-point algorithm on the rows of ``points``; returns simplex weights."""
    n_points = points.shape[0]
    scale = max(float((points**2).sum(axis=1).max()), 1e-300)
    start = int(np.argmin((points**2).sum(axis=1)))
    active = [start]
    coefficients = np.array([1.0])
    x = points[start].copy()
    for _ in range(50 * n_points + 100):
        # Major cycle: add the point most opposed to x, unless x is already optimal.
        products = points @ x
        candidate = int(np.argmin(products))
        if products[candidate] >= x @ x - tol * scale or candidate in active:
            break
        active.append(candidate)
        coefficients = np.append(coefficients, 0.0)
        # Minor cycles: move to the affine minimiser of the active set, dropping points that
        # would get negative weight.
        while True:
            affine = _affine_minimizer(points[active])
            if (affine > tol).all():
                coefficients = affine
                break
            negative = affine <= tol
            ratios = coefficients[negative] / (coefficients[negative] - affine[negative])
            step = float(np.min(ratios)) if ratios.size else 1.0
            coefficients = step * affine + (1.0 - step) * coefficients
            keep = coefficients > tol
            if not keep.any():
                keep[int(np.argmax(coefficients))] = True
            active = [index for index, kept in zip(active, keep, strict=True) if kept]
            coefficients = coefficients[keep] / coefficients[keep].sum()
        x = coefficients @ points[active]
    weights = np.zeros(n_points)
    weights[active] = coefficients
    weights = np.clip(weights, 0.0, None)
    return np.asarray(weights / weights.sum())


def _affine_minimizer(points: np.ndarray) -> np.ndarray:
    """``argmin ||alpha @ points||`` with ``sum(alpha) = 1``, by least squares on the KKT system."""
    size = points.shape[0]
    gram = points @ points.T
    system = np.zeros((size + 1, size + 1))
    system[:size, :size] = gram
    system[:size, size] = 1.0
    system[size, :size] = 1.0
    rhs = np.zeros(size + 1)
    rhs[size] = 1.0
    solution = np.linalg.lstsq(system, rhs, rcond=None)[0]
    return np.asarray(solution[:size])
