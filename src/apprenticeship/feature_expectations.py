"""Discounted feature expectations ``mu(pi) = E[sum_t gamma^t phi(s_t) | pi, s_0 ~ D]``.

With state-action features (:attr:`TabularMDP.state_action_features`) the same definitions hold
with ``phi(s_t, a_t)`` in place of ``phi(s_t)``.

Three estimators that share one convention, so that ``mu_E`` and ``mu(pi)`` are comparable:

* :func:`feature_expectations`: exact, ``mu = Phi^T d`` with the discounted occupancy measure
  ``d = (I - gamma P_pi^T)^-1 D`` from a sparse solve (:func:`occupancy_measure`). Infinite
  horizon; ``sum(d) = 1 / (1 - gamma)``. With state-action features,
  ``mu = sum_{s,a} d(s) pi(a|s) phi(s, a)`` from the state-action occupancy
  (:func:`state_action_occupancy`).
* :func:`monte_carlo_feature_expectations`: the mean over sampled rollouts, with its standard error.
* :func:`empirical_feature_expectations`: Abbeel & Ng's ``(1/m) sum_i sum_t gamma^t phi(s_t^(i))``
  over given demonstrations.

**Truncation.** A trajectory of ``T`` steps records ``T + 1`` observations and contributes
``sum_{t=0}^{T} gamma^t phi(o_t)``. If it was truncated, the missing tail is at most
``gamma^(T+1) / (1 - gamma)`` per feature (features lie in ``[0, 1]``): see
:func:`truncation_error_bound`. :func:`truncation_horizon` gives the ``T`` that makes that tail
at most ``eps``. After a *terminated* trajectory nothing more accrues (features count as zero),
the Gymnasium meaning of a terminal state.

**State-action pairs.** With state-action features a trajectory of ``T`` steps contributes its
``T`` pairs, ``sum_{t=0}^{T-1} gamma^t phi(s_t, a_t)``, from the demonstrations' own actions
(``a_t`` is taken in ``o_t``). Its final observation ``o_T`` has no action and adds nothing, so a
truncated trajectory misses at most ``gamma^T / (1 - gamma)`` per feature
(``truncation_error_bound(gamma, T - 1)`` for ``T >= 1``), one step more than with state
features; a terminated one misses nothing, as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._linear import SolveMethod, solve_discounted
from apprenticeship._validation import as_real_array, check_gamma, check_positive_int
from apprenticeship.data.demonstrations import Demonstrations, rollout
from apprenticeship.tabular.mdp import RewardLike, TabularMDP
from apprenticeship.tabular.policies import MixturePolicy, Policy
from apprenticeship.type_aliases import FeatureFunction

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

    Solves ``(I - gamma P_pi^T) d = D`` (SuperLU up to ``DIRECT_SOLVER_MAX_STATES`` states,
    above PARDISO with the ``fast`` extra, else the fixed point with a rigorous l1 error bound
    ``tol``, raising ``SolverConvergenceError`` if round-off keeps it from ``tol``: see
    ``docs/performance.md``). Mixtures give ``sum_i lambda_i d_i``.
    """
    if isinstance(policy, MixturePolicy):
        return policy.expectation(lambda pi: occupancy_measure(mdp, pi, tol=tol, method=method))
    matrix = mdp.policy_transition_matrix(policy)
    solve = solve_discounted(matrix, mdp.initial, mdp.gamma, transpose=True, tol=tol, method=method)
    return solve.x


def state_action_occupancy(
    mdp: TabularMDP,
    policy: Policy,
    *,
    tol: float = DEFAULT_TOLERANCE,
    method: SolveMethod = "auto",
) -> np.ndarray:
    """The discounted state-action occupancy ``x(s, a) = d(s) pi(a | s)``, shape ``(S, A)``.

    ``x(s, a) = sum_t gamma^t Pr(s_t = s, a_t = a)``, the variable of the dual linear program
    of the MDP: ``sum_{s,a} x(s, a) R(s, a)`` is the expected return and
    ``sum_{s,a} x(s, a) phi(s, a)`` the feature expectations. Its l1 error is at most ``tol``
    (that of :func:`occupancy_measure`). Mixtures give ``sum_i lambda_i d_i(s) pi_i(a | s)``.

    Args:
        mdp: the model.
        policy: a :class:`TabularPolicy` or :class:`MixturePolicy`.
        tol: bound on the l1 error when the iterative solver is used.
        method: the linear solver, ``"auto"``, ``"direct"``, ``"iterative"`` or ``"pardiso"``.

    Returns:
        ``x``, shape ``(S, A)``; its rows sum to :func:`occupancy_measure`.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        >>> x = ap.state_action_occupancy(mdp, policy)
        >>> x.shape, round(float(x.sum()), 10)
        ((64, 4), 10.0)
    """
    if isinstance(policy, MixturePolicy):
        return policy.expectation(
            lambda pi: state_action_occupancy(mdp, pi, tol=tol, method=method)
        )
    occupancy = occupancy_measure(mdp, policy, tol=tol, method=method)
    return occupancy[:, None] * policy.probabilities


def feature_expectations(
    mdp: TabularMDP,
    policy: Policy,
    *,
    tol: float = DEFAULT_TOLERANCE,
    method: SolveMethod = "auto",
) -> np.ndarray:
    """Exact discounted feature expectations ``mu(pi) = Phi^T d``, shape ``(k,)``.

    With state-action features, ``mu(pi) = sum_{s,a} d(s) pi(a | s) phi(s, a)``. Each component
    is within ``tol`` of the exact value. For a :class:`MixturePolicy` the result is
    ``sum_i lambda_i mu(pi_i)``.

    Args:
        mdp: the model (its features define ``mu``).
        policy: a :class:`TabularPolicy` or :class:`MixturePolicy`.
        tol: bound on each component's error when the iterative solver is used.
        method: the linear solver, ``"auto"``, ``"direct"``, ``"iterative"`` or ``"pardiso"``.

    Returns:
        ``mu(pi)``, shape ``(k,)``.

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        >>> mu = ap.feature_expectations(mdp, policy)
        >>> round(float(mu.sum()), 10)  # indicator features: sum(mu) = 1 / (1 - gamma)
        10.0
    """
    occupancy = (state_action_occupancy if mdp.state_action_features else occupancy_measure)(
        mdp, policy, tol=tol, method=method
    )
    return mdp.expected_features(occupancy)


def expected_return(
    mdp: TabularMDP,
    policy: Policy,
    reward: RewardLike,
    *,
    tol: float = DEFAULT_TOLERANCE,
) -> float:
    """``J(pi) = E[sum_t gamma^t R(s_t, a_t)]`` (``= w . mu(pi)`` for ``R = Phi w``).

    ``J = d . R`` for a reward of the state only, else ``sum_{s,a} x(s, a) R(s, a)`` with the
    state-action occupancy ``x`` (:func:`state_action_occupancy`).

    Args:
        mdp: the model.
        policy: a :class:`TabularPolicy` or :class:`MixturePolicy`.
        reward: any form :meth:`TabularMDP.reward_table` accepts.
        tol: bound on the l1 error of the occupancy when the iterative solver is used.

    Returns:
        ``J(pi)``.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> mdp = ap.TabularMDP(np.full((2, 2, 2), 0.5), np.eye(2), [1.0, 0.0], 0.5)
        >>> policy = ap.TabularPolicy.uniform(2, 2)
        >>> ap.expected_return(mdp, policy, np.array([[0.0, 1.0], [0.0, 1.0]]))
        1.0
    """
    rewards = mdp.resolve_reward(reward)
    if rewards.ndim == 1:
        return float(occupancy_measure(mdp, policy, tol=tol) @ rewards)
    return float(np.sum(state_action_occupancy(mdp, policy, tol=tol) * rewards))


@dataclass(frozen=True)
class MonteCarloEstimate:
    """A sampled estimate of ``mu``: mean, standard error per feature, and its truncation bias.

    ``truncation_bound`` bounds the bias from cutting episodes at ``horizon`` steps, per feature.
    ``episode_sums``, where kept, holds the per-episode discounted sums the estimate averages
    (shape ``(n_episodes, k)``), so that batches can be pooled and the standard error of any
    linear function of ``mu`` (such as the return ``w . mu``) computed exactly.
    """

    mean: np.ndarray
    standard_error: np.ndarray
    n_episodes: int
    horizon: int
    truncation_bound: float
    episode_sums: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_episode_sums(
        cls, sums: npt.ArrayLike, horizon: int, truncation_bound: float
    ) -> MonteCarloEstimate:
        """The mean of per-episode discounted sums ``(n, k)`` and its standard error.

        The standard error is the sample standard deviation (``ddof=1``) over ``sqrt(n)`` (0
        for a single episode).

        Example:
            >>> est = MonteCarloEstimate.from_episode_sums([[0.0], [2.0]], 10, 0.0)
            >>> float(est.mean[0]), float(est.standard_error[0])
            (1.0, 1.0)
        """
        episodes = np.array(sums, dtype=np.float64)
        if episodes.ndim != 2 or episodes.shape[0] < 1:
            raise ValueError(f"episode sums must have shape (n >= 1, k), got {episodes.shape}")
        n = episodes.shape[0]
        spread = episodes.std(axis=0, ddof=1) if n > 1 else np.zeros(episodes.shape[1])
        return cls(
            mean=episodes.mean(axis=0),
            standard_error=spread / math.sqrt(n),
            n_episodes=n,
            horizon=horizon,
            truncation_bound=truncation_bound,
            episode_sums=episodes,
        )

    def return_standard_error(self, weights: npt.ArrayLike) -> float:
        """The standard error of the return ``weights . mu``.

        The sample standard deviation of the per-episode returns ``weights . sums_e`` over
        ``sqrt(n)`` (exact under any correlation between features). Without
        ``episode_sums``, the bound ``sum_j |w_j| se_j``, which holds whatever the
        correlations.
        """
        w = np.asarray(weights, dtype=np.float64)
        if self.episode_sums is None:
            return float(np.abs(w) @ self.standard_error)
        if self.n_episodes < 2:
            return 0.0
        returns = self.episode_sums @ w
        return float(returns.std(ddof=1) / math.sqrt(self.n_episodes))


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
    With state-action features each episode contributes its ``horizon`` (state, action) pairs,
    and the truncation bound is ``gamma^horizon / (1 - gamma)`` (see the module docstring).

    Args:
        mdp: the model (its features define ``mu``).
        policy: a :class:`TabularPolicy` or :class:`MixturePolicy`.
        n_episodes: the number of rollouts.
        horizon: the number of steps (actions) of each rollout.
        rng: the generator the rollouts are drawn with.

    Returns:
        The :class:`MonteCarloEstimate`.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        >>> estimate = ap.monte_carlo_feature_expectations(
        ...     mdp, policy, 100, 200, np.random.default_rng(0))
        >>> bool(np.abs(estimate.mean - ap.feature_expectations(mdp, policy)).max() < 1.0)
        True
    """
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    demonstrations = rollout(mdp, policy, n_episodes, horizon, rng)
    sums = discounted_feature_sums(demonstrations, mdp, mdp.gamma)
    if mdp.state_action_features:
        truncation_bound = mdp.gamma**horizon / (1.0 - mdp.gamma)
    else:
        truncation_bound = truncation_error_bound(mdp.gamma, horizon)
    return MonteCarloEstimate.from_episode_sums(sums, horizon, truncation_bound)


def empirical_feature_expectations(
    demonstrations: Demonstrations,
    features: npt.ArrayLike | sp.spmatrix | sp.sparray | FeatureFunction | TabularMDP,
    gamma: float,
) -> np.ndarray:
    """Abbeel & Ng's ``mu_E = (1/m) sum_i sum_{t=0}^{T_i} gamma^t phi(o_t^(i))``, shape ``(k,)``.

    With state-action features it is ``(1/m) sum_i sum_{t=0}^{T_i - 1} gamma^t phi(s_t, a_t)``
    over the demonstrated (state, action) pairs (see the module docstring).

    Args:
        demonstrations: ``m`` trajectories of any lengths.
        features: for state-index observations, a :class:`TabularMDP` (whose features are used,
            state or state-action ones as the model says: the way to pass state-action features
            held as an ``(S * A, k)`` matrix), ``Phi`` as an ``(S, k)`` array or sparse matrix
            of state features, or a dense ``(S, A, k)`` array of state-action features; for
            other observations, a callable mapping an ``(n, ...)`` batch to ``(n, k)``
            features. A bare 2-D matrix always means state features.
        gamma: the discount, which must be the one the learner is evaluated with.

    Returns:
        ``mu_E``, shape ``(k,)``.

    Raises:
        ValueError: observations are not state indices of the features, or (with state-action
            features) the actions are not integer action indices.

    See the module docstring for how truncated and terminated trajectories are counted.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> demos = ap.Demonstrations.from_trajectories(
        ...     [ap.Trajectory(observations=[0, 1, 1], actions=[0, 0])])
        >>> ap.empirical_feature_expectations(demos, np.eye(2), gamma=0.5)
        array([1.  , 0.75])
        >>> by_action = np.eye(2)[None].repeat(2, axis=0)  # (S, A, k): phi(s, a) = e_a
        >>> ap.empirical_feature_expectations(demos, by_action, gamma=0.5)
        array([1.5, 0. ])
    """
    _, rows, discounts, matrix = _discounted_rows(demonstrations, features, gamma)
    # The mean needs only the total discount weight per row of `matrix`: one bincount.
    weights = np.bincount(rows, weights=discounts, minlength=matrix.shape[0])
    mean = (weights / len(demonstrations)) @ matrix
    return np.asarray(mean).ravel()


def discounted_feature_sums(
    demonstrations: Demonstrations,
    features: npt.ArrayLike | sp.spmatrix | sp.sparray | FeatureFunction | TabularMDP,
    gamma: float,
) -> np.ndarray:
    """Per-trajectory discounted feature sums ``sum_t gamma^t phi(o_t)``, shape ``(m, k)``.

    With state-action features, ``sum_{t < T} gamma^t phi(s_t, a_t)`` over each trajectory's
    (state, action) pairs. Vectorised: one sparse ``(m, rows)`` matrix of discount weights times
    ``Phi`` for tabular observations, or one call of the feature map on all observations
    otherwise.

    Args:
        demonstrations: ``m`` trajectories of any lengths.
        features: as for :func:`empirical_feature_expectations`.
        gamma: the discount.

    Returns:
        The sums, one row per trajectory, shape ``(m, k)``.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> demos = ap.Demonstrations.from_trajectories(
        ...     [ap.Trajectory([0, 1], [1]), ap.Trajectory([1, 0, 0], [0, 1])])
        >>> ap.discounted_feature_sums(demos, np.eye(2), gamma=0.5)
        array([[1.  , 0.5 ],
               [0.75, 1.  ]])
    """
    trajectory, rows, discounts, matrix = _discounted_rows(demonstrations, features, gamma)
    weights = sp.csr_matrix(
        (discounts, (trajectory, rows)), shape=(len(demonstrations), matrix.shape[0])
    )
    sums = weights @ matrix
    return np.asarray(sums.toarray() if sp.issparse(sums) else sums)


def _discounted_rows(
    demonstrations: Demonstrations,
    features: npt.ArrayLike | sp.spmatrix | sp.sparray | FeatureFunction | TabularMDP,
    gamma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
    """Per counted item: its trajectory, its row of ``matrix`` and its discount ``gamma^t``.

    The items are the observations, and ``matrix`` is ``Phi`` (rows are states) for state
    features or the feature map applied to all observations (rows are observations). With
    state-action features the items are the (state, action) pairs and ``matrix`` is the
    ``(S * A, k)`` ``Phi`` (row ``s * A + a``).
    """
    gamma = check_gamma(gamma)
    if not isinstance(demonstrations, Demonstrations):
        raise TypeError(
            f"demonstrations must be an ap.Demonstrations dataset, got {type(demonstrations)}; "
            "build one with ap.Demonstrations.from_trajectories([...])"
        )
    n_actions: int | None = None  # set for state-action features
    if isinstance(features, TabularMDP):
        if features.state_action_features:
            n_actions = features.n_actions
        features = features.features
    trajectory, time = demonstrations.observation_trajectory_index()
    observations = demonstrations.observations
    if callable(features) and not sp.issparse(features):
        mapped = as_real_array(features(observations), "the feature map's output")
        if mapped.ndim != 2 or mapped.shape[0] != observations.shape[0]:
            raise ValueError(
                f"the feature map must return shape (n, k) for n = {observations.shape[0]} "
                f"observations, got {mapped.shape}"
            )
        return trajectory, np.arange(observations.shape[0]), _discounts(time, gamma), mapped
    matrix: Any = features if sp.issparse(features) else as_real_array(features, "features")
    if matrix.ndim == 3:
        n_actions = matrix.shape[1]
        matrix = matrix.reshape(matrix.shape[0] * matrix.shape[1], matrix.shape[2])
    if matrix.ndim != 2:
        raise ValueError(
            f"features must be an (S, k) matrix or an (S, A, k) array, got shape {matrix.shape}"
        )
    n_states = matrix.shape[0] if n_actions is None else matrix.shape[0] // n_actions
    # State-action features need the actions too.
    states, actions = demonstrations.tabular_indices(n_states, n_actions)
    if actions is None or n_actions is None:
        return trajectory, states, _discounts(time, gamma), matrix
    # State-action features: one item per action, taken in every observation but the last.
    acting = time != demonstrations.lengths[trajectory]
    rows = states[acting] * n_actions + actions
    return trajectory[acting], rows, _discounts(time[acting], gamma), matrix


def _discounts(time: np.ndarray, gamma: float) -> np.ndarray:
    """``gamma^t`` for an array of time steps (one power table, then a gather)."""
    powers = gamma ** np.arange(int(time.max()) + 1 if time.size else 1)
    return powers[time]


def truncation_error_bound(gamma: float, horizon: int) -> float:
    """Largest possible missing tail ``sum_{t > horizon} gamma^t = gamma^(horizon+1) / (1-gamma)``.

    It bounds, per feature (features lie in ``[0, 1]``), the error of a discounted sum over
    ``horizon`` steps (``horizon + 1`` observations) against the infinite-horizon one.
    """
    gamma = check_gamma(gamma)
    horizon = check_positive_int(horizon, "horizon", minimum=0)
    if gamma == 0.0:
        return 0.0
    # In logarithms: gamma ** (horizon + 1) overflows converting a huge int horizon.
    return math.exp(max((min(horizon, 2**53) + 1) * math.log(gamma), -1e4)) / (1.0 - gamma)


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
