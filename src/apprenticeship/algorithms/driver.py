"""The outer-loop driver: the scaffolding that projection, max-margin and MWAL share.

Every outer loop alternates: choose reward weights from what the learner can reach so far, ask
the inner loop for a best response to them, and fold the response's ``mu`` into the
algorithm's state. What differs between algorithms is that choice and that fold, an
:class:`UpdateRule`; :func:`run_outer_loop` does everything else: iteration 0 (the ``mu`` of
``pi_0``), the history of :class:`~apprenticeship.IterationRecord`, the callback, resuming an
earlier result, checkpoints, the stop reason and the final
:class:`~apprenticeship.ApprenticeshipResult`.

The loop itself is :func:`iterate_outer_loop`: an iterator whose every ``next()`` computes one
iteration and returns an :class:`IterationStep` (the record and the policy it belongs to), so a
caller can pace, inspect or abandon a run between iterations, and take the result so far at any
time. :func:`run_outer_loop` drains it; its ``callback`` and ``checkpoint`` are adapters over
the steps. A callback that returns ``True`` stops the run (the convention of every learner's
callback in the package: ``None`` or ``False`` go on).

A new outer loop is one class with the members of :class:`UpdateRule` and a public function
that validates its arguments, builds the rule and returns ``run_outer_loop(rule, ...)``
(:mod:`.learner` and :mod:`.multiplicative_weights` are the examples).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import (
    as_float_vector,
    callback_stops,
    check_squarable,
)
from apprenticeship.algorithms.mixing import mixture_or_initial_policy
from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord
from apprenticeship.algorithms.stopping import (
    MIN_MARGIN_IMPROVEMENT,
    NOT_IMPROVING,
    WITHIN_NOISE,
    margin_not_improving,
    margin_standard_error,
    margin_within_noise,
    warn_not_improving,
)
from apprenticeship.inner_loops.base import InnerLoop, InnerLoopResponse

#: Called with every new :class:`IterationRecord` (for progress displays and logging);
#: returning ``True`` stops the run after that iteration, ``None`` or ``False`` lets it go on
#: (the convention of every learner's callback in the package).
IterationCallback = Callable[[IterationRecord], bool | None]

#: Called after every iteration with the result so far (e.g. to save it).
Checkpoint = Callable[[ApprenticeshipResult], None]


@dataclass(frozen=True, eq=False)
class RuleUpdate:
    """What an update rule made of one inner-loop response.

    Iteration ``i``'s record, less the weights asked for (from :meth:`UpdateRule.next_weights`)
    and the timings.

    Attributes:
        policy: the policy kept as ``pi_i`` (the response's, or an equal one kept before).
        feature_expectations: ``mu_i`` as the result records it.
        margin: ``t_i`` after this iteration.
        mu_bar: projection's ``mu_bar_i`` (``None`` for the other algorithms).
        beta: projection's step (``None`` for iteration 0 and the other algorithms).
        repeated: ``mu_i`` equals an earlier ``mu_j``.
        timed: whether the record reports the update's ``step_seconds`` (MWAL's iteration 0
            does no update and reports none).
    """

    policy: Any
    feature_expectations: np.ndarray
    margin: float
    mu_bar: np.ndarray | None = None
    beta: float | None = None
    repeated: bool = False
    timed: bool = True


class UpdateRule(Protocol):
    """An outer-loop algorithm's state and update, as :func:`run_outer_loop` drives it.

    * ``algorithm``, ``mu_expert``, ``eps``: recorded in the result (``mu_expert`` as the game
      sees it, e.g. folded for MWAL); ``converged`` is ``margin <= eps``.
    * ``last_iteration``: the last iteration index the run may reach.
    * ``in_progress_reason``: the stop reason of checkpoints taken before the run ends;
      ``exhausted_reason``: the stop reason once ``last_iteration`` is reached.

    The driver calls :meth:`start` (or :meth:`restore`), then :meth:`next_weights` and
    :meth:`update` once per iteration, asking :meth:`stop_reason` after each.
    """

    algorithm: str
    mu_expert: np.ndarray
    eps: float
    last_iteration: int
    in_progress_reason: str
    exhausted_reason: str

    def start(self, first: InnerLoopResponse[Any]) -> RuleUpdate:
        """Iteration 0, from the inner loop's evaluation of ``pi_0``."""

    def restore(self, resume: ApprenticeshipResult) -> None:
        """Check that an earlier result can be continued, and rebuild the state from it.

        Called instead of :meth:`start`.
        """

    def stop_reason(self) -> str | None:
        """Why the run must stop now (``None`` to go on).

        Asked after :meth:`start`, :meth:`restore` and every :meth:`update`.
        """

    def next_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(recorded, asked)``: the weights the record keeps and those the inner loop answers.

        They differ when MWAL folds features.
        """

    def update(self, iteration: int, response: InnerLoopResponse[Any]) -> RuleUpdate:
        """Fold the inner loop's response of iteration ``iteration`` into the state."""

    def mixture(self) -> tuple[np.ndarray, np.ndarray | None]:
        """``(mixture_weights, projection_weights)`` of the result so far."""


def check_mu_expert(mu_expert: npt.ArrayLike, inner_loop: InnerLoop[Any]) -> np.ndarray:
    """``mu_E`` as a float vector with the inner loop's number of features."""
    expert = as_float_vector(mu_expert, "mu_expert", copy=True)  # the caller's stays theirs
    expert.setflags(write=False)
    check_squarable(expert, "mu_expert")
    if expert.shape[0] != inner_loop.n_features:
        raise ValueError(
            f"mu_expert has {expert.shape[0]} features but the inner loop has "
            f"{inner_loop.n_features}"
        )
    return expert


def iterate_outer_loop(
    rule: UpdateRule,
    inner_loop: InnerLoop[Any],
    *,
    rng: np.random.Generator,
    gamma: float | None,
    initial_policy: Any = None,
    resume: ApprenticeshipResult | None = None,
    expert_standard_error: npt.ArrayLike | None = None,
    stop_within_noise: float | None = None,
    stop_not_improving: int | None = None,
    keep_initial_within_noise: float | None = None,
) -> OuterLoopSteps:
    """The outer loop of ``rule`` against ``inner_loop`` as an iterator of its iterations.

    Each ``next()`` computes one iteration (the first: iteration 0, the evaluation of
    ``pi_0``; after ``resume``: the first new one) and returns its :class:`IterationStep`;
    the iterator ends after the step whose ``stop_reason`` is set. Nothing runs until the
    first ``next()``; the arguments are checked at once. Stepping, pausing or dropping the
    iterator half way is safe: :meth:`OuterLoopSteps.result` is the result so far, and it
    resumes like a checkpoint.

    Args:
        rule: the algorithm (see :class:`UpdateRule`).
        inner_loop: any :class:`~apprenticeship.InnerLoop`.
        rng: passed on to the inner loop.
        gamma: recorded in the result (for its ``(1 - gamma)``-scaled figures).
        initial_policy: ``pi_0``; default the inner loop's.
        resume: an earlier result to continue (``rule.restore`` checks it); its iterations are
            kept (not yielded again) and its wall time carries on.
        expert_standard_error: the standard error of each feature of ``mu_E`` where it was
            estimated from demonstrations (``None``: exact). With it, or with responses that
            carry a ``standard_error``, every record gets its ``margin_standard_error``.
        stop_within_noise: ``z``: also stop (``stop_reason="within noise"``) once
            ``t - z se(t) <= eps``, the margin's confidence interval reaching ``eps``: further
            iterations would answer ``w``'s that the estimates' noise points. Only records
            with a ``margin_standard_error`` can stop this way.
        stop_not_improving: ``k``: warn (one :class:`~apprenticeship.errors.NotImprovingWarning`
            naming the likely fixes) and stop (``stop_reason="not improving"``) once ``k``
            iterations have not lowered the best margin by :data:`MIN_MARGIN_IMPROVEMENT` of
            itself (:func:`margin_not_improving`); the same warning, without a stop, when
            ``pi_0`` already meets ``eps``, which features that cannot tell the expert from
            random actions also give.
        keep_initial_within_noise: ``z``: the result's mixture puts all weight on ``pi_0``
            unless it is nearer ``mu_E`` than ``pi_0`` by more than ``z`` standard errors of
            ``t_0`` (:func:`~apprenticeship.algorithms.mixing.mixture_or_initial_policy`); needs
            iteration 0's ``margin_standard_error``.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.algorithms.driver import iterate_outer_loop
        >>> inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
        >>> rule = ap.algorithms.ProjectionRule(np.array([0.8, 0.6]), eps=0.1, max_iterations=9)
        >>> steps = iterate_outer_loop(rule, inner, rng=np.random.default_rng(0), gamma=None)
        >>> first = next(steps)  # iteration 0: pi_0 (here the replay's index 0) and its mu
        >>> first.record.iteration, first.policy, first.stop_reason
        (0, 0, None)
        >>> steps.result().stop_reason  # so far: what a checkpoint would hold
        'max_iterations'
        >>> [(s.record.iteration, round(s.record.margin, 4), s.stop_reason) for s in steps]
        [(1, 0.3536, None), (2, 0.0943, 'margin <= eps')]
        >>> steps.finished, steps.result().stop_reason
        (True, 'margin <= eps')
    """
    return OuterLoopSteps(
        rule,
        inner_loop,
        rng=rng,
        gamma=gamma,
        initial_policy=initial_policy,
        resume=resume,
        expert_standard_error=expert_standard_error,
        stop_within_noise=stop_within_noise,
        stop_not_improving=stop_not_improving,
        keep_initial_within_noise=keep_initial_within_noise,
    )


@dataclass(frozen=True, eq=False)
class IterationStep:
    """One iteration of an outer loop, as :func:`iterate_outer_loop` yields it.

    Attributes:
        record: the iteration's :class:`~apprenticeship.IterationRecord` (as the result keeps
            it).
        policy: ``pi_i``, the policy the record's ``mu_i`` belongs to (``result.policies[i]``).
        stop_reason: why the loop stops after this iteration (the result's ``stop_reason``),
            or ``None`` while it goes on: set exactly on the last step.
    """

    record: IterationRecord
    policy: Any
    stop_reason: str | None = None

    @property
    def last(self) -> bool:
        """Whether the loop stops after this step."""
        return self.stop_reason is not None


class OuterLoopSteps(Iterator[IterationStep]):
    """The iterator :func:`iterate_outer_loop` returns.

    One :class:`IterationStep` per ``next()``, and the result so far at any time
    (:meth:`result`).
    """

    def __init__(
        self,
        rule: UpdateRule,
        inner_loop: InnerLoop[Any],
        *,
        rng: np.random.Generator,
        gamma: float | None,
        initial_policy: Any = None,
        resume: ApprenticeshipResult | None = None,
        expert_standard_error: npt.ArrayLike | None = None,
        stop_within_noise: float | None = None,
        stop_not_improving: int | None = None,
        keep_initial_within_noise: float | None = None,
    ) -> None:
        self._start = time.perf_counter()
        self._expert_error: np.ndarray | None = None
        if expert_standard_error is not None:
            error = as_float_vector(expert_standard_error, "expert_standard_error")
            if error.shape != rule.mu_expert.shape or (error < 0).any():
                raise ValueError(
                    f"expert_standard_error must hold {rule.mu_expert.shape[0]} values >= 0 "
                    f"(one per feature of mu_expert), got {error.shape[0]}"
                )
            self._expert_error = error
        self._rule = rule
        self._inner_loop = inner_loop
        self._rng = rng
        self._gamma = gamma
        self._initial_policy = initial_policy
        self._stop_within_noise = stop_within_noise
        self._stop_not_improving = stop_not_improving
        self._keep_initial = keep_initial_within_noise
        self._history: list[IterationRecord] = []
        self._policies: list[Any] = []
        self._reason: str | None = None
        if resume is not None:
            rule.restore(resume)
            self._policies = list(resume.policies)
            self._history = list(resume.history)
            self._start -= self._history[-1].wall_seconds
            self._reason = self._stop_reason()

    @property
    def rule(self) -> UpdateRule:
        """The algorithm's rule (its state moves with the steps)."""
        return self._rule

    @property
    def history(self) -> tuple[IterationRecord, ...]:
        """The records so far (a resumed run's included)."""
        return tuple(self._history)

    @property
    def finished(self) -> bool:
        """Whether the loop has stopped (the next ``next()`` raises ``StopIteration``)."""
        if not self._history:
            return False
        return self._reason is not None or len(self._history) > self._rule.last_iteration

    def result(self) -> ApprenticeshipResult:
        """The result so far: the final one once :attr:`finished`, else a checkpoint's.

        A checkpoint's holds the rule's in-progress stop reason, or its exhausted one at its
        last iteration.

        Raises:
            RuntimeError: before the first step (there is no iteration 0 yet).
        """
        if not self._history:
            raise RuntimeError("the outer loop has no iteration yet: call next() on it first")
        rule = self._rule
        reason = self._reason
        if reason is None:
            exhausted = len(self._history) > rule.last_iteration
            reason = rule.exhausted_reason if exhausted else rule.in_progress_reason
        mixture_weights, projection_weights = rule.mixture()
        if self._keep_initial is not None:
            mixture_weights = mixture_or_initial_policy(
                mixture_weights,
                rule.mu_expert,
                [record.feature_expectations for record in self._history],
                self._history[0].margin_standard_error,
                self._keep_initial,
            )
        return ApprenticeshipResult(
            algorithm=rule.algorithm,
            mu_expert=rule.mu_expert,
            eps=float(rule.eps),
            history=tuple(self._history),
            policies=tuple(self._policies),
            mixture_weights=mixture_weights,
            projection_weights=projection_weights,
            converged=self._history[-1].margin <= rule.eps,
            stop_reason=reason,
            gamma=self._gamma,
        )

    def run(
        self, *, callback: IterationCallback | None = None, checkpoint: Checkpoint | None = None
    ) -> ApprenticeshipResult:
        """Take the remaining steps and return the final result (:func:`run_outer_loop`).

        Args:
            callback: called with each new record; returning ``True`` stops the run there
                (the result is then the one a checkpoint of that iteration holds, and resumes
                like one).
            checkpoint: called after every iteration but iteration 0 with the result so far.
        """
        for step in self:
            stop = callback is not None and callback_stops(callback(step.record))
            if checkpoint is not None and step.record.iteration > 0:
                checkpoint(self.result())
            if stop:
                break
        return self.result()

    def __next__(self) -> IterationStep:
        rule, inner_loop = self._rule, self._inner_loop
        if not self._history:
            self._start = time.perf_counter()  # a fresh run's clock starts with iteration 0
            policy = (
                inner_loop.initial_policy()
                if self._initial_policy is None
                else self._initial_policy
            )
            response = check_response(inner_loop.evaluate(policy, self._rng), inner_loop.n_features)
            step_start = time.perf_counter()
            update = rule.start(response)
            iteration, recorded = 0, None
        elif self.finished:
            raise StopIteration
        else:
            iteration = len(self._history)
            recorded, asked = rule.next_weights()
            response = check_response(
                inner_loop.best_response(asked, self._rng), inner_loop.n_features
            )
            step_start = time.perf_counter()
            update = rule.update(iteration, response)
        record = _record(iteration, recorded, update, response, step_start, self._start)
        self._history.append(self._with_error(record))
        self._policies.append(update.policy)
        self._reason = self._stop_reason()
        reason = self._reason
        if reason is None and iteration >= rule.last_iteration:
            reason = rule.exhausted_reason
        return IterationStep(self._history[-1], update.policy, reason)

    def _with_error(self, record: IterationRecord) -> IterationRecord:
        """``record`` with its margin's standard error, where one is known."""
        history = self._history
        errors = [r.feature_standard_error for r in history] + [record.feature_standard_error]
        if self._expert_error is None and all(error is None for error in errors):
            return record
        mus = np.array([r.feature_expectations for r in history] + [record.feature_expectations])
        mixture_weights, projection_weights = self._rule.mixture()
        combination = mixture_weights if projection_weights is None else projection_weights
        se = margin_standard_error(
            self._rule.mu_expert, mus, combination, record.margin, self._expert_error, errors
        )
        return dataclasses.replace(record, margin_standard_error=se)

    def _stop_reason(self) -> str | None:
        reason = self._rule.stop_reason()
        if reason is None and self._stop_within_noise is not None:
            last = self._history[-1]
            within = margin_within_noise(
                last.margin, last.margin_standard_error, self._rule.eps, self._stop_within_noise
            )
            reason = WITHIN_NOISE if within else None
        return self._not_improving(reason)

    def _not_improving(self, reason: str | None) -> str | None:
        """``reason``, or ``"not improving"`` with its warning (``stop_not_improving``)."""
        k = self._stop_not_improving
        margins = [record.margin for record in self._history]
        if k is None:
            return reason
        if len(margins) == 1 and margins[0] <= self._rule.eps:
            warn_not_improving(
                f"pi_0 already has a margin of {margins[0]:.4g} <= eps {self._rule.eps:.4g}"
            )
        if reason is not None or not margin_not_improving(margins, k):
            return reason
        warn_not_improving(
            f"the margin has not fallen by {MIN_MARGIN_IMPROVEMENT:.0%} in {k} iterations "
            f"({min(margins[:-k]):.4g} -> {margins[-1]:.4g}); stopping"
        )
        return NOT_IMPROVING


def run_outer_loop(
    rule: UpdateRule,
    inner_loop: InnerLoop[Any],
    *,
    rng: np.random.Generator,
    gamma: float | None,
    initial_policy: Any = None,
    callback: IterationCallback | None = None,
    resume: ApprenticeshipResult | None = None,
    checkpoint: Checkpoint | None = None,
    expert_standard_error: npt.ArrayLike | None = None,
    stop_within_noise: float | None = None,
    stop_not_improving: int | None = None,
    keep_initial_within_noise: float | None = None,
) -> ApprenticeshipResult:
    """Drive ``rule`` against ``inner_loop`` until it stops or reaches its last iteration.

    :func:`iterate_outer_loop` (the same arguments) drained by :meth:`OuterLoopSteps.run`:
    ``callback`` and ``checkpoint`` are adapters over its steps.

    Args:
        rule: the algorithm (see :class:`UpdateRule`).
        inner_loop: any :class:`~apprenticeship.InnerLoop`.
        rng: passed on to the inner loop.
        gamma: recorded in the result (for its ``(1 - gamma)``-scaled figures).
        initial_policy: ``pi_0``; default the inner loop's.
        callback: called with each iteration's record; returning ``True`` stops the run after
            that iteration (the result a checkpoint of it would hold).
        resume: an earlier result to continue (``rule.restore`` checks it); its iterations are
            kept and its wall time carries on.
        checkpoint: called after every iteration with the result so far.
        expert_standard_error: as for :func:`iterate_outer_loop`.
        stop_within_noise: as for :func:`iterate_outer_loop`.
        stop_not_improving: as for :func:`iterate_outer_loop`.
        keep_initial_within_noise: as for :func:`iterate_outer_loop`.
    """
    steps = iterate_outer_loop(
        rule,
        inner_loop,
        rng=rng,
        gamma=gamma,
        initial_policy=initial_policy,
        resume=resume,
        expert_standard_error=expert_standard_error,
        stop_within_noise=stop_within_noise,
        stop_not_improving=stop_not_improving,
        keep_initial_within_noise=keep_initial_within_noise,
    )
    return steps.run(callback=callback, checkpoint=checkpoint)


def check_response(response: InnerLoopResponse[Any], n_features: int) -> InnerLoopResponse[Any]:
    """``response``, checked to be an :class:`InnerLoopResponse` with ``n_features`` of ``mu``."""
    if not isinstance(response, InnerLoopResponse):
        raise TypeError(f"the inner loop must return an InnerLoopResponse, got {type(response)}")
    if response.feature_expectations.shape != (n_features,):
        raise ValueError(
            f"the inner loop returned mu of shape {response.feature_expectations.shape}, "
            f"mu_expert has {(n_features,)}"
        )
    return response


def _record(
    iteration: int,
    weights: np.ndarray | None,
    update: RuleUpdate,
    response: InnerLoopResponse[Any],
    step_start: float,
    run_start: float,
) -> IterationRecord:
    statistics = dict(response.statistics)
    if update.timed:
        statistics["step_seconds"] = time.perf_counter() - step_start
    return IterationRecord(
        iteration=iteration,
        weights=weights,
        feature_expectations=update.feature_expectations,
        margin=update.margin,
        mu_bar=update.mu_bar,
        beta=update.beta,
        repeated=update.repeated,
        statistics=statistics,
        wall_seconds=time.perf_counter() - run_start,
        feature_standard_error=response.standard_error,
    )
