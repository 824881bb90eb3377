"""Value scales, default tolerances and the MacQueen stopping rule shared by every planner.

**Value scale.** With ``|R| <= r_max`` no policy's discounted value exceeds
``r_max / (1 - gamma)`` (:func:`value_scale`); with soft (log-sum-exp) backups the entropy adds
at most ``log A`` per step, so soft values stay below ``(r_max + log A) / (1 - gamma)``
(:func:`soft_value_scale`). Default tolerances are relative to these scales, so that a reward
scaled by ``c`` plans to the same relative accuracy.

**Stopping.** A backup ``T`` that is monotone and satisfies ``T(V + c) = T V + gamma c`` (the
``max`` Bellman backup, the soft backups) obeys the MacQueen bounds

    ``T V + gamma / (1 - gamma) min(T V - V) <= V* <= T V + gamma / (1 - gamma) max(T V - V)``

(Puterman, *Markov Decision Processes*, Sec. 6.6). :class:`MacQueenBounds` holds
``min(T V - V)`` and ``max(T V - V)`` and answers the two questions the planners stop on:
whether the greedy policy of ``T V`` is ``tol``-optimal (exact planners:
:meth:`MacQueenBounds.greedy_within`), and whether the centred values (``T V`` moved to the
middle of the bounds, :meth:`MacQueenBounds.centre_shift`) are within ``tol`` of ``V*`` (soft
planners: :meth:`MacQueenBounds.values_within`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apprenticeship._validation import check_real

#: Default ``tol`` of the exact planners, in units of :func:`value_scale`.
DEFAULT_RELATIVE_TOLERANCE = 1e-6

#: Tolerance of exact policy evaluation (Howard's policy iteration, ``policy_values``), relative.
EVALUATION_RELATIVE_TOLERANCE = 1e-12

#: Default ``tol`` of the soft planners, in units of :func:`soft_value_scale`.
SOFT_DEFAULT_RELATIVE_TOLERANCE = 1e-10


def value_scale(rewards: np.ndarray, gamma: float) -> float:
    """``max|R| / (1 - gamma)``, the largest value any policy can have (1 if ``R = 0``).

    Example:
        >>> import numpy as np
        >>> from apprenticeship.planning.tolerance import value_scale
        >>> value_scale(np.array([1.0, -2.0]), 0.5), value_scale(np.zeros(3), 0.9)
        (4.0, 1.0)
    """
    largest = float(np.abs(rewards).max()) if rewards.size else 0.0
    return _finite_scale(largest / (1.0 - gamma), largest, gamma) if largest > 0 else 1.0


def soft_value_scale(table: np.ndarray, gamma: float) -> float:
    """``(max|r| + log A) / (1 - gamma)`` for an ``(S, A)`` table: the largest soft value.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.planning.tolerance import soft_value_scale
        >>> soft_value_scale(np.zeros((3, 1)), 0.5)  # one action, no reward: 1 by convention
        1.0
    """
    largest = float(np.abs(table).max()) if table.size else 0.0
    scale = (largest + float(np.log(table.shape[1]))) / (1.0 - gamma) or 1.0
    return _finite_scale(scale, largest, gamma)


def _finite_scale(scale: float, largest: float, gamma: float) -> float:
    """``scale``, or a ValueError saying the reward is too large for float64 values."""
    if not np.isfinite(scale):
        raise ValueError(
            f"the reward is too large: max |R| = {largest:.6g} with gamma = {gamma} makes the "
            "values (up to max |R| / (1 - gamma)) overflow float64; rescale the reward (e.g. "
            "divide it by max |R|: the optimal policies do not change)"
        )
    return scale


def default_tolerance(tol: float | None, relative: float, scale: float) -> float:
    """``relative * scale`` when ``tol`` is None, else ``tol`` checked to be a positive number.

    Example:
        >>> from apprenticeship.planning.tolerance import default_tolerance
        >>> default_tolerance(None, 0.25, 4.0), default_tolerance(0.5, 0.25, 4.0)
        (1.0, 0.5)
    """
    if tol is None:
        return relative * scale
    return check_real(tol, "tol", minimum=0, strict=True)


@dataclass(frozen=True)
class MacQueenBounds:
    """The MacQueen bounds of one backup ``T V`` of ``V`` (see the module docstring).

    Attributes:
        low: ``min_s (T V - V)(s)``.
        high: ``max_s (T V - V)(s)``.
        gamma: the discount, in ``[0, 1)``.

    Example:
        >>> import numpy as np
        >>> from apprenticeship.planning.tolerance import MacQueenBounds
        >>> bounds = MacQueenBounds.of(np.array([1.0, 1.5]), gamma=0.5)
        >>> bounds.greedy_loss_bound, bounds.value_error_bound, bounds.centre_shift
        (0.5, 0.25, 1.25)
    """

    low: float
    high: float
    gamma: float

    def __post_init__(self) -> None:
        if not self.low <= self.high:
            raise ValueError(f"low must be at most high, got {self.low} > {self.high}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must lie in [0, 1), got {self.gamma}")

    @classmethod
    def of(cls, change: np.ndarray, gamma: float) -> MacQueenBounds:
        """The bounds of a Bellman change ``T V - V``, shape ``(S,)``."""
        return cls(float(change.min()), float(change.max()), gamma)

    @property
    def factor(self) -> float:
        """``gamma / (1 - gamma)``."""
        return self.gamma / (1.0 - self.gamma)

    @property
    def greedy_loss_bound(self) -> float:
        """``gamma / (1 - gamma) * sp(T V - V)``: bounds ``V* - V^greedy`` in every state."""
        return self.factor * (self.high - self.low)

    @property
    def value_error_bound(self) -> float:
        """Half :attr:`greedy_loss_bound`: bounds ``|V_c - V*|`` for the centred ``V_c``."""
        return self.factor * (self.high - self.low) / 2.0

    @property
    def centre_shift(self) -> float:
        """The constant that moves ``T V`` to the middle of the bounds."""
        return self.factor * (self.high + self.low) / 2.0

    def greedy_within(self, tol: float) -> bool:
        """Whether the greedy policy of ``T V`` is ``tol``-optimal: ``sp <= tol (1 - g) / g``."""
        threshold = tol * (1.0 - self.gamma) / self.gamma if self.gamma > 0 else np.inf
        return self.high - self.low <= threshold

    def values_within(self, tol: float) -> bool:
        """Whether the centred values are within ``tol`` of ``V*``."""
        return self.value_error_bound <= tol
