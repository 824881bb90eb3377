"""Soft (maximum-entropy) planning in log space: the inner loop of MaxEnt and MCE IRL.

Two soft Bellman backups act on a reward table ``r(s, a)`` of shape ``(S, A)``:

* **causal** (maximum causal entropy, Ziebart 2010):
  ``Q(s, a) = r(s, a) + gamma sum_s2 P(s2 | s, a) V(s2)``;
* **non-causal** (MaxEnt IRL, Ziebart et al. 2008, optimistic about the dynamics):
  ``Q(s, a) = r(s, a) + gamma log sum_s2 P(s2 | s, a) exp V(s2)``, computed per row of the
  sparse transition matrix after subtracting the row's largest ``V(s2)``.

In both, ``V(s) = logsumexp_a Q(s, a)`` (:func:`scipy.special.logsumexp`) and the soft-optimal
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
makes it far faster than value iteration at ``gamma = 0.99``.

**Finite horizon** ``H``: time-indexed ``Q_t = r + gamma B(V_{t+1})``, ``V_t = logsumexp_a Q_t``
for ``t = H - 1, ..., 0`` from ``V_H = 0``, and ``pi_t = exp(Q_t - V_t)``: exact in ``H``
backups. Memory is ``O(H S A)``.

**Reward tables.** Rewards reach the backups as ``(S, A)`` tables
(:meth:`TabularMDP.reward_table`): state rewards ``(S,)``, feature weights ``(k,)``
(``r = Phi w``), or state-action rewards ``(S, A)``.

**Stopping and tolerance** come from :mod:`apprenticeship.planning.tolerance`, shared with the
exact planners.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.special import logsumexp

from apprenticeship._linear import solve_discounted
from apprenticeship._validation import as_float_vector, check_finite, check_positive_int
from apprenticeship.mdp import RewardLike, TabularMDP
from apprenticeship.planning.tolerance import (
    SOFT_DEFAULT_RELATIVE_TOLERANCE,
    MacQueenBounds,
    default_tolerance,
    soft_value_scale,
)
from apprenticeship.policies import TabularPolicy
from apprenticeship.transitions import average_over_actions

#: Default ``tol`` in units of ``(max|r| + log A) / (1 - gamma)``, the largest soft value
#: (:data:`apprenticeship.planning.tolerance.SOFT_DEFAULT_RELATIVE_TOLERANCE`).
DEFAULT_RELATIVE_TOLERANCE = SOFT_DEFAULT_RELATIVE_TOLERANCE

SoftMethod = Literal["value_iteration", "policy_iteration", "backward_induction"]


@dataclass(frozen=True, eq=False, repr=False)
class SoftPlanningResult:
    """What a soft planner returns.

    Attributes:
        values: ``V``, shape ``(S,)`` for the infinite horizon; ``(H + 1, S)`` for horizon
            ``H``, row ``t`` holding ``V_t`` and the last row ``V_H = 0``.
        q_values: ``Q``, shape ``(S, A)``; or ``(H, S, A)`` with ``q_values[t] = Q_t``.
        causal: whether the causal (MCE) or the non-causal (MaxEnt 2008) backup was used.
        horizon: ``H``, or ``None`` for the discounted infinite horizon.
        iterations: backups (value iteration, backward induction) or Newton steps.
        converged: whether the stopping rule was met (always True for a finite horizon).
        error_bound: a bound on ``||V - V*||_inf`` and ``||Q - Q*||_inf`` (0 for a finite
            horizon, exact up to round-off); see the module docstring.
        method: ``"value_iteration"``, ``"policy_iteration"`` or ``"backward_induction"``.
    """

    values: np.ndarray
    q_values: np.ndarray
    causal: bool
    horizon: int | None
    iterations: int
    converged: bool
    error_bound: float
    method: SoftMethod

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=np.float64)
        q_values = np.array(self.q_values, dtype=np.float64)
        if self.horizon is None:
            if values.ndim != 1 or q_values.shape[:1] != values.shape or q_values.ndim != 2:
                raise ValueError(
                    f"an infinite-horizon result needs values (S,) and q_values (S, A), got "
                    f"{values.shape} and {q_values.shape}"
                )
        else:
            horizon = check_positive_int(self.horizon, "horizon")
            if (
                values.ndim != 2
                or q_values.ndim != 3
                or values.shape[0] != horizon + 1
                or q_values.shape[:2] != (horizon, values.shape[1])
            ):
                raise ValueError(
                    f"a horizon-{horizon} result needs values (H + 1, S) and q_values "
                    f"(H, S, A), got {values.shape} and {q_values.shape}"
                )
        check_finite(values, "soft values")
        check_finite(q_values, "soft Q-values")
        if not np.isfinite(self.error_bound) and self.converged:
            raise ValueError("a converged result needs a finite error_bound")
        if self.method not in ("value_iteration", "policy_iteration", "backward_induction"):
            raise ValueError(f"unknown soft planning method {self.method!r}")
        values.setflags(write=False)
        q_values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "q_values", q_values)
        object.__setattr__(self, "causal", bool(self.causal))
        object.__setattr__(self, "converged", bool(self.converged))
        object.__setattr__(self, "error_bound", float(self.error_bound))

    @property
    def log_probabilities(self) -> np.ndarray:
        """``log pi(a | s) = Q - V`` (finite even where ``pi`` underflows to 0).

        Shape ``(S, A)``, or ``(H, S, A)`` for a finite horizon.
        """
        if self.horizon is None:
            return self.q_values - self.values[:, None]
        return self.q_values - self.values[:-1, :, None]

    @cached_property
    def policies(self) -> tuple[TabularPolicy, ...]:
        """The soft-optimal policies: ``(pi,)`` for the infinite horizon, ``(pi_0 .. pi_{H-1})``."""
        log_probabilities = self.log_probabilities
        tables = [log_probabilities] if self.horizon is None else list(log_probabilities)
        return tuple(TabularPolicy(_softmax_rows(table)) for table in tables)

    @property
    def policy(self) -> TabularPolicy:
        """The stationary soft-optimal policy (infinite horizon only; else see ``policies``)."""
        if self.horizon is not None:
            raise ValueError(
                f"a horizon-{self.horizon} soft policy is time-indexed; use result.policies[t] "
                "for step t"
            )
        return self.policies[0]

    def __repr__(self) -> str:
        return (
            f"SoftPlanningResult(method={self.method!r}, causal={self.causal}, "
            f"horizon={self.horizon}, iterations={self.iterations}, "
            f"converged={self.converged}, error_bound={self.error_bound:.3g})"
        )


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
    causal = _check_causal(causal)
    table = mdp.reward_table(reward)
    if horizon is not None:
        return _backward_induction(mdp, table, check_positive_int(horizon, "horizon"), causal)
    return _infinite_horizon(mdp, table, causal, False, tol, max_iterations, initial_values)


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
    of backups at ``gamma = 0.99``. Arguments are as for :func:`soft_value_iteration`.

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
    causal = _check_causal(causal)
    table = mdp.reward_table(reward)
    return _infinite_horizon(mdp, table, causal, True, tol, max_iterations, initial_values)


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
    _check_result(mdp, result)
    n_states = mdp.n_states
    transitions = mdp.transitions
    if result.horizon is None:
        probabilities = np.exp(result.log_probabilities)
        stacked = _tilted_transitions(transitions, result.values) if optimistic else transitions
        matrix = average_over_actions(stacked, probabilities)
        tol = 1e-12 / (1.0 - mdp.gamma)
        return solve_discounted(matrix, mdp.initial, mdp.gamma, transpose=True, tol=tol).x
    log_probabilities = result.log_probabilities
    distribution = mdp.initial.copy()
    occupancy = np.zeros(n_states)
    weight = 1.0
    counts = np.diff(transitions.indptr)
    transposed = transitions.T.tocsr()
    for t in range(result.horizon):
        occupancy += weight * distribution
        if t == result.horizon - 1:
            break
        pairs = (distribution[:, None] * np.exp(log_probabilities[t])).ravel()
        if optimistic:
            _, tilted = _optimistic_expectation(transitions, result.values[t + 1], tilted=True)
            distribution = np.bincount(
                transitions.indices,
                weights=tilted * np.repeat(pairs, counts),
                minlength=n_states,
            )
        else:
            distribution = np.asarray(transposed @ pairs).ravel()
        weight *= mdp.gamma
    return occupancy


# ---------------------------------------------------------------------- internals
def _softmax_rows(log_probabilities: np.ndarray) -> np.ndarray:
    """``exp(log pi)`` renormalised per row: with values of size ~1e12 the rounding of
    ``Q - V`` alone can leave rows summing to 1 - 1e-4."""
    probabilities = np.exp(log_probabilities - log_probabilities.max(axis=1, keepdims=True))
    return probabilities / probabilities.sum(axis=1, keepdims=True)


def _optimistic_expectation(
    transitions: sp.csr_matrix, values: np.ndarray, *, tilted: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """``log sum_s2 P(s2 | row) exp V(s2)`` for every row, and optionally the tilted row data.

    Stable: each row's largest ``V(s2)`` is subtracted before exponentiating (``reduceat`` over
    the CSR data; the MDP guarantees every row has at least one positive entry). The tilted
    data (aligned with ``transitions.data``) are ``P exp V / sum P exp V`` per row.
    """
    starts = transitions.indptr[:-1]
    gathered = values[transitions.indices]
    row_max = np.maximum.reduceat(gathered, starts)
    counts = np.diff(transitions.indptr)
    weighted = transitions.data * np.exp(gathered - np.repeat(row_max, counts))
    totals = np.add.reduceat(weighted, starts)
    expectation = row_max + np.log(totals)
    if not tilted:
        return expectation, weighted
    return expectation, weighted / np.repeat(totals, counts)


def _tilted_transitions(transitions: sp.csr_matrix, values: np.ndarray) -> sp.csr_matrix:
    """The non-causal model's tilted ``(S * A) x S`` transition matrix for ``values``."""
    _, data = _optimistic_expectation(transitions, values, tilted=True)
    return sp.csr_matrix((data, transitions.indices, transitions.indptr), shape=transitions.shape)


def _expectation(transitions: sp.csr_matrix, values: np.ndarray, causal: bool) -> np.ndarray:
    """The backup's expectation of next values per ``(s, a)`` row, shape ``(S * A,)``."""
    if causal:
        return np.asarray(transitions @ values).ravel()
    return _optimistic_expectation(transitions, values)[0]


def _infinite_horizon(
    mdp: TabularMDP,
    table: np.ndarray,
    causal: bool,
    newton: bool,
    tol: float | None,
    max_iterations: int,
    initial_values: npt.ArrayLike | None,
) -> SoftPlanningResult:
    """Soft value iteration or Newton's method with the MacQueen stopping rule."""
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    n_states, n_actions = table.shape
    gamma = mdp.gamma
    transitions = mdp.transitions
    tol = default_tolerance(tol, SOFT_DEFAULT_RELATIVE_TOLERANCE, soft_value_scale(table, gamma))
    if initial_values is None:
        values = np.zeros(n_states)
    else:
        values = as_float_vector(initial_values, "initial_values", n_states)
    bound = np.inf
    converged = False
    iterations = 0
    backed_up = values
    bounds = MacQueenBounds(0.0, 0.0, gamma)
    while iterations < max_iterations:
        iterations += 1
        q_values = table + gamma * _expectation(transitions, values, causal).reshape(
            n_states, n_actions
        )
        backed_up = logsumexp(q_values, axis=1)
        change = backed_up - values
        bounds = MacQueenBounds.of(change, gamma)
        bound = bounds.value_error_bound
        if bounds.values_within(tol):
            converged = True
            break
        if not newton:
            values = backed_up
            continue
        probabilities = np.exp(q_values - backed_up[:, None])
        stacked = transitions if causal else _tilted_transitions(transitions, values)
        jacobian = average_over_actions(stacked, probabilities)
        step = solve_discounted(jacobian, change, gamma, tol=tol * (1.0 - gamma)).x
        values = values + step
    # T V moved to the middle of the MacQueen bounds: within ``bound`` of V* (also when the
    # iteration cap was hit, for the last V whose backup was examined).
    centre = backed_up + bounds.centre_shift
    q_values = table + gamma * _expectation(transitions, centre, causal).reshape(
        n_states, n_actions
    )
    return SoftPlanningResult(
        values=logsumexp(q_values, axis=1),
        q_values=q_values,
        causal=causal,
        horizon=None,
        iterations=iterations,
        converged=converged,
        error_bound=gamma * bound,
        method="policy_iteration" if newton else "value_iteration",
    )


def _backward_induction(
    mdp: TabularMDP, table: np.ndarray, horizon: int, causal: bool
) -> SoftPlanningResult:
    """Exact finite-horizon soft backups from ``V_H = 0``."""
    n_states, n_actions = table.shape
    values = np.zeros((horizon + 1, n_states))
    q_values = np.empty((horizon, n_states, n_actions))
    for t in range(horizon - 1, -1, -1):
        expectation = _expectation(mdp.transitions, values[t + 1], causal)
        q_values[t] = table + mdp.gamma * expectation.reshape(n_states, n_actions)
        values[t] = logsumexp(q_values[t], axis=1)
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


def _check_causal(causal: object) -> bool:
    if not isinstance(causal, bool | np.bool_):
        raise ValueError(
            f"causal must be True (maximum causal entropy) or False (MaxEnt 2008), got {causal!r}"
        )
    return bool(causal)


def _check_result(mdp: TabularMDP, result: SoftPlanningResult) -> None:
    if not isinstance(result, SoftPlanningResult):
        raise TypeError(
            f"result must be a SoftPlanningResult, got {type(result).__name__}; get one from "
            "soft_value_iteration or soft_policy_iteration"
        )
    shape = result.q_values.shape[-2:]
    if shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(
            f"the soft planning result has (S, A) = {shape} but the MDP has "
            f"({mdp.n_states}, {mdp.n_actions}); plan in this MDP"
        )
