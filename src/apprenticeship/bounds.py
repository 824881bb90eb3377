"""The theory as a tool: Abbeel & Ng's iteration and sample-complexity bounds.

* Iterations (Theorem 1): both algorithms reach ``t <= eps`` within
  ``O(k / ((1 - gamma)^2 eps^2) * log(k / ((1 - gamma) eps)))`` iterations. The paper states
  the order only; :func:`iteration_bound` evaluates the expression with constant 1.
* Samples (Theorem 2): with probability at least ``1 - delta`` the empirical ``mu_E`` of ``m``
  trajectories is good enough for an ``eps``-close result if
  ``m >= 2k / (eps (1 - gamma))^2 * log(2k / delta)`` (Hoeffding on each ``(1 - gamma) mu_i``
  in ``[0, 1]`` and a union bound over the ``k`` features).
* Horizon: demonstrations truncated at ``H = ceil(log_gamma(eps (1 - gamma)))`` steps miss at
  most ``eps`` per feature (:func:`~apprenticeship.truncation_horizon`).

Here ``eps`` is in the units of ``mu`` itself, as in the theorems (multiply by ``1 - gamma`` for
the scaled axis of the paper's plots).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from apprenticeship._validation import check_gamma, check_positive_int, check_real
from apprenticeship.feature_expectations import truncation_horizon


def iteration_bound(n_features: int, gamma: float, eps: float) -> float:
    """``k / ((1 - gamma)^2 eps^2) * log(k / ((1 - gamma) eps))`` (Theorem 1's order).

    Example:
        >>> import apprenticeship as ap
        >>> round(ap.iteration_bound(64, 0.99, 1.0))
        5608994
    """
    k = _check_features(n_features)
    gamma = check_gamma(gamma)
    eps = check_real(eps, "eps", minimum=0, strict=True)
    scaled = (1.0 - gamma) * eps
    if scaled * scaled == 0.0:
        return math.inf  # (1 - gamma) eps underflows: the bound exceeds float64's range
    # Divided twice, not by scaled**2, which overflows (OverflowError) for eps near 1e308.
    return k / scaled / scaled * max(math.log(k / scaled), 1.0)


def sample_bound(n_features: int, gamma: float, eps: float, delta: float) -> int:
    """Trajectories ``m`` that Theorem 2 asks for: ``ceil(2k / (eps (1-gamma))^2 log(2k / delta))``.

    Example:
        >>> import apprenticeship as ap
        >>> ap.sample_bound(64, 0.99, 1.0, 0.05)
        10045137
    """
    k = _check_features(n_features)
    gamma = check_gamma(gamma)
    eps = check_real(eps, "eps", minimum=0, strict=True)
    delta = _check_delta(delta)
    scaled = eps * (1.0 - gamma)
    count = 2 * k / scaled / scaled * math.log(2 * k / delta) if scaled > 0 else math.inf
    if not math.isfinite(count):
        raise ValueError(
            f"eps = {eps:g} is too small with delta = {delta:g}: the sample count overflows "
            "float64; ask for a larger eps (or delta)"
        )
    return math.ceil(count)


def achieved_accuracy(n_features: int, gamma: float, n_trajectories: int, delta: float) -> float:
    """The ``eps`` that ``m`` trajectories guarantee with probability ``1 - delta``.

    Theorem 2 solved for ``eps``: ``sqrt(2k log(2k / delta) / m) / (1 - gamma)``.
    """
    k = _check_features(n_features)
    gamma = check_gamma(gamma)
    m = check_positive_int(n_trajectories, "n_trajectories")
    delta = _check_delta(delta)
    return math.sqrt(2 * k * math.log(2 * k / delta) / m) / (1.0 - gamma)


@dataclass(frozen=True)
class Bounds:
    """The three numbers for one setting (see the module docstring)."""

    n_features: int
    gamma: float
    eps: float
    delta: float
    iterations: float
    trajectories: int
    horizon: int


def bounds(n_features: int, gamma: float, eps: float, delta: float = 0.05) -> Bounds:
    """Iteration bound, sample bound and truncation horizon for ``(k, gamma, eps, delta)``."""
    return Bounds(
        n_features=n_features,
        gamma=gamma,
        eps=eps,
        delta=delta,
        iterations=iteration_bound(n_features, gamma, eps),
        trajectories=sample_bound(n_features, gamma, eps, delta),
        horizon=truncation_horizon(gamma, eps),
    )


#: The most features the bounds take: counts beyond 2**53 are not exact in float64 (and a
#: Python int of 10**400 would overflow it).
MAX_BOUND_FEATURES = 2**53


def _check_features(n_features: object) -> int:
    """A feature count ``k`` in ``[1, 2**53]``."""
    k = check_positive_int(n_features, "n_features")
    if k > MAX_BOUND_FEATURES:
        raise ValueError(
            f"n_features must be at most 2**53, got a {len(str(k))}-digit number; k counts features"
        )
    return k


def _check_delta(delta: object) -> float:
    """A failure probability in the open interval ``(0, 1)``."""
    valid = isinstance(delta, numbers.Real) and not isinstance(delta, bool)
    if not (valid and 0 < float(delta) < 1):  # type: ignore[arg-type]
        raise ValueError(
            f"delta must lie in (0, 1) (a failure probability, e.g. 0.05), got {delta!r}"
        )
    return float(delta)  # type: ignore[arg-type]
