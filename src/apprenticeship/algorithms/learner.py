"""The apprenticeship outer loop: projection and max-margin (Abbeel & Ng 2004, Sec. 3).

Both algorithms alternate: choose unit reward weights ``w_hat`` pointing from what the learner
can already reach toward ``mu_E``; ask the inner loop for a best response to ``R = w_hat . phi``;
record its ``mu``; stop when the margin ``t <= eps``. They differ in how ``w`` and ``t`` are
chosen: projection keeps ``mu_bar``, the projection of ``mu_E`` onto successive segments, with
``w = mu_E - mu_bar``; max-margin solves the max-margin program over all ``mu_j`` so far (the
distance from ``mu_E`` to their convex hull). The outer loop never looks inside the inner loop.

Each is an :class:`~apprenticeship.algorithms.driver.UpdateRule` (:class:`ProjectionRule`,
:class:`MaxMarginRule`, over the pure steps of :mod:`~apprenticeship.algorithms.steps`) that
:func:`~apprenticeship.algorithms.driver.run_outer_loop` drives; :func:`projection` and
:func:`max_margin` are :func:`apprenticeship_learning` with the algorithm fixed, and
:func:`apprenticeship_learning_steps` is the same run one iteration at a time.
"""

from __future__ import annotations

import inspect
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import (
    as_generator,
    check_gamma,
    check_positive_int,
    check_real,
    stable_norm,
)
from apprenticeship.algorithms.driver import (
    Checkpoint,
    IterationCallback,
    OuterLoopSteps,
    RuleUpdate,
    check_mu_expert,
    iterate_outer_loop,
)
from apprenticeship.algorithms.mixing import nearest_point_in_hull
from apprenticeship.algorithms.result import ApprenticeshipResult
from apprenticeship.algorithms.steps import max_margin_step, projection_step
from apprenticeship.inner_loops.base import InnerLoop, InnerLoopResponse
from apprenticeship.type_aliases import SeedLike

__all__ = [
    "Algorithm",
    "IterationCallback",
    "MaxMarginRule",
    "ProjectionRule",
    "apprenticeship_learning",
    "apprenticeship_learning_steps",
    "max_margin",
    "projection",
]

Algorithm = Literal["projection", "max_margin"]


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
    checkpoint: Checkpoint | None = None,
    expert_standard_error: npt.ArrayLike | None = None,
    stop_within_noise: float | None = None,
    stop_not_improving: int | None = None,
    keep_initial_within_noise: float | None = 1.96,
) -> ApprenticeshipResult:
    """Run the projection or max-margin algorithm against any inner loop.

    Args:
        mu_expert: ``mu_E``, e.g. from :func:`~apprenticeship.empirical_feature_expectations`.
        inner_loop: any :class:`~apprenticeship.InnerLoop`.
        algorithm: ``"projection"`` or ``"max_margin"``.
        eps: stop once the margin ``t <= eps`` (in the units of ``mu``, not scaled by
            ``1 - gamma``).
        max_iterations: cap on inner-loop calls.
        initial_policy: ``pi_0``; default the inner loop's (the uniformly random policy; the paper
            starts from a policy picked at random).
        seed: int or ``numpy.random.Generator`` passed on to inner loops that sample.
        gamma: the discount, for the scaled guarantee; default the inner loop's ``gamma``.
        callback: called with each iteration's record; returning ``True`` stops the run
            after that iteration (the result a checkpoint of it would hold).
        resume: a (possibly interrupted) earlier result of the same algorithm and ``mu_E`` to
            continue: its iterations are kept and the loop carries on from its last state, up
            to ``max_iterations`` in total. Inner loops restart cold (no warm start carries over),
            so the continued iterations can differ from an uninterrupted run's within the inner
            loop's tolerance.
        checkpoint: called after every iteration with the result so far (e.g. to save it, so
            that an interrupted run loses no finished iteration).
        expert_standard_error: the standard error of each feature of ``mu_E`` when it is an
            estimate from ``m`` demonstrations (the per-trajectory sums' standard deviation over
            ``sqrt(m)``); with it, or with an inner loop that reports standard errors (Monte
            Carlo ``mu``), each record carries the margin's standard error.
        stop_within_noise: ``z`` (e.g. 1.96): also stop once ``t - z se(t) <= eps``, when the
            margin cannot be told from ``eps`` within its confidence interval
            (``stop_reason="within noise"``, ``converged`` stays ``t <= eps``); later ``w``'s
            would point along the noise of the estimated ``mu``'s. Needs margin standard
            errors (above). ``None`` (default): stop on ``t <= eps`` only.
        stop_not_improving: ``k``: warn (:class:`~apprenticeship.errors.NotImprovingWarning`,
            naming the likely fixes) and stop (``stop_reason="not improving"``) once ``k``
            iterations have not lowered the best margin by 1% of itself; ``None`` (default):
            never.
        keep_initial_within_noise: ``z`` (e.g. 1.96): the mixture keeps all its weight on
            ``pi_0`` unless it is nearer ``mu_E`` than ``pi_0`` by more than ``z`` standard
            errors of ``t_0`` (:func:`~apprenticeship.algorithms.mixing.
            mixture_or_initial_policy`), so that responses to ``w``'s the noise points
            cannot pull a good ``pi_0`` (a cloned one) down. Acts only where ``t_0`` has a
            standard error (Monte Carlo ``mu``, or ``expert_standard_error``; pass the latter
            so that ``mu_E``'s noise counts); exact runs are unchanged. ``None``: the hull's
            weights always.

    The run also stops when the inner loop returns a ``mu`` it returned before and the margin
    did not shrink (``stop_reason="stalled"``).
    """
    steps = apprenticeship_learning_steps(
        mu_expert,
        inner_loop,
        algorithm=algorithm,
        eps=eps,
        max_iterations=max_iterations,
        initial_policy=initial_policy,
        seed=seed,
        gamma=gamma,
        resume=resume,
        expert_standard_error=expert_standard_error,
        stop_within_noise=stop_within_noise,
        stop_not_improving=stop_not_improving,
        keep_initial_within_noise=keep_initial_within_noise,
    )
    return steps.run(callback=callback, checkpoint=checkpoint)


def apprenticeship_learning_steps(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    algorithm: Algorithm = "projection",
    eps: float,
    max_iterations: int = 100,
    initial_policy: Any = None,
    seed: SeedLike = None,
    gamma: float | None = None,
    resume: ApprenticeshipResult | None = None,
    expert_standard_error: npt.ArrayLike | None = None,
    stop_within_noise: float | None = None,
    stop_not_improving: int | None = None,
    keep_initial_within_noise: float | None = 1.96,
) -> OuterLoopSteps:
    """:func:`apprenticeship_learning` one iteration at a time.

    The same arguments (checked at once) but ``callback`` and ``checkpoint``; returns an
    iterator of its :class:`~apprenticeship.algorithms.driver.IterationStep` s
    (:func:`~apprenticeship.algorithms.driver.iterate_outer_loop`).

    Example:
        >>> import apprenticeship as ap
        >>> inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
        >>> steps = ap.apprenticeship_learning_steps([0.8, 0.6], inner, eps=0.1)
        >>> [round(step.record.margin, 4) for step in steps]
        [0.7211, 0.3536, 0.0943]
        >>> steps.result().margins == ap.projection([0.8, 0.6], ap.ReplayInnerLoop(
        ...     [0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]]), eps=0.1).margins
        True
    """
    if algorithm not in ("projection", "max_margin"):
        raise ValueError(f"algorithm must be 'projection' or 'max_margin', got {algorithm!r}")
    expert = check_mu_expert(mu_expert, inner_loop)
    eps = check_real(eps, "eps", minimum=0, wording="a non-negative number (e.g. eps=0.01)")
    max_iterations = check_positive_int(max_iterations, "max_iterations", minimum=0)
    if stop_not_improving is not None:
        stop_not_improving = check_positive_int(stop_not_improving, "stop_not_improving")
    if stop_within_noise is not None:
        stop_within_noise = check_real(
            stop_within_noise, "stop_within_noise", minimum=0, wording="a z-score >= 0 (e.g. 1.96)"
        )
    if keep_initial_within_noise is not None:
        keep_initial_within_noise = check_real(
            keep_initial_within_noise,
            "keep_initial_within_noise",
            minimum=0,
            wording="a z-score >= 0 (e.g. 1.96)",
        )
    rule_type = ProjectionRule if algorithm == "projection" else MaxMarginRule
    return iterate_outer_loop(
        rule_type(expert, eps=eps, max_iterations=max_iterations),
        inner_loop,
        rng=as_generator(seed),
        gamma=inner_loop.gamma if gamma is None else check_gamma(gamma),
        initial_policy=initial_policy,
        resume=resume,
        expert_standard_error=expert_standard_error,
        stop_within_noise=stop_within_noise,
        stop_not_improving=stop_not_improving,
        keep_initial_within_noise=keep_initial_within_noise,
    )


def projection(
    mu_expert: npt.ArrayLike, inner_loop: InnerLoop[Any], **options: Any
) -> ApprenticeshipResult:
    """Abbeel & Ng's projection algorithm.

    :func:`apprenticeship_learning` with ``algorithm="projection"`` (the same arguments
    otherwise). It runs projection only: another ``algorithm=`` is refused with a ``ValueError``
    (call :func:`max_margin`).
    """
    return _run_fixed("projection", mu_expert, inner_loop, options)


def max_margin(
    mu_expert: npt.ArrayLike, inner_loop: InnerLoop[Any], **options: Any
) -> ApprenticeshipResult:
    """Abbeel & Ng's max-margin algorithm.

    :func:`apprenticeship_learning` with ``algorithm="max_margin"`` (the same arguments
    otherwise). It runs max-margin only: another ``algorithm=`` is refused with a ``ValueError``
    (call :func:`projection`).
    """
    return _run_fixed("max_margin", mu_expert, inner_loop, options)


def _run_fixed(
    algorithm: Algorithm,
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    options: dict[str, Any],
) -> ApprenticeshipResult:
    """:func:`apprenticeship_learning` for the function named after ``algorithm``.

    That function runs no other algorithm.
    """
    asked = options.pop("algorithm", algorithm)
    if asked != algorithm:
        hint = f"call ap.{asked}(...) instead, or " if asked in ("projection", "max_margin") else ""
        raise ValueError(
            f"ap.{algorithm}() runs the {algorithm.replace('_', '-')} algorithm only, but was "
            f"given algorithm={asked!r}: {hint}choose the algorithm by name with "
            "ap.apprenticeship_learning(..., algorithm='projection' or 'max_margin')"
        )
    return apprenticeship_learning(mu_expert, inner_loop, algorithm=algorithm, **options)


def _signature_without_algorithm() -> inspect.Signature:
    """:func:`apprenticeship_learning`'s signature less ``algorithm``, for the reference."""
    signature = inspect.signature(apprenticeship_learning)
    return signature.replace(
        parameters=[p for p in signature.parameters.values() if p.name != "algorithm"]
    )


projection.__signature__ = _signature_without_algorithm()  # type: ignore[attr-defined]
max_margin.__signature__ = _signature_without_algorithm()  # type: ignore[attr-defined]


class _HullRule:
    """What projection and max-margin share.

    The ``mu_j`` so far, the unit weights ``w_hat = w / t``, the stop rules (``t <= eps``; a
    repeated ``mu`` with no shrinking margin) and the mixture (the nearest point of the hull of
    the ``mu_j`` to ``mu_E``).

    Subclasses set :attr:`algorithm` and :meth:`_advance`, which updates ``_weights`` (``w``)
    and ``_margin`` (``t``) from ``_mus`` and returns the record's ``(mu_bar, beta)``.
    """

    algorithm = ""
    in_progress_reason = exhausted_reason = "max_iterations"

    def __init__(self, mu_expert: np.ndarray, *, eps: float, max_iterations: int) -> None:
        self.mu_expert = mu_expert
        self.eps = eps
        self.last_iteration = max_iterations
        self._scale = self._tolerance(mu_expert)
        self._mus: list[np.ndarray] = []
        self._weights = np.zeros_like(mu_expert)
        self._margin = 0.0
        self._previous_margin = 0.0
        self._repeated = False

    def _tolerance(self, mu_0: np.ndarray) -> float:
        """``1e-10`` times the problem's scale (``||mu_E||``, ``||mu_0||``).

        A repeated ``mu`` and a margin that stopped shrinking are told apart at any scale of
        the inputs.
        """
        return 1e-10 * max(stable_norm(self.mu_expert), stable_norm(mu_0))

    def start(self, first: InnerLoopResponse[Any]) -> RuleUpdate:
        self._scale = self._tolerance(first.feature_expectations)
        self._mus = [first.feature_expectations]
        mu_bar, _ = self._advance()
        return RuleUpdate(first.policy, first.feature_expectations, self._margin, mu_bar=mu_bar)

    def restore(self, resume: ApprenticeshipResult) -> None:
        if resume.algorithm != self.algorithm or not np.array_equal(
            resume.mu_expert, self.mu_expert
        ):
            raise ValueError(
                "resume must come from a run of the same algorithm on the same mu_expert"
            )
        self._mus = [record.feature_expectations for record in resume.history]
        self._scale = self._tolerance(self._mus[0])

    def stop_reason(self) -> str | None:
        if self._margin <= self.eps:
            return "margin <= eps"
        if self._repeated and self._margin >= self._previous_margin - self._scale:
            return "stalled"
        return None

    def next_weights(self) -> tuple[np.ndarray, np.ndarray]:
        unit_weights = self._weights / self._margin
        return unit_weights, unit_weights

    def update(self, iteration: int, response: InnerLoopResponse[Any]) -> RuleUpdate:
        mu_new = response.feature_expectations
        self._repeated = bool(min(stable_norm(mu_new - mu) for mu in self._mus) <= self._scale)
        self._mus.append(mu_new)
        self._previous_margin = self._margin
        mu_bar, beta = self._advance()
        return RuleUpdate(
            response.policy, mu_new, self._margin, mu_bar=mu_bar, beta=beta, repeated=self._repeated
        )

    def mixture(self) -> tuple[np.ndarray, np.ndarray | None]:
        return nearest_point_in_hull(self.mu_expert, np.array(self._mus)).weights, None

    def _advance(self) -> tuple[np.ndarray | None, float | None]:
        raise NotImplementedError


class ProjectionRule(_HullRule):
    """Projection's update rule: ``w = mu_E - mu_bar``.

    ``mu_bar`` is the projection of ``mu_E`` onto successive segments ``[mu_bar, mu_new]``
    (:func:`~apprenticeship.projection_step`).
    """

    algorithm = "projection"

    def __init__(self, mu_expert: np.ndarray, *, eps: float, max_iterations: int) -> None:
        super().__init__(mu_expert, eps=eps, max_iterations=max_iterations)
        self._mu_bar = np.zeros_like(mu_expert)  # mu_0 once started
        self._projection_weights = np.ones(1)

    def restore(self, resume: ApprenticeshipResult) -> None:
        """Rebuild the state from ``resume``: its ``mu_j``, ``mu_bar`` and projection weights."""
        super().restore(resume)
        last = resume.history[-1]
        self._mu_bar = last.feature_expectations if last.mu_bar is None else last.mu_bar
        self._set_direction()
        if resume.projection_weights is not None:
            self._projection_weights = resume.projection_weights

    def mixture(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The hull weights, and projection's own weights of ``mu_bar`` on ``pi_0 .. pi_i``."""
        return super().mixture()[0], self._projection_weights

    def _advance(self) -> tuple[np.ndarray | None, float | None]:
        if len(self._mus) == 1:  # iteration 0: mu_bar = mu_0
            self._mu_bar = self._mus[0]
            self._set_direction()
            return self._mu_bar, None
        step = projection_step(self.mu_expert, self._mu_bar, self._mus[-1])
        self._mu_bar, self._weights, self._margin = step.mu_bar, step.weights, step.margin
        self._projection_weights = np.append(
            (1.0 - step.beta) * self._projection_weights, step.beta
        )
        return self._mu_bar, step.beta

    def _set_direction(self) -> None:
        self._weights = self.mu_expert - self._mu_bar
        self._margin = stable_norm(self._weights)


class MaxMarginRule(_HullRule):
    """Max-margin's update rule: ``w`` and ``t`` solve the max-margin program.

    The program is over all ``mu_j`` so far (:func:`~apprenticeship.max_margin_step`, the
    distance from ``mu_E`` to their hull).
    """

    algorithm = "max_margin"

    def restore(self, resume: ApprenticeshipResult) -> None:
        """Rebuild the state from ``resume``: its ``mu_j``, then ``w`` and ``t`` solved again."""
        super().restore(resume)
        self._advance()

    def _advance(self) -> tuple[np.ndarray | None, float | None]:
        step = max_margin_step(self.mu_expert, np.array(self._mus))
        self._weights, self._margin = step.weights * step.margin, step.margin
        return None, None
