"""What :func:`~apprenticeship.irl.maxent.maxent_irl` fits, checked before the fit starts.

Its options (``gtol`` with its default relative to ``sum_t gamma^t``), the expert's ``mu_E`` (from
demonstrations, over every observation or the first ``H`` of each trajectory, or given), the start
``theta_0``, and the map that keeps ``theta`` in the directions where the dual is bounded (see
:func:`matchable_part`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import (
    as_float_vector,
    check_positive_int,
    check_real,
)
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.errors import MaxEntShiftWarning
from apprenticeship.feature_expectations import empirical_feature_expectations
from apprenticeship.irl.maxent_objective import SoftPlannerName, feature_sum_bound
from apprenticeship.planning.soft import checked_horizon
from apprenticeship.tabular.mdp import TabularMDP

__all__ = [
    "GRADIENT_RELATIVE_TOLERANCE",
    "checked_horizon",
    "checked_options",
    "expert_and_start",
    "matchable_part",
]

#: Default ``gtol`` in units of ``sum_t gamma^t``, the largest possible component of ``mu``.
GRADIENT_RELATIVE_TOLERANCE = 1e-8


def checked_options(
    mdp: TabularMDP,
    causal: bool,
    horizon: int | None,
    l2: float,
    max_iterations: int,
    gtol: float | None,
    planner: SoftPlannerName,
    planning_tol: float | None,
) -> tuple[bool, int | None, float, int, float, float | None]:
    """Validate :func:`~apprenticeship.irl.maxent.maxent_irl`'s options, in their order.

    ``gtol=None`` becomes :data:`GRADIENT_RELATIVE_TOLERANCE` times ``sum_t gamma^t`` (over
    ``t < H`` for ``horizon=H``).
    """
    if not isinstance(mdp, TabularMDP):
        raise TypeError(f"mdp must be an ap.TabularMDP, got {type(mdp).__name__}")
    if not isinstance(causal, bool | np.bool_):
        raise ValueError(f"causal must be True or False, got {causal!r}")
    horizon = checked_horizon(mdp, horizon)
    if horizon is not None and mdp.state_action_features:
        raise ValueError(
            "finite-horizon MaxEnt IRL supports state features only; use horizon=None "
            "(discounted) with state-action features"
        )
    l2 = check_real(l2, "l2", minimum=0)
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    gtol = (
        GRADIENT_RELATIVE_TOLERANCE * feature_sum_bound(mdp.gamma, horizon)
        if gtol is None
        else check_real(gtol, "gtol", minimum=0, strict=True)
    )
    if planner not in ("auto", "policy_iteration", "value_iteration"):
        raise ValueError(
            f"planner must be 'auto', 'policy_iteration' or 'value_iteration', got {planner!r}"
        )
    if planning_tol is not None:
        planning_tol = check_real(planning_tol, "planning_tol", minimum=0, strict=True)
    return bool(causal), horizon, l2, max_iterations, gtol, planning_tol


def expert_and_start(
    mdp: TabularMDP,
    expert: Demonstrations | npt.ArrayLike,
    horizon: int | None,
    initial_weights: npt.ArrayLike | None,
) -> tuple[Demonstrations | None, np.ndarray, np.ndarray]:
    """The demonstrations (if given), ``mu_E`` over the model's steps, and ``theta_0``."""
    demonstrations: Demonstrations | None = None
    if isinstance(expert, Demonstrations):
        demonstrations = expert
        _check_demonstrations(mdp, demonstrations, horizon)
        mu_expert = _expert_feature_expectations(mdp, demonstrations, horizon)
    else:
        mu_expert = as_float_vector(expert, "expert feature expectations mu_E", mdp.n_features)
    _check_reachable_range(mdp, mu_expert, horizon)
    if initial_weights is None:
        theta0 = np.zeros(mdp.n_features)
    else:
        theta0 = as_float_vector(initial_weights, "initial_weights", mdp.n_features)
    return demonstrations, mu_expert, theta0


def _check_demonstrations(
    mdp: TabularMDP, demonstrations: Demonstrations, horizon: int | None
) -> None:
    demonstrations.tabular_indices(mdp.n_states, mdp.n_actions)
    if horizon is not None and int(demonstrations.lengths.min()) < horizon:
        shortest = int(demonstrations.lengths.min())
        raise ValueError(
            f"horizon={horizon} needs demonstrations of at least {horizon} steps, but the "
            f"shortest has {shortest}; pass horizon <= {shortest} or drop the short ones"
        )


def _expert_feature_expectations(
    mdp: TabularMDP, demonstrations: Demonstrations, horizon: int | None
) -> np.ndarray:
    """``mu_E`` over every observation, or over the first ``H`` of each trajectory."""
    if horizon is None:
        return empirical_feature_expectations(demonstrations, mdp, mdp.gamma)
    count = len(demonstrations)
    starts = demonstrations.offsets[:-1]
    observation_index = (starts + np.arange(count))[:, None] + np.arange(horizon)
    action_index = starts[:, None] + np.arange(horizon - 1)
    truncated = Demonstrations(
        observations=demonstrations.observations[observation_index.ravel()],
        actions=demonstrations.actions[action_index.ravel()],
        offsets=np.arange(count + 1, dtype=np.int64) * (horizon - 1),
        terminated=np.zeros(count, dtype=bool),
        truncated=np.ones(count, dtype=bool),
    )
    return empirical_feature_expectations(truncated, mdp, mdp.gamma)


def matchable_part(
    mdp: TabularMDP, mu_expert: np.ndarray, horizon: int | None, l2: float, gtol: float
) -> Callable[[np.ndarray], np.ndarray]:
    """The map that keeps ``theta`` (and the gradient) where the dual is bounded.

    Built after refusing a ``mu_E`` that no reward could fit.

    * Features that are zero in every state are refused (every policy has ``mu = 0``), and so
      is a positive ``mu_E`` on a feature that is zero everywhere (no policy matches it and
      ``theta_j`` would grow without bound).
    * Features whose sum is the same constant ``c`` in every row (one-hot features such as the
      gridworld's macrocells) give every policy ``sum_j mu_j = c sum_t gamma^t``. Truncated
      demonstrations sum to less; without ``l2`` the dual then grows without bound along
      ``theta = s 1``, a constant reward that changes no policy, and ``theta`` would run off
      until the soft values overflow. There ``theta`` is kept orthogonal to ``1``, which fits
      ``mu_E`` up to a constant shift of every feature (a warning says so).
    """
    features = mdp.features
    if sp.issparse(features):
        magnitude = np.asarray(abs(features).max(axis=0).todense()).ravel()
    else:
        magnitude = np.abs(features).max(axis=0)
    if not magnitude.any():
        raise ValueError(
            "every feature is zero in every state, so every policy has mu = 0 and no reward "
            "theta . phi tells any two policies apart: there is nothing to fit; give the MDP "
            "features that vary between states"
        )
    total = feature_sum_bound(mdp.gamma, horizon)
    unreachable = (magnitude == 0.0) & (np.abs(mu_expert) > 1e-9 * total)
    if unreachable.any():
        index = int(np.argmax(unreachable))
        raise ValueError(
            f"feature {index} is zero in every state, so every policy has mu_{index} = 0, but "
            f"mu_E[{index}] = {mu_expert[index]:.6g}: no policy matches it and theta_{index} "
            "would grow without bound; drop the feature or compute mu_E with the same features"
        )
    row_sums = np.asarray(features.sum(axis=1)).ravel()
    constant = float(row_sums[0])
    reachable = constant * total
    gap = float(mu_expert.sum()) - reachable
    if (
        l2 > 0.0
        or constant <= 0.0
        or np.abs(row_sums - constant).max() > 1e-12 * constant
        or abs(gap) <= max(mu_expert.shape[0] * gtol, 1e-9 * reachable)
    ):
        return lambda vector: vector
    steps = "t >= 0" if horizon is None else f"t < {horizon}"
    warnings.warn(
        MaxEntShiftWarning(
            f"every state's features sum to {constant:.6g}, so every policy's mu sums to "
            f"{reachable:.6g} (over {steps} with gamma={mdp.gamma}), but mu_E sums to "
            f"{float(mu_expert.sum()):.6g} (truncated demonstrations?): maxent_irl matches mu_E "
            f"up to a shift of {-gap / mu_expert.shape[0]:.3g} in every feature, with theta "
            "orthogonal to (1, ..., 1); record longer demonstrations, pass horizon=H to match "
            "the first H steps, or l2 > 0"
        ),
        stacklevel=3,
    )
    unit = np.full(mu_expert.shape[0], 1.0 / np.sqrt(mu_expert.shape[0]))
    return lambda vector: vector - float(vector @ unit) * unit


def _check_reachable_range(mdp: TabularMDP, mu_expert: np.ndarray, horizon: int | None) -> None:
    """Features lie in ``[0, 1]``, so every ``mu`` component lies in ``[0, sum_t gamma^t]``."""
    gamma = mdp.gamma
    total = feature_sum_bound(gamma, horizon)
    slack = 1e-9 * total
    if mu_expert.min() < -slack or mu_expert.max() > total + slack:
        steps = "t >= 0" if horizon is None else f"t < {horizon}"
        raise ValueError(
            f"mu_E has components in [{mu_expert.min():.6g}, {mu_expert.max():.6g}], outside "
            f"[0, {total:.6g}], the range of discounted feature sums over {steps} with "
            f"gamma={gamma}; compute mu_E with the MDP's gamma over the same horizon"
        )
