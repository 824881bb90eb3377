"""An inner loop that replays given responses: the tutorial's worked example, and tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import check_gamma, frozen
from apprenticeship.inner_loops.base import InnerLoopResponse


class ReplayInnerLoop:
    """Answers the ``i``-th call of :meth:`best_response` with the ``i``-th given ``mu``.

    Policies are labels: ``0`` for the initial policy with ``initial_mu``, ``i`` for the
    ``i``-th response. The weights of every call are kept in :attr:`requested_weights`.
    ``gamma`` is the discount the given ``mu`` were computed with, if known (default ``None``,
    as in the tutorial's worked example, which gives none).

    Example (the tutorial's worked example):
        >>> import apprenticeship as ap
        >>> inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
        >>> result = ap.projection([0.8, 0.6], inner, eps=0.1)
        >>> [round(t, 4) for t in result.margins]
        [0.7211, 0.3536, 0.0943]
    """

    def __init__(
        self,
        initial_mu: npt.ArrayLike,
        responses: Sequence[npt.ArrayLike],
        *,
        gamma: float | None = None,
    ) -> None:
        self._gamma = None if gamma is None else check_gamma(gamma)
        self._initial = InnerLoopResponse(0, frozen(initial_mu, np.float64))
        # Copies: editing the given arrays later must not change what is replayed.
        self._responses = [frozen(mu, np.float64) for mu in responses]
        for index, mu in enumerate(self._responses):
            if mu.shape != self._initial.feature_expectations.shape:
                raise ValueError(
                    f"response {index} has shape {mu.shape}, the initial mu has "
                    f"{self._initial.feature_expectations.shape}"
                )
        self.requested_weights: list[np.ndarray] = []

    @property
    def n_features(self) -> int:
        """The length of the replayed ``mu``."""
        return int(self._initial.feature_expectations.shape[0])

    @property
    def gamma(self) -> float | None:
        """The discount given (``None`` when none was)."""
        return self._gamma

    def initial_policy(self) -> int:
        """Policy 0, whose ``mu`` is ``initial_mu``."""
        return 0

    def evaluate(self, policy: int, rng: np.random.Generator) -> InnerLoopResponse[int]:
        """The replayed ``mu`` of policy ``policy`` (0: ``initial_mu``; ``i``: response ``i``)."""
        if policy == 0:
            return self._initial
        return InnerLoopResponse(policy, self._responses[policy - 1])

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> InnerLoopResponse[int]:
        """The next response in order, whatever ``weights`` is; ``weights`` is recorded.

        Raises:
            ValueError: every response has been given out.
        """
        call = len(self.requested_weights)
        if call >= len(self._responses):
            raise ValueError(
                f"ReplayInnerLoop ran out of responses after {call} calls; give more responses "
                "or a smaller max_iterations"
            )
        self.requested_weights.append(np.array(weights, dtype=np.float64))
        return InnerLoopResponse(call + 1, self._responses[call])
