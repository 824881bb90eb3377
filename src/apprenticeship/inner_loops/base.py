"""The inner-loop interface: anything that maps reward weights to a policy and its ``mu``.

The outer loop (projection, max-margin) sees only vectors and this interface, so an exact
tabular planner, a planner with Monte Carlo evaluation, a replayed list of responses (the tutorial's
worked example) or a deep RL learner on a Gymnasium environment all plug in unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

from apprenticeship._validation import as_real_array

PolicyT = TypeVar("PolicyT")
PolicyT_co = TypeVar("PolicyT_co", covariant=True)


@dataclass(frozen=True)
class InnerLoopResponse(Generic[PolicyT]):
    """A policy, its (exact or estimated) feature expectations, and the inner loop's statistics.

    ``statistics`` holds numbers such as planning iterations and seconds spent, recorded in the
    outer loop's history as they are. ``standard_error``, for estimated ``mu`` (Monte Carlo),
    is the standard error of each feature's estimate; ``None`` (the default) means exact, as
    the tabular and replayed inner loops are. The outer loop propagates it to the margin ``t``
    (:attr:`~apprenticeship.IterationRecord.margin_standard_error`).
    """

    policy: PolicyT
    feature_expectations: np.ndarray
    statistics: Mapping[str, float] = field(default_factory=dict)
    standard_error: np.ndarray | None = None

    def __post_init__(self) -> None:
        mu = as_real_array(self.feature_expectations, "an inner loop's mu", copy=True)
        if mu.ndim != 1 or not np.isfinite(mu).all():
            raise ValueError(
                f"an inner loop must return finite 1-D feature expectations, got shape {mu.shape}"
            )
        mu.setflags(write=False)
        object.__setattr__(self, "feature_expectations", mu)
        object.__setattr__(self, "statistics", dict(self.statistics))
        if self.standard_error is not None:
            error = as_real_array(self.standard_error, "an inner loop's standard_error", copy=True)
            if error.shape != mu.shape or not np.isfinite(error).all() or (error < 0).any():
                raise ValueError(
                    "an inner loop's standard_error must be finite, >= 0 and of the shape of "
                    f"mu {mu.shape}, got shape {error.shape}"
                )
            error.setflags(write=False)
            object.__setattr__(self, "standard_error", error)


@runtime_checkable
class InnerLoop(Protocol[PolicyT]):
    """What the apprenticeship outer loop needs from the forward RL problem.

    ``rng`` is the outer loop's generator, for inner loops that sample.
    """

    @property
    def n_features(self) -> int:
        """The dimension ``k`` of ``mu``."""

    @property
    def gamma(self) -> float | None:
        """The discount of ``mu``, ``None`` where unknown (e.g. replayed numbers).

        Without it the outer loop reports no ``(1 - gamma)``-scaled figures and MWAL needs
        ``gamma=``.
        """

    def initial_policy(self) -> PolicyT:
        """The default ``pi_0`` (the uniformly random policy where that exists)."""

    def evaluate(self, policy: PolicyT, rng: np.random.Generator) -> InnerLoopResponse[PolicyT]:
        """``policy`` with its feature expectations ``mu(policy)``."""

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> InnerLoopResponse[PolicyT]:
        """A (near-)optimal policy for ``R = weights . phi``, with its ``mu``.

        Implementations may keep state between calls, e.g. to warm-start from the previous response.
        """
