"""MWAL's game: the multiplicative weights, the payoffs and the folded features.

:class:`MWALRule` is the state :func:`~apprenticeship.algorithms.multiplicative_weights.mwal`
hands to the outer-loop driver: the adversary's weights (as logarithms), updated by ``beta`` to
each best response's payoff ``X``, the running sum of the ``mu_t`` and the mixture. The algorithm,
its bound and the folding of features of unknown sign are described in
:mod:`apprenticeship.algorithms.multiplicative_weights`.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from apprenticeship.algorithms.driver import RuleUpdate
from apprenticeship.algorithms.result import ApprenticeshipResult
from apprenticeship.inner_loops.base import InnerLoopResponse

__all__ = ["COMPLETED", "IN_PROGRESS", "RANGE_TOLERANCE", "Fold", "MWALRule", "check_range"]

#: How features of unknown sign are folded: ``[phi, 1 - phi]`` or ``[phi, -phi]``.
Fold = Literal["complement", "negate"]

#: Slack on ``(1 - gamma) mu`` in ``[0, 1]`` (round-off, truncated Monte Carlo estimates).
RANGE_TOLERANCE = 1e-6

#: ``stop_reason`` of a finished run and of the partial results passed to ``checkpoint``.
COMPLETED = "completed"
IN_PROGRESS = "in progress"


class MWALRule:
    """MWAL's state for :func:`~apprenticeship.algorithms.driver.run_outer_loop`.

    The multiplicative weights (as logarithms), the running sum of the ``mu_t`` and the policies
    seen so far (repeats share one object). Its mixture is uniform over ``pi_1 .. pi_T``.
    """

    algorithm = "mwal"
    in_progress_reason = IN_PROGRESS
    exhausted_reason = COMPLETED

    def __init__(
        self,
        mu_expert: np.ndarray,
        *,
        gamma: float,
        fold: Fold | None,
        n_iterations: int,
        eps: float,
    ) -> None:
        self._k = mu_expert.shape[0]
        self._gamma = gamma
        self._fold = fold
        self.mu_expert = _fold(mu_expert, gamma, fold)
        self.eps = eps
        self.last_iteration = n_iterations
        n_game = self.mu_expert.shape[0]
        self._log_beta = math.log(1.0 / (1.0 + math.sqrt(2.0 * math.log(n_game) / n_iterations)))
        self._scale = 1e-10 * (1.0 + float(np.abs(self.mu_expert).max()))
        self._log_weights = np.zeros(n_game)
        self._mu_sum = np.zeros(n_game)
        self._seen: dict[bytes, Any] = {}  # the first policy of each mu (by rounded key)
        self._iterations = 0

    def start(self, first: InnerLoopResponse[Any]) -> RuleUpdate:
        """Iteration 0: ``pi_0``'s folded ``mu`` and game margin; MWAL makes no update for it."""
        mu = self._game_mu(first, "the initial policy's mu")
        self._seen[_key(mu, self._scale)] = first.policy
        return RuleUpdate(first.policy, mu, float((self.mu_expert - mu).max()), timed=False)

    def restore(self, resume: ApprenticeshipResult) -> None:
        """Rebuild the weights and the sum of the ``mu_t`` from an ``ap.mwal`` result.

        The result must be on the same game.

        Raises:
            ValueError: ``resume`` is not an MWAL result on the same folded ``mu_expert``,
                or has more than ``T`` iterations.
        """
        if (
            not isinstance(resume, ApprenticeshipResult)
            or resume.algorithm != "mwal"
            or resume.mu_expert.shape != self.mu_expert.shape
            or not np.allclose(resume.mu_expert, self.mu_expert, rtol=1e-12, atol=self._scale)
        ):
            raise ValueError(
                "resume must be an ap.mwal result on the same mu_expert with the same fold"
            )
        if resume.iterations > self.last_iteration:
            raise ValueError(
                f"resume already has {resume.iterations} iterations, more than "
                f"T = {self.last_iteration}; pass the n_iterations (or eps) of the interrupted run"
            )
        mus = np.array([record.feature_expectations for record in resume.history[1:]])
        if mus.size:
            self._mu_sum = mus.sum(axis=0)
            payoffs = _payoffs(mus, self.mu_expert, self._gamma)
            self._log_weights = self._log_beta * payoffs.sum(axis=0)
        for record, policy in zip(resume.history, resume.policies, strict=True):
            self._seen.setdefault(_key(record.feature_expectations, self._scale), policy)
        self._iterations = resume.iterations

    def stop_reason(self) -> str | None:
        """Always ``None``: MWAL plays all its ``T`` rounds."""
        return None  # MWAL always plays its T rounds

    def next_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The normalised multiplicative weights, and the real weights the inner loop answers.

        With folded features the real weights are the differences of the two halves.
        """
        weights = np.exp(self._log_weights - self._log_weights.max())
        weights /= weights.sum()
        weights.setflags(write=False)
        k = self._k
        real_weights = weights if self._fold is None else weights[:k] - weights[k:]
        return weights, np.array(real_weights)

    def update(self, iteration: int, response: InnerLoopResponse[Any]) -> RuleUpdate:
        """Multiply the weights by ``beta`` to the response's payoff; add its ``mu`` to the sum.

        The margin is that of the mean ``mu`` of the responses so far.
        """
        mu = self._game_mu(response, f"the response at iteration {iteration}")
        # Both mu and mu_E passed _check_range, so X lies in [1/4, 3/4] (up to the tolerance).
        payoff = _payoffs(mu[None, :], self.mu_expert, self._gamma)[0]
        self._log_weights = self._log_weights + self._log_beta * payoff
        self._mu_sum = self._mu_sum + mu
        self._iterations = iteration
        key = _key(mu, self._scale)
        repeated = key in self._seen
        policy = response.policy
        if repeated and _same_policy(self._seen[key], policy):
            policy = self._seen[key]  # share one object between repeats (memory)
        self._seen.setdefault(key, policy)
        margin = float((self.mu_expert - self._mu_sum / iteration).max())
        return RuleUpdate(policy, mu, margin, repeated=repeated)

    def mixture(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The uniform mixture over ``pi_1 .. pi_T`` (``pi_0`` alone before any response)."""
        t = self._iterations
        mixture = np.full(t + 1, 1.0 / t if t else 0.0)
        mixture[0] = 0.0 if t else 1.0
        return mixture, None

    def _game_mu(self, response: InnerLoopResponse[Any], name: str) -> np.ndarray:
        """The response's ``mu``, range-checked and folded into the game's features."""
        mu = response.feature_expectations
        check_range(mu, self._gamma, name)
        return _fold(mu, self._gamma, self._fold)


def check_range(mu: np.ndarray, gamma: float, name: str) -> None:
    """Refuse a ``mu`` whose ``(1 - gamma) mu`` leaves ``[0, 1]`` by more than the tolerance.

    MWAL's payoff ``X`` lies in ``[1/4, 3/4]`` only for ``mu`` in that range.

    Args:
        mu: feature expectations, shape ``(k,)``.
        gamma: their discount.
        name: what ``mu`` is, for the message.

    Raises:
        ValueError: a component lies outside the range (the message names it and the fix).
    """
    scaled = (1.0 - gamma) * mu
    bad = (scaled < -RANGE_TOLERANCE) | (scaled > 1.0 + RANGE_TOLERANCE)
    if bad.any():
        index = int(np.argmax(bad))
        raise ValueError(
            f"{name} has (1 - gamma) mu = {scaled[index]:.6g} outside [0, 1] at feature {index}; "
            "MWAL's payoff needs features in [0, 1] (ap.normalize_features) and mu in the same "
            "discounting (gamma) as the inner loop"
        )


def _fold(mu: np.ndarray, gamma: float, fold: Fold | None) -> np.ndarray:
    if fold is None:
        folded = mu.copy()
    elif fold == "complement":
        folded = np.concatenate([mu, 1.0 / (1.0 - gamma) - mu])
    else:
        folded = np.concatenate([mu, -mu])
    folded.setflags(write=False)
    return folded


def _payoffs(mus: np.ndarray, expert: np.ndarray, gamma: float) -> np.ndarray:
    """``X = ((1 - gamma)(mu - mu_E) + 2) / 4`` for each row of ``mus``."""
    return np.asarray(((1.0 - gamma) * (mus - expert) + 2.0) / 4.0)


def _key(mu: np.ndarray, scale: float) -> bytes:
    return bytes(np.round(np.asarray(mu) / scale).astype(np.int64).tobytes())


def _same_policy(first: Any, second: Any) -> bool:
    try:
        return bool(first == second)
    except (TypeError, ValueError):  # e.g. array-valued comparisons of arbitrary policies
        return False
