"""The outer loop's stopping rules that look at the margin's noise and progress.

A margin measured from Monte Carlo estimates has a standard error
(:func:`margin_standard_error`); ``stop_within_noise`` stops once the margin's interval reaches
``eps`` (:func:`margin_within_noise`), and ``stop_not_improving`` once ``k`` iterations stopped
lowering it (:func:`margin_not_improving`, with :func:`warn_not_improving`'s one line). They see
vectors and numbers only, like the rest of the outer loop.
"""

from __future__ import annotations

import math

import numpy as np

from apprenticeship._validation import stable_norm
from apprenticeship.errors import NotImprovingWarning

__all__ = [
    "MIN_MARGIN_IMPROVEMENT",
    "NOT_IMPROVING",
    "WITHIN_NOISE",
    "margin_not_improving",
    "margin_standard_error",
    "margin_within_noise",
    "warn_not_improving",
]

#: The stop reason of a margin within ``z`` standard errors of ``eps`` (``stop_within_noise``).
WITHIN_NOISE = "within noise"

#: The stop reason of a margin that stopped falling (``stop_not_improving``).
NOT_IMPROVING = "not improving"
#: The fraction of the best margin so far that ``stop_not_improving`` iterations must take off.
MIN_MARGIN_IMPROVEMENT = 0.01


def margin_not_improving(margins: list[float], k: int) -> bool:
    """Whether the last ``k`` of ``margins`` failed to improve on the best one before them.

    Improving means lowering it by :data:`MIN_MARGIN_IMPROVEMENT` of it: the rule of
    ``stop_not_improving``.

        >>> margin_not_improving([1.0, 0.999, 0.998, 0.997], 3)
        True
        >>> margin_not_improving([1.0, 0.999, 0.998, 0.98], 3), margin_not_improving([1.0, 1.0], 3)
        (False, False)
    """
    if len(margins) <= k:
        return False
    before, recent = min(margins[:-k]), min(margins[-k:])
    return before - recent < MIN_MARGIN_IMPROVEMENT * before


def warn_not_improving(what: str) -> None:
    """One :class:`~apprenticeship.errors.NotImprovingWarning` line: ``what`` and the fixes."""
    import warnings

    warnings.warn(
        f"{what}: the run is not learning. Likely fixes: features that tell the expert apart "
        "(rbf or tile with more centres, or a named feature set), a larger inner-loop budget "
        "(timesteps), or a cloned pi_0 (pretrain epochs)",
        NotImprovingWarning,
        stacklevel=2,
    )


def margin_within_noise(margin: float, standard_error: float | None, eps: float, z: float) -> bool:
    """Whether ``t - z se(t) <= eps``: the margin's confidence interval reaches ``eps``.

    This is the rule of ``stop_within_noise``. A margin without a standard error (exact, or 0)
    never is.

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
    distance = stable_norm(gap)
    if distance <= 0.0 or abs(distance - margin) > 1e-6 * max(1.0, distance):
        return None
    direction = np.abs(gap / distance)
    variance = 0.0 if expert_error is None else float(direction @ expert_error) ** 2
    for weight, error in zip(combination, errors, strict=True):
        if error is not None:
            variance += float(weight) ** 2 * float(direction @ error) ** 2
    return math.sqrt(variance)
