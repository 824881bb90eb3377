"""The apprenticeship outer loop: projection and max-margin (Abbeel & Ng 2004, Sec. 3).

Both algorithms alternate: choose unit reward weights ``w_hat`` pointing from what the learner
can already reach toward ``mu_E``; ask the inner loop for a best response to ``R = w_hat . phi``;
record its ``mu``; stop when the margin ``t <= eps``. They differ in how ``w`` and ``t`` are
chosen: projection keeps ``mu_bar``, the projection of ``mu_E`` onto successive segments, with
``w = mu_E - mu_bar``; max-margin solves the max-margin program over all ``mu_j`` so far (the
distance from ``mu_E`` to their convex hull). The outer loop never looks inside the inner loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import SeedLike, as_float_vector, as_generator, check_positive_int
from apprenticeship.algorithms.max_margin import max_margin_step
from apprenticeship.algorithms.mixing import nearest_point_in_hull
from apprenticeship.algorithms.projection import projection_step
from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord
from apprenticeship.inner_loops.base import InnerLoop, InnerLoopResponse

Algorithm = Literal["projection", "max_margin"]

#: Called with every new :class:`IterationRecord` (for progress displays and logging).
IterationCallback = Callable[[IterationRecord], None]


def projection(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    eps: float,
    max_iterations: int = 100,
    initial_policy: Any = None,
    seed: SeedLike = None,
    gamma: float | None = None,
    callback: IterationCallback | None = None,
    resume: ApprenticeshipResult | None = None,
    checkpoint: Callable[[ApprenticeshipResult], None] | None = None,
) -> ApprenticeshipResult:
    """Abbeel & Ng's projection algorithm. See :func:`apprenticeship_learning` for arguments."""
    return apprenticeship_learning(
        mu_expert, inner_loop, algorithm="projection", eps=eps, max_iterations=max_iterations,
        initial_policy=initial_policy, seed=seed, gamma=gamma, callback=callback, resume=resume,
        checkpoint=checkpoint,
    )  # fmt: skip


def max_margin(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    eps: float,
    max_iterations: int = 100,
    initial_policy: Any = None,
    seed: SeedLike = None,
    gamma: float | None = None,
    callback: IterationCallback | None = None,
    resume: ApprenticeshipResult | None = None,
    checkpoint: Callable[[ApprenticeshipResult], None] | None = None,
) -> ApprenticeshipResult:
    """Abbeel & Ng's max-margin algorithm. See :func:`apprenticeship_learning` for arguments."""
    return apprenticeship_learning(
        mu_expert, inner_loop, algorithm="max_margin", eps=eps, max_iterations=max_iterations,
        initial_policy=initial_policy, seed=seed, gamma=gamma, callback=callback, resume=resume,
        checkpoint=checkpoint,
    )  # fmt: skip


def apprenticeship_learning(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    algorithm: Algorithm = "projection",
    eps: float,
    max_iterations: int = 100,
    initial_policy: Any = None,
    seed: SeedLike = None,
    gamma: float | None = None,
    callback: IterationCallback | None = None,
    resume: ApprenticeshipResult | None = None,
    checkpoint: Callable[[ApprenticeshipResult], None] | None = None,
) -> ApprenticeshipResult:
    """Run the projection or max-margin algorithm against any inner loop.

    Args:
        mu_expert: ``mu_E``, e.g. from :func:`~apprenticeship.empirical_feature_expectations`.
        inner_loop: any :class:`~apprenticeship.InnerLoop`.
        algorithm: ``"projection"`` or ``"max_margin"``.
        eps: stop once the margin ``t <= eps`` (in the units of ``mu``, not scaled by
            ``1 - gamma``).
        max_iterations: cap on inner-loop calls.
        initial_policy: ``pi_0``; default the inner loop's (uniformly random, as in the seed).
        seed: int or ``numpy.random.Generator`` passed on to inner loops that sample.
        gamma: the discount, for the scaled guarantee; default the inner loop's ``gamma``
            attribute if it has one.
        callback: called with each iteration's record.
        resume: a (possibly interrupted) earlier result of the same algorithm and ``mu_E`` to
            continue: its iterations are kept and the loop carries on from its last state, up
            to ``max_iterations`` in total. Inner loops restart cold (no warm start carries over),
            so the continued iterations can differ from an uninterrupted run's within the inner
            loop's tolerance.
        checkpoint: called after every iteration with the result so far (e.g. to save it, so
            that an interrupted run loses no finished iteration).

    The run also stops when the inner loop returns a ``mu`` it returned before and the margin
    did not shrink (``stop_reason="stalled"``).
    """
    if algorithm not in ("projection", "max_margin"):
        raise ValueError(f"algorithm must be 'projection' or 'max_margin', got {algorithm!r}")
    expert = as_float_vector(mu_expert, "mu_expert")
    if expert.shape[0] != inner_loop.n_features:
        raise ValueError(
            f"mu_expert has {expert.shape[0]} features but the inner loop has "
            f"{inner_loop.n_features}"
        )
    if not np.isfinite(eps) or eps < 0:
        raise ValueError(f"eps must be a non-negative number, got {eps}")
    max_iterations = check_positive_int(max_iterations, "max_iterations", minimum=0)
    rng = as_generator(seed)
    if gamma is None:
        gamma = getattr(inner_loop, "gamma", None)
    start = time.perf_counter()
    if resume is None:
        policy = inner_loop.initial_policy() if initial_policy is None else initial_policy
        first = inner_loop.evaluate(policy, rng)
        _check_response(first, expert)
        policies: list[Any] = [first.policy]
        history: list[IterationRecord] = []
        projection_weights = np.ones(1)
        step_start = time.perf_counter()
        weights, margin = _direction(algorithm, expert, [first.feature_expectations])
        history.append(
            IterationRecord(
                iteration=0,
                weights=None,
                feature_expectations=first.feature_expectations,
                margin=margin,
                mu_bar=first.feature_expectations if algorithm == "projection" else None,
                statistics={**first.statistics, "step_seconds": time.perf_counter() - step_start},
                wall_seconds=time.perf_counter() - start,
            )
        )
        if callback is not None:
            callback(history[0])
    else:
        if resume.algorithm != algorithm or not np.array_equal(resume.mu_expert, expert):
            raise ValueError(
                "resume must come from a run of the same algorithm on the same mu_expert"
            )
        policies = list(resume.policies)
        history = list(resume.history)
        start -= history[-1].wall_seconds
        projection_weights = (
            np.ones(1) if resume.projection_weights is None else resume.projection_weights
        )
        weights, margin = _direction(
            algorithm,
            expert,
            [record.feature_expectations for record in history],
            history[-1].mu_bar,
        )
    mus = [record.feature_expectations for record in history]
    last = history[-1]
    mu_bar = last.feature_expectations if last.mu_bar is None else last.mu_bar
    stop_reason = "margin <= eps" if margin <= eps else "max_iterations"

    def finish(reason: str) -> ApprenticeshipResult:
        return ApprenticeshipResult(
            algorithm=algorithm,
            mu_expert=expert,
            eps=float(eps),
            history=tuple(history),
            policies=tuple(policies),
            mixture_weights=nearest_point_in_hull(expert, np.array(mus)).weights,
            projection_weights=projection_weights if algorithm == "projection" else None,
            converged=history[-1].margin <= eps,
            stop_reason=reason,
            gamma=gamma,
        )

    scale = 1e-10 * (1.0 + float(np.linalg.norm(expert)))
    for iteration in range(len(history), max_iterations + 1):
        if margin <= eps:
            break
        unit_weights = weights / margin
        response = inner_loop.best_response(unit_weights, rng)
        _check_response(response, expert)
        mu_new = response.feature_expectations
        repeated = bool(min(np.linalg.norm(mu_new - mu) for mu in mus) <= scale)
        policies.append(response.policy)
        mus.append(mu_new)
        step_start = time.perf_counter()
        beta: float | None = None
        previous_margin = margin
        if algorithm == "projection":
            update = projection_step(expert, mu_bar, mu_new)
            mu_bar, beta, weights, margin = (
                update.mu_bar,
                update.beta,
                update.weights,
                update.margin,
            )
            projection_weights = np.append((1.0 - beta) * projection_weights, beta)
        else:
            weights, margin = _direction(algorithm, expert, mus)
        record = IterationRecord(
            iteration=iteration,
            weights=unit_weights,
            feature_expectations=mu_new,
            margin=margin,
            mu_bar=mu_bar if algorithm == "projection" else None,
            beta=beta,
            repeated=repeated,
            statistics={**response.statistics, "step_seconds": time.perf_counter() - step_start},
            wall_seconds=time.perf_counter() - start,
        )
        history.append(record)
        if callback is not None:
            callback(record)
        if margin <= eps:
            stop_reason = "margin <= eps"
        elif repeated and margin >= previous_margin - scale:
            stop_reason = "stalled"
        if checkpoint is not None:
            checkpoint(finish(stop_reason))
        if stop_reason != "max_iterations":
            break
    return finish(stop_reason)


def _direction(
    algorithm: str,
    expert: np.ndarray,
    mus: list[np.ndarray],
    mu_bar: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """The (unnormalised) weights ``w`` and margin ``t`` from the current state of a run."""
    if algorithm == "projection":
        weights = expert - (mus[-1] if mu_bar is None else mu_bar)
        return weights, float(np.linalg.norm(weights))
    step = max_margin_step(expert, np.array(mus))
    return step.weights * step.margin, step.margin


def _check_response(response: InnerLoopResponse[Any], expert: np.ndarray) -> None:
    if not isinstance(response, InnerLoopResponse):
        raise TypeError(f"the inner loop must return an InnerLoopResponse, got {type(response)}")
    if response.feature_expectations.shape != expert.shape:
        raise ValueError(
            f"the inner loop returned mu of shape {response.feature_expectations.shape}, "
            f"mu_expert has {expert.shape}"
        )
