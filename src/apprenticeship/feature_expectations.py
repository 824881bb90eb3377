"""Discounted feature expectations ``mu(pi) = E[sum_t gamma^t phi(s_t) | pi, s_0 ~ D]``.

Three estimators that share one convention, so that ``mu_E`` and ``mu(pi)`` are comparable:

* :func:`feature_expectations`: exact, ``mu = Phi^T d`` with the discounted occupancy measure
  ``d = (I - gamma P_pi^T)^-1 D`` from a sparse solve (:func:`occupancy_measure`). Infinite
  horizon; ``sum(d) = 1 / (1 - gamma)``.
* :func:`monte_carlo_feature_expectations`: the mean over sampled rollouts, with its standard error.
* :func:`empirical_feature_expectations`: Abbeel & Ng's ``(1/m) sum_i sum_t gamma^t phi(s_t^(i))``
  over given demonstrations.

**Truncation.** A trajectory of ``T`` steps records ``T + 1`` observations and contributes
``sum_{t=0}^{T} gamma^t phi(o_t)``. If it was truncated, the missing tail is at most
``gamma^(T+1) / (1 - gamma)`` per feature (features lie in ``[0, 1]``): see
:func:`truncation_error_bound`. :func:`truncation_horizon` gives the ``T`` that makes that tail
at most ``eps``. After a *terminated* trajectory nothing more accrues (features count as zero),
the Gymnasium meaning of a terminal state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._linear import SolveMethod, solve_discounted
from apprenticeship._validation import check_gamma, check_positive_int
from apprenticeship.demonstrations import Demonstrations, rollout
from apprenticeship.features import FeatureFunction
from apprenticeship.mdp import RewardLike, TabularMDP
from apprenticeship.policies import MixturePolicy, Policy

#: Default bound on the l1 error of the occupancy measure, hence on each component of ``mu``.
DEFAULT_TOLERANCE = 1e-10


def occupancy_measure(
    mdp: TabularMDP,
    policy: Policy,
    *,
    tol: float = DEFAULT_TOLERANCE,
    method: SolveMethod = "auto",
) -> np.ndarray:
    """The discounted state occupancy ``d = sum_t gamma^t Pr(s_t = s)``, shape ``(S,)``.

    Solves ``(I - gamma P_pi^T) d = D`` (SuperLU up to 100,000 states, else the fixed point
    with a rigorous l1 error bound ``tol``). Mixtures give ``sum_i lambda_i d_i``.
    """
    if isinstance(policy, MixturePolicy):
        return np.asarray(
            sum(
                weight * occupancy_measure(mdp, component, tol=tol, method=method)
                for weight, component in zip(policy.weights, policy.policies, strict=True)
                if weight > 0
            )
        )
    matrix = mdp.policy_transition_matrix(policy)
    solve = solve_discounted(matrix, mdp.initial, mdp.gamma, transpose=True, tol=tol, method=method)
    return solve.x


def feature_expectations(
    mdp: TabularMDP,
    policy: Policy,
    *,
    tol: float = DEFAULT_TOLERANCE,
    method: SolveMethod = "auto",
) -> np.ndarray:
    """Exact discounted feature expectations ``mu(pi) = Phi^T d``, shape ``(k,)``.

    Each component is within ``tol`` of the exact value. For a :class:`MixturePolicy` the result
    is ``sum_i lambda_i mu(pi_i)``.

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        >>> mu = ap.feature_expectations(mdp, policy)
        >>> round(float(mu.sum()), 10)  # indicator features: sum(mu) = 1 / (1 - gamma)
        10.0
    """
    occupancy = occupancy_measure(mdp, policy, tol=tol, method=method)
    return np.asarray(mdp.features.T @ occupancy, dtype=np.float64).ravel()


def expected_return(
    mdp: TabularMDP,
    policy: Policy,
    reward: RewardLike,
    *,
    tol: float = DEFAULT_TOLERANCE,
) -> float:
    """``J(pi) = E[sum_t gamma^t R(s_t)] = d . R`` (``= w . mu(pi)`` for ``R = Phi w``)."""
    rewards = mdp.state_rewards(reward)
    return float(occupancy_measure(mdp, policy, tol=tol) @ rewards)


@dataclass(frozen=True)
class MonteCarloEstimate:
    """A sampled estimate of ``mu``: mean, standard error per feature, and its truncation bias.

    ``truncation_bound`` bounds the bias from cutting episodes at ``horizon`` steps, per feature.
    """

    mean: np.ndarray
    standard_error: np.ndarray
    n_episodes: int
    horizon: int
    truncation_bound: float


def monte_carlo_feature_expectations(
    mdp: TabularMDP,
    policy: Policy,
    n_episodes: int,
    horizon: int,
    rng: np.random.Generator,
) -> MonteCarloEstimate:
    """Estimate ``mu(pi)`` from ``n_episodes`` rollouts of ``horizon`` steps.

    The standard error is the sample standard deviation of the per-episode discounted sums over
    ``sqrt(n_episodes)`` (0 when ``n_episodes == 1``). A mixture draws one component per episode.
    """
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    demonstrations = rollout(mdp, policy, n_episodes, horizon, rng)
    sums = discounted_feature_sums(demonstrations, mdp.features, mdp.gamma)
    spread = sums.std(axis=0, ddof=1) if n_episodes > 1 else np.zeros(sums.shape[1])
    return MonteCarloEstimate(
        mean=sums.mean(axis=0),
        standard_error=spread / math.sqrt(n_episodes),
        n_episodes=n_episodes,
        horizon=horizon,
        truncation_bound=truncation_error_bound(mdp.gamma, horizon),
    )


def empirical_feature_expectations(
    demonstrations: Demonstrations,
    features: npt.ArrayLike | sp.spmatrix | sp.sparray | FeatureFunction | TabularMDP,
    gamma: float,
) -> np.ndarray:
    """Abbeel & Ng's ``mu_E = (1/m) sum_i sum_{t=0}^{T_i} gamma^t phi(o_t^(i))``, shape ``(k,)``.

    Args:
        demonstrations: ``m`` trajectories of any lengths.
        features: for state-index observations, ``Phi`` as an ``(S, k)`` array or sparse matrix
            (or a :class:`TabularMDP`, whose features are used); for other observations, a
            callable mapping an ``(n, ...)`` batch to ``(n, k)`` features.
        gamma: the discount, which must be the one the learner is evaluated with.

    See the module docstring for how truncated and terminated trajectories are counted.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> demos = ap.Demonstrations.from_trajectories(
        ...     [ap.Trajectory(observations=[0, 1, 1], actions=[0, 0])])
        >>> ap.empirical_feature_expectations(demos, np.eye(2), gamma=0.5)
        array([1.  , 0.75])
    """
    columns, discounts, matrix = _discounted_columns(demonstrations, features, gamma)
    # The mean needs only the total discount weight per state (or observation): one bincount.
    weights = np.bincount(columns, weights=discounts, minlength=matrix.shape[0])
    mean = (weights / len(demonstrations)) @ matrix
    return np.asarray(mean).ravel()


def discounted_feature_sums(
    demonstrations: Demonstrations,
    features: npt.ArrayLike | sp.spmatrix | sp.sparray | FeatureFunction | TabularMDP,
    gamma: float,
) -> np.ndarray:
    """Per-trajectory discounted feature sums ``sum_t gamma^t phi(o_t)``, shape ``(m, k)``.

    Vectorised: one sparse ``(m, S)`` matrix of discount weights times ``Phi`` for tabular
    observations, or one call of the feature map on all observations otherwise.
    """
    columns, discounts, matrix = _discounted_columns(demonstrations, features, gamma)
    trajectory, _ = demonstrations.observation_trajectory_index()
    weights = sp.csr_matrix(
        (discounts, (trajectory, columns)), shape=(len(demonstrations), matrix.shape[0])
    )
    sums = weights @ matrix
    return np.asarray(sums.toarray() if sp.issparse(sums) else sums)


def _discounted_columns(
    demonstrations: Demonstrations,
    features: npt.ArrayLike | sp.spmatrix | sp.sparray | FeatureFunction | TabularMDP,
    gamma: float,
) -> tuple[np.ndarray, np.ndarray, Any]:
    """For every observation: the row of ``matrix`` holding its features, and ``gamma^t``.

    ``matrix`` is ``Phi`` (rows are states) for state-index observations, or the feature map
    applied to all observations (rows are observations).
    """
    gamma = check_gamma(gamma)
    if not isinstance(demonstrations, Demonstrations):
        raise TypeError(
            f"demonstrations must be an ap.Demonstrations dataset, got {type(demonstrations)}; "
            "build one with ap.Demonstrations.from_trajectories([...])"
        )
    if isinstance(features, TabularMDP):
        features = features.features
    _, time = demonstrations.observation_trajectory_index()
    powers = gamma ** np.arange(int(time.max()) + 1 if time.size else 1)
    discounts = powers[time]
    observations = demonstrations.observations
    if callable(features) and not sp.issparse(features):
        mapped = np.asarray(features(observations), dtype=np.float64)
        if mapped.ndim != 2 or mapped.shape[0] != observations.shape[0]:
            raise ValueError(
                f"the feature map must return shape (n, k) for n = {observations.shape[0]} "
                f"observations, got {mapped.shape}"
            )
        return np.arange(observations.shape[0]), discounts, mapped
    matrix: Any = features if sp.issparse(features) else np.asarray(features, dtype=np.float64)
    if matrix.ndim != 2:
        raise ValueError(f"features must be an (S, k) matrix, got shape {matrix.shape}")
    n_states = matrix.shape[0]
    if observations.ndim != 1 or observations.dtype.kind not in "iu":
        raise ValueError(
            "with a feature matrix, observations must be integer state indices (1-D); for "
            "other observations pass a feature map callable"
        )
    if observations.size and (observations.min() < 0 or observations.max() >= n_states):
        raise ValueError(
            f"observations must be state indices in [0, {n_states}), got "
            f"[{observations.min()}, {observations.max()}]"
        )
    return observations.astype(np.int64), discounts, matrix


def truncation_error_bound(gamma: float, horizon: int) -> float:
    """Largest possible missing tail ``sum_{t > horizon} gamma^t = gamma^(horizon+1) / (1-gamma)``.

    It bounds, per feature (features lie in ``[0, 1]``), the error of a discounted sum over
    ``horizon`` steps (``horizon + 1`` observations) against the infinite-horizon one.
    """
    gamma = check_gamma(gamma)
    horizon = check_positive_int(horizon, "horizon", minimum=0)
    return gamma ** (horizon + 1) / (1.0 - gamma)


def truncation_horizon(gamma: float, eps: float) -> int:
    """The smallest ``H`` with ``gamma^H / (1 - gamma) <= eps``, ``ceil(log_gamma(eps (1-gamma)))``.

    Rollouts or demonstrations of ``H`` steps then miss at most ``gamma * eps <= eps`` per feature
    (Abbeel & Ng: ``gamma = 0.99``, ``eps = 0.01`` gives ``H = 917``).

    Example:
        >>> import apprenticeship as ap
        >>> ap.truncation_horizon(0.99, 0.01)
        917
    """
    gamma = check_gamma(gamma)
    if not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"eps must be a positive number, got {eps}")
    if gamma == 0.0 or eps * (1.0 - gamma) >= 1.0:
        return 0 if eps * (1.0 - gamma) >= 1.0 else 1
    return max(0, math.ceil(math.log(eps * (1.0 - gamma)) / math.log(gamma) - 1e-12))
