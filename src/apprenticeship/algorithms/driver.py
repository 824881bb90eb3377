"""The outer-loop driver: the scaffolding that projection, max-margin and MWAL share.

Every outer loop alternates: choose reward weights from what the learner can reach so far, ask
the inner loop for a best response to them, and fold the response's ``mu`` into the
algorithm's state. What differs between algorithms is that choice and that fold, an
:class:`UpdateRule`; :func:`run_outer_loop` does everything else: iteration 0 (the ``mu`` of
``pi_0``), the history of :class:`~apprenticeship.IterationRecord`, the callback, resuming an
earlier result, checkpoints, the stop reason and the final
:class:`~apprenticeship.ApprenticeshipResult`.

A new outer loop is one class with the members of :class:`UpdateRule` and a public function
that validates its arguments, builds the rule and returns ``run_outer_loop(rule, ...)``
(:mod:`.learner` and :mod:`.multiplicative_weights` are the examples).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import as_float_vector, check_squarable
from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord
from apprenticeship.inner_loops.base import InnerLoop, InnerLoopResponse

#: The stop reason of a margin within ``z`` standard errors of ``eps`` (``stop_within_noise``).
WITHIN_NOISE = "within noise"

#: Called with every new :class:`IterationRecord` (for progress displays and logging).
IterationCallback = Callable[[IterationRecord], None]

#: Called after every iteration with the result so far (e.g. to save it).
Checkpoint = Callable[[ApprenticeshipResult], None]


@dataclass(frozen=True, eq=False)
class RuleUpdate:
    """What an update rule made of one inner-loop response: iteration ``i``'s record, less
    the weights asked for (from :meth:`UpdateRule.next_weights`) and the timings.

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
    * ``start(first)``: iteration 0 from the inner loop's evaluation of ``pi_0``;
      ``restore(resume)``: check that an earlier result can be continued and rebuild the state
      from it (instead of ``start``).
    * ``stop_reason()``: why the run must stop now (``None`` to go on); asked after ``start``,
      ``restore`` and every ``update``.
    * ``next_weights()``: ``(recorded, asked)``: the weights the record keeps and those the
      inner loop answers (they differ when MWAL folds features).
    * ``update(iteration, response)``: fold the inner loop's response into the state.
    * ``mixture()``: ``(mixture_weights, projection_weights)`` of the result so far.
    """

    algorithm: str
    mu_expert: np.ndarray
    eps: float
    last_iteration: int
    in_progress_reason: str
    exhausted_reason: str

    def start(self, first: InnerLoopResponse[Any]) -> RuleUpdate: ...

    def restore(self, resume: ApprenticeshipResult) -> None: ...

    def stop_reason(self) -> str | None: ...

    def next_weights(self) -> tuple[np.ndarray, np.ndarray]: ...

    def update(self, iteration: int, response: InnerLoopResponse[Any]) -> RuleUpdate: ...

    def mixture(self) -> tuple[np.ndarray, np.ndarray | None]: ...


def check_mu_expert(mu_expert: npt.ArrayLike, inner_loop: InnerLoop[Any]) -> np.ndarray:
    """``mu_E`` as a float vector with the inner loop's number of features."""
    expert = as_float_vector(mu_expert, "mu_expert")
    check_squarable(expert, "mu_expert")
    if expert.shape[0] != inner_loop.n_features:
        raise ValueError(
            f"mu_expert has {expert.shape[0]} features but the inner loop has "
            f"{inner_loop.n_features}"
        )
    return expert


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
) -> ApprenticeshipResult:
    """Drive ``rule`` against ``inner_loop`` until it stops or reaches its last iteration.

    Args:
        rule: the algorithm (see :class:`UpdateRule`).
        inner_loop: any :class:`~apprenticeship.InnerLoop`.
        rng: passed on to the inner loop.
        gamma: recorded in the result (for its ``(1 - gamma)``-scaled figures).
        initial_policy: ``pi_0``; default the inner loop's.
        callback: called with each iteration's record.
        resume: an earlier result to continue (``rule.restore`` checks it); its iterations are
            kept and its wall time carries on.
        checkpoint: called after every iteration with the result so far.
        expert_standard_error: the standard error of each feature of ``mu_E`` where it was
            estimated from demonstrations (``None``: exact). With it, or with responses that
            carry a ``standard_error``, every record gets its ``margin_standard_error``.
        stop_within_noise: ``z``: also stop (``stop_reason="within noise"``) once
            ``t - z se(t) <= eps``, the margin's confidence interval reaching ``eps``: further
            iterations would answer ``w``'s that the estimates' noise points. Only records
            with a ``margin_standard_error`` can stop this way.
    """
    start = time.perf_counter()
    expert_error = None
    if expert_standard_error is not None:
        expert_error = as_float_vector(expert_standard_error, "expert_standard_error")
        if expert_error.shape != rule.mu_expert.shape or (expert_error < 0).any():
            raise ValueError(
                f"expert_standard_error must hold {rule.mu_expert.shape[0]} values >= 0 (one per "
                f"feature of mu_expert), got {expert_error.shape[0]}"
            )

    def with_error(record: IterationRecord) -> IterationRecord:
        errors = [r.feature_standard_error for r in history] + [record.feature_standard_error]
        if expert_error is None and all(error is None for error in errors):
            return record
        mus = np.array([r.feature_expectations for r in history] + [record.feature_expectations])
        mixture_weights, projection_weights = rule.mixture()
        combination = mixture_weights if projection_weights is None else projection_weights
        se = margin_standard_error(
            rule.mu_expert, mus, combination, record.margin, expert_error, errors
        )
        return dataclasses.replace(record, margin_standard_error=se)

    if resume is None:
        policy = inner_loop.initial_policy() if initial_policy is None else initial_policy
        first = check_response(inner_loop.evaluate(policy, rng), inner_loop.n_features)
        step_start = time.perf_counter()
        update = rule.start(first)
        history = []
        history.append(with_error(_record(0, None, update, first, step_start, start)))
        policies: list[Any] = [update.policy]
        if callback is not None:
            callback(history[0])
    else:
        rule.restore(resume)
        policies = list(resume.policies)
        history = list(resume.history)
        start -= history[-1].wall_seconds

    def finish(reason: str) -> ApprenticeshipResult:
        mixture_weights, projection_weights = rule.mixture()
        return ApprenticeshipResult(
            algorithm=rule.algorithm,
            mu_expert=rule.mu_expert,
            eps=float(rule.eps),
            history=tuple(history),
            policies=tuple(policies),
            mixture_weights=mixture_weights,
            projection_weights=projection_weights,
            converged=history[-1].margin <= rule.eps,
            stop_reason=reason,
            gamma=gamma,
        )

    def stop_reason() -> str | None:
        reason = rule.stop_reason()
        if reason is not None or stop_within_noise is None:
            return reason
        last = history[-1]
        within = margin_within_noise(
            last.margin, last.margin_standard_error, rule.eps, stop_within_noise
        )
        return WITHIN_NOISE if within else None

    reason = stop_reason()
    for iteration in range(len(history), rule.last_iteration + 1):
        if reason is not None:
            break
        recorded, asked = rule.next_weights()
        response = check_response(inner_loop.best_response(asked, rng), inner_loop.n_features)
        step_start = time.perf_counter()
        update = rule.update(iteration, response)
        policies.append(update.policy)
        record = _record(iteration, recorded, update, response, step_start, start)
        history.append(with_error(record))
        if callback is not None:
            callback(history[-1])
        reason = stop_reason()
        if checkpoint is not None:
            last = iteration == rule.last_iteration
            so_far = rule.exhausted_reason if last else rule.in_progress_reason
            checkpoint(finish(so_far if reason is None else reason))
    return finish(rule.exhausted_reason if reason is None else reason)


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


def margin_within_noise(margin: float, standard_error: float | None, eps: float, z: float) -> bool:
    """Whether ``t - z se(t) <= eps``: the margin's confidence interval reaches ``eps`` (the
    rule of ``stop_within_noise``). A margin without a standard error (exact, or 0) never is.

    Example:
        >>> margin_within_noise(1.0, 0.6, 0.0, 1.96), margin_within_noise(2.0, 0.6, 0.0, 1.96)
        (True, False)
    """
    if not standard_error:
        return False
    return margin - z * standard_error <= eps


def margin_standard_error(
    mu_expert: np.ndarray,
    mus: np.ndarray,
    combination: np.ndarray,
    margin: float,
    expert_error: np.ndarray | None,
    errors: list[np.ndarray | None],
) -> float | None:
    """The standard error of a margin ``t = ||mu_E - sum_j c_j mu_j||_2`` (delta method).

    With ``u = (mu_E - mu_c) / t`` the gradient of ``t``, independent estimates (the
    demonstrations and each iteration's Monte Carlo episodes) and the combination ``c`` held
    fixed, ``Var(t) ~ Var(u . mu_E) + sum_j c_j^2 Var(u . mu_j)``. Only per-feature standard
    errors are known, so each ``sd(u . X)`` is bounded by ``sum_f |u_f| se_f`` (Cauchy-Schwarz,
    true under any correlation between features): the result is an upper bound of the
    delta-method standard error, equal to it when one feature carries all the noise.

    For projection ``c`` is its tracked ``lambda`` (``mu_bar = lambda @ mu``), for max-margin the
    mixture (``t`` is the distance to the hull, whose derivative in each ``mu_j`` is ``c_j u`` by
    the envelope theorem). Returns ``None`` when ``t`` is not that distance (MWAL's margin, or
    folded features), or when ``t = 0``. ``errors[j] = None`` counts as exact.

    Example:
        >>> import numpy as np
        >>> mus = np.array([[0.0, 0.0], [2.0, 0.0]])
        >>> margin_standard_error(np.array([3.0, 0.0]), mus, np.array([0.0, 1.0]), 1.0,
        ...                       np.array([0.3, 9.0]), [None, np.array([0.4, 9.0])])
        0.5
    """
    if mus.shape[1] != mu_expert.shape[0] or combination.shape[0] != mus.shape[0]:
        return None
    gap = mu_expert - combination @ mus
    distance = float(np.linalg.norm(gap))
    if distance <= 0.0 or abs(distance - margin) > 1e-6 * max(1.0, distance):
        return None
    direction = np.abs(gap / distance)
    variance = 0.0 if expert_error is None else float(direction @ expert_error) ** 2
    for weight, error in zip(combination, errors, strict=True):
        if error is not None:
            variance += float(weight) ** 2 * float(direction @ error) ** 2
    return math.sqrt(variance)
