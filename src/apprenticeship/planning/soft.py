"""Soft (maximum-entropy) planning in log space: the inner loop of MaxEnt and MCE IRL.

Two soft Bellman backups act on a reward table ``r(s, a)`` of shape ``(S, A)``:

* **causal** (maximum causal entropy, Ziebart 2010):
  ``Q(s, a) = r(s, a) + gamma sum_s2 P(s2 | s, a) V(s2)``;
* **non-causal** (MaxEnt IRL, Ziebart et al. 2008, optimistic about the dynamics):
  ``Q(s, a) = r(s, a) + gamma log sum_s2 P(s2 | s, a) exp V(s2)``, computed per row of the
  sparse transition matrix after subtracting the row's largest ``V(s2)``.

In both, ``V(s) = logsumexp_a Q(s, a)`` (computed column by column) and the soft-optimal
policy is ``pi(a | s) = exp(Q(s, a) - V(s))``. Nothing large is ever exponentiated, so rewards of
any size give finite values (no overflow at 10,000 states with rewards in the thousands). Under
deterministic dynamics the two backups coincide: ``log exp V(s2) = V(s2)``.

The causal ``V`` is the largest ``E[sum_t gamma^t (r(s_t, a_t) - log pi(a_t | s_t))]`` over
policies (reward plus discounted causal entropy), attained by the soft policy.

**Infinite horizon** (``gamma < 1``). Both backups ``T`` are monotone and satisfy
``T(V + c) = T V + gamma c`` for constants ``c``, so they are ``gamma``-contractions in the sup
norm and the MacQueen bounds hold:
``T V + gamma / (1 - gamma) min(T V - V) <= V* <= T V + gamma / (1 - gamma) max(T V - V)``.
Iteration stops once ``b = gamma / (1 - gamma) * (max(T V - V) - min(T V - V)) / 2`` is at most
``tol``; then ``V_c`` (``T V`` moved to the middle of the bounds) satisfies
``||V_c - V*||_inf <= b``, and the result holds ``Q = r + gamma B(V_c)`` (``B`` the backup's
expectation) and ``V = logsumexp_a Q``, both within ``error_bound = gamma b <= tol`` of ``Q*`` and
``V*`` in the sup norm (so ``|log pi - log pi*| <= 2 error_bound``). The default ``tol`` is
``1e-10 (max|r| + log A) / (1 - gamma)``, relative to the largest soft value.

Two solvers share that stopping rule: :func:`soft_value_iteration` (``V <- T V``, linear
convergence at rate ``gamma``) and :func:`soft_policy_iteration`, Newton's method on
``V = T V``: ``V <- V + (I - gamma J)^-1 (T V - V)``, where ``J`` is the row-stochastic
Jacobian of the backup's expectation (``P_pi`` for the causal backup, which makes the step
exactly soft policy iteration; for the non-causal one, the policy's transitions under the
tilted dynamics ``P(s2 | s, a) exp V(s2) / sum P exp V``). Because ``T`` is convex and
monotone, every iterate after the first lies below ``V*`` and is at least as good as a value
iteration step from it, and convergence is quadratic near ``V*``. One sparse LU solve per step
makes it far faster than value iteration at ``gamma = 0.99``. Near ``V*`` the Jacobian hardly
changes, so steps may reuse the last factor (chord steps; :class:`SoftPolicyIterationSolver`).

**Finite horizon** ``H``: time-indexed ``Q_t = r + gamma B(V_{t+1})``, ``V_t = logsumexp_a Q_t``
for ``t = H - 1, ..., 0`` from ``V_H = 0``, and ``pi_t = exp(Q_t - V_t)``: exact in ``H``
backups. Memory is ``O(H S A)``.

**Rewards** are state rewards ``(S,)``, feature weights ``(k,)`` (``r = Phi w``) or state-action
rewards ``(S, A)`` (:meth:`TabularMDP.resolve_reward`); a reward of the state only is added to
each action's column without building an ``(S, A)`` table.

**Stopping and tolerance** come from :mod:`apprenticeship.planning.tolerance`, shared with the
exact planners.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from apprenticeship._linear import solve_discounted
from apprenticeship._validation import check_entries, check_positive_int
from apprenticeship.planning.soft_backups import (
    compact_rewards,
    finite_horizon_occupancy,
    logsumexp_rows,
    soft_backup,
    soft_scale,
    starting_values,
)
from apprenticeship.planning.soft_newton import (
    CHORD_CONTRACTION,
    OCCUPANCY_REFINEMENT_PASSES,
    OCCUPANCY_TOLERANCE,
    REFACTORISATION_COST_IN_SOLVES,
    STEPS_AFTER_REFACTORISATION,
    SoftPolicyIterationSolver,
    solve_infinite_horizon,
)
from apprenticeship.planning.soft_result import (
    SoftMethod,
    SoftPlanningResult,
    check_causal,
    check_result,
    result_policy_transitions,
)
from apprenticeship.planning.tolerance import (
    SOFT_DEFAULT_RELATIVE_TOLERANCE,
    default_tolerance,
)
from apprenticeship.tabular.mdp import RewardLike, TabularMDP

__all__ = [
    "CHORD_CONTRACTION",
    "DEFAULT_RELATIVE_TOLERANCE",
    "OCCUPANCY_REFINEMENT_PASSES",
    "OCCUPANCY_TOLERANCE",
    "REFACTORISATION_COST_IN_SOLVES",
    "STEPS_AFTER_REFACTORISATION",
    "SoftMethod",
    "SoftPlanningResult",
    "SoftPolicyIterationSolver",
    "checked_horizon",
    "soft_occupancy_measure",
    "soft_policy_iteration",
    "soft_value_iteration",
]

#: Default ``tol`` in units of ``(max|r| + log A) / (1 - gamma)``, the largest soft value
#: (:data:`apprenticeship.planning.tolerance.SOFT_DEFAULT_RELATIVE_TOLERANCE`).
DEFAULT_RELATIVE_TOLERANCE = SOFT_DEFAULT_RELATIVE_TOLERANCE


def checked_horizon(mdp: TabularMDP, horizon: int | None) -> int | None:
    """``H`` checked (a positive int whose ``(H + 1) S A`` soft values fit), or ``None``."""
    if horizon is not None:
        horizon = check_positive_int(horizon, "horizon")
        check_entries(
            (horizon + 1) * mdp.n_states * mdp.n_actions,
            f"the soft values of {horizon:,} steps",
            "ask for a shorter horizon",
        )
    return horizon


def soft_value_iteration(
    mdp: TabularMDP,
    reward: RewardLike,
    *,
    causal: bool = True,
    horizon: int | None = None,
    tol: float | None = None,
    max_iterations: int = 100_000,
    initial_values: npt.ArrayLike | None = None,
) -> SoftPlanningResult:
    """Soft value iteration (infinite horizon) or backward induction (finite ``horizon``).

    Args:
        mdp: the model.
        reward: state rewards ``(S,)``, feature weights ``(k,)`` or an ``(S, A)`` reward table.
        causal: the causal (MCE) backup if True, else the non-causal MaxEnt 2008 backup.
        horizon: ``H`` for time-indexed policies ``pi_0 .. pi_{H-1}`` with ``V_H = 0``, or
            ``None`` (default) for the discounted infinite horizon.
        tol: infinite horizon: stop once ``V`` and ``Q`` are within ``tol`` of ``V*`` and
            ``Q*`` (sup norm; default relative ``1e-10``, see the module docstring).
        max_iterations: cap on backups; ``converged`` is False if it is reached.
        initial_values: warm start ``V_0`` (infinite horizon; default 0).

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.planning.soft import soft_value_iteration
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> result = soft_value_iteration(mdp, [1.0, 0.0, 0.0, 0.0])
        >>> result.converged, result.policy.probabilities.shape
        (True, (64, 4))
        >>> finite = soft_value_iteration(mdp, [1.0, 0.0, 0.0, 0.0], horizon=5)
        >>> finite.values.shape, len(finite.policies)
        ((6, 64), 5)
    """
    causal = check_causal(causal)
    rewards = compact_rewards(mdp, reward)
    horizon = checked_horizon(mdp, horizon)
    if horizon is not None:
        return _backward_induction(mdp, rewards, horizon, causal)
    tol = default_tolerance(tol, SOFT_DEFAULT_RELATIVE_TOLERANCE, soft_scale(mdp, rewards))
    values = starting_values(mdp, initial_values)
    return solve_infinite_horizon(mdp, rewards, causal, tol, max_iterations, values, None)


def soft_policy_iteration(
    mdp: TabularMDP,
    reward: RewardLike,
    *,
    causal: bool = True,
    tol: float | None = None,
    max_iterations: int = 200,
    initial_values: npt.ArrayLike | None = None,
) -> SoftPlanningResult:
    """Newton's method on the infinite-horizon soft Bellman equation (soft policy iteration).

    Each step solves one sparse linear system ``(I - gamma J) delta = T V - V`` (see the module
    docstring); it typically converges in 5 to 15 steps where value iteration needs thousands
    of backups at ``gamma = 0.99``. Steps near the solution reuse the last LU factor
    (:class:`SoftPolicyIterationSolver`, which also carries it from one reward to the next).
    Arguments are as for :func:`soft_value_iteration`.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.planning.soft import soft_policy_iteration, soft_value_iteration
        >>> mdp = ap.random_mdp(20, 3, 4, seed=0)
        >>> newton = soft_policy_iteration(mdp, [1.0, 0.0, 0.5, 0.0], tol=1e-9)
        >>> slow = soft_value_iteration(mdp, [1.0, 0.0, 0.5, 0.0], tol=1e-9)
        >>> bool(np.abs(newton.values - slow.values).max() < 2e-9), newton.iterations < 20
        (True, True)
    """
    solver = SoftPolicyIterationSolver(mdp, causal=causal)
    return solver.plan(
        reward, tol=tol, max_iterations=max_iterations, initial_values=initial_values
    )


def soft_occupancy_measure(
    mdp: TabularMDP, result: SoftPlanningResult, *, optimistic: bool = False
) -> np.ndarray:
    """The discounted state occupancy of a soft policy, shape ``(S,)``.

    ``d(s) = sum_t gamma^t Pr(s_t = s)`` with ``s_0 ~ D``, over ``t >= 0`` for the infinite
    horizon (a sparse solve, as :func:`apprenticeship.occupancy_measure`) and over
    ``t = 0 .. H - 1`` for horizon ``H`` (a forward pass with ``pi_t`` at step ``t``). So
    ``Phi^T d`` are the policy's discounted feature expectations over the same steps that the
    rewards of :func:`soft_value_iteration` count.

    Args:
        mdp: the model ``result`` was planned in.
        result: a soft planning result.
        optimistic: follow the non-causal model's tilted dynamics
            ``P(s2 | s, a) exp V(s2) / sum_s3 P(s3 | s, a) exp V(s3)`` instead of ``P``: the
            occupancy whose features are the gradient of ``E_D[V(s_0)]`` for a non-causal
            ``result``. (For a causal result the gradient is the plain occupancy.)

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.planning.soft import soft_occupancy_measure, soft_value_iteration
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> result = soft_value_iteration(mdp, [1.0, 0.0, 0.0, 0.0], horizon=3)
        >>> round(float(soft_occupancy_measure(mdp, result).sum()), 10)  # 1 + 0.9 + 0.81
        2.71
    """
    check_result(mdp, result)
    if result.horizon is None:
        matrix = result_policy_transitions(mdp.transitions, result, optimistic)
        tol = OCCUPANCY_TOLERANCE / (1.0 - mdp.gamma)
        return solve_discounted(matrix, mdp.initial, mdp.gamma, transpose=True, tol=tol).x
    return finite_horizon_occupancy(mdp, result.log_probabilities, result.values, optimistic)


def _backward_induction(
    mdp: TabularMDP, rewards: np.ndarray, horizon: int, causal: bool
) -> SoftPlanningResult:
    """Exact finite-horizon soft backups from ``V_H = 0``."""
    n_states, n_actions = mdp.n_states, mdp.n_actions
    values = np.zeros((horizon + 1, n_states))
    q_values = np.empty((horizon, n_states, n_actions))
    for t in range(horizon - 1, -1, -1):
        q_values[t] = soft_backup(mdp.transitions, rewards, values[t + 1], mdp.gamma, causal)
        values[t] = logsumexp_rows(q_values[t])
    return SoftPlanningResult(
        values=values,
        q_values=q_values,
        causal=causal,
        horizon=horizon,
        iterations=horizon,
        converged=True,
        error_bound=0.0,
        method="backward_induction",
    )
