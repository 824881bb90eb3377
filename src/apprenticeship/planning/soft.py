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

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._linear import (
    DiscountedSystem,
    PardisoFactor,
    SolveMethod,
    auto_method,
    solve_discounted,
)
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

#: A step with a reused LU factor (a chord step) is kept only if it shrinks the span of
#: ``T V - V`` at least this much; otherwise it is undone and an exact Newton step is taken.
CHORD_CONTRACTION = 0.5

#: The occupancy solves' l1 tolerance, in units of ``1 / (1 - gamma)`` (the occupancy's mass).
OCCUPANCY_TOLERANCE = 1e-12

#: Most refinement passes of an occupancy solve with a reused factor before a fresh one is made.
OCCUPANCY_REFINEMENT_PASSES = 20

#: What a refactorisation costs in solves with a held factor, by backend (measured on the
#: gridworlds' systems from 128 x 128 to 512 x 512: SuperLU 40-65, PARDISO 12-20; the lower
#: ends are taken). Chord steps (and occupancy refinement passes) go on only while the count
#: their observed contraction predicts stays below this plus :data:`STEPS_AFTER_REFACTORISATION`.
REFACTORISATION_COST_IN_SOLVES = {"direct": 40.0, "pardiso": 12.0}

#: The solves a fresh factor still needs after it is made (one Newton step, then chord steps
#: with a near-exact factor, each gaining several digits).
STEPS_AFTER_REFACTORISATION = 3.0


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
    rewards = _compact_rewards(mdp, reward)
    if horizon is not None:
        return _backward_induction(mdp, rewards, check_positive_int(horizon, "horizon"), causal)
    tol = default_tolerance(tol, SOFT_DEFAULT_RELATIVE_TOLERANCE, _soft_scale(mdp, rewards))
    values = _initial_values(mdp, initial_values)
    return _infinite_horizon(mdp, rewards, causal, tol, max_iterations, values, None)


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


class SoftPolicyIterationSolver:
    """Soft policy iteration that keeps its work for the next, nearby reward.

    MaxEnt IRL solves the soft Bellman equation for a sequence of rewards that L-BFGS moves a
    little at a time. Between solves this object holds the last soft values (the next warm
    start) and one LU factor of ``I - gamma J`` for the last factorised policy (one
    factor solves both ``J`` and ``J^T`` systems). A step with the held factor,
    ``V <- V + (I - gamma J_old)^-1 (T V - V)`` (a chord step), costs two triangular solves
    instead of a factorisation. While each chord step shrinks the span of ``T V - V`` to at
    most :data:`CHORD_CONTRACTION` of what it was, the factor is kept; otherwise (the policy
    has moved too far) an exact Newton step with a new factor follows, from the point before
    the chord step if that step made the span grow. The stopping rule and ``error_bound`` are
    those of :func:`soft_policy_iteration` (MacQueen's bounds on the last backup), so the
    accuracy of a result does not depend on which steps led to it.

    :meth:`occupancy` solves ``(I - gamma M_pi^T) d = D`` by iterative refinement with the
    held factor, ``d <- d + (I - gamma J_old^T)^-1 r`` with the residual
    ``r = D - (I - gamma M_pi^T) d``, until ``||r||_1 / (1 - gamma)``, a rigorous bound on
    ``||d - d*||_1``, is at most ``1e-12 / (1 - gamma)``; if it stalls (a pass shrinks
    ``||r||_1`` less than :data:`CHORD_CONTRACTION`) or takes more than
    :data:`OCCUPANCY_REFINEMENT_PASSES` passes, it factorises
    ``M_pi`` itself (and holds that factor). From ``_linear.PARDISO_CHAIN_MIN_STATES``
    states the factor is PARDISO's when the ``fast`` extra is installed (one symbolic analysis
    for the whole sequence: every ``M_pi`` has the dynamics' sparsity pattern). Without it,
    above the SuperLU range (``method="auto"`` of :mod:`apprenticeship._linear`) no factor is
    held and every step is an exact Newton step.

    Args:
        mdp: the model.
        causal: the causal (MCE) backup if True, else the non-causal MaxEnt 2008 backup.

    Attributes:
        values: the last result's ``V`` (the next warm start), or None before the first solve.
        factorisations: LU factorisations made so far (Newton steps and occupancy fallbacks).

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.planning.soft import SoftPolicyIterationSolver
        >>> mdp = ap.gridworld(size=16, macrocell_size=4, gamma=0.95)
        >>> solver = SoftPolicyIterationSolver(mdp)
        >>> first = solver.plan(ap.FeatureWeights(np.linspace(0.0, 1.0, 16)))
        >>> used = solver.factorisations
        >>> second = solver.plan(ap.FeatureWeights(np.linspace(0.0, 1.001, 16)))
        >>> second.converged, solver.factorisations - used  # the held factor sufficed
        (True, 0)
    """

    def __init__(self, mdp: TabularMDP, *, causal: bool = True) -> None:
        if not isinstance(mdp, TabularMDP):
            raise TypeError(f"mdp must be an ap.TabularMDP, got {type(mdp).__name__}")
        self.mdp = mdp
        self.causal = _check_causal(causal)
        self.values: np.ndarray | None = None
        self.factorisations = 0
        self._system: DiscountedSystem | None = None
        # The held factors form one chain (every M_pi has the dynamics' pattern).
        self._method: SolveMethod = auto_method(mdp.n_states, chained=True)  # type: ignore[assignment]
        # PARDISO's factor (its analysis and memory) outlives each system it factorises.
        self._pardiso = PardisoFactor() if self._method == "pardiso" else None

    def plan(
        self,
        reward: RewardLike,
        *,
        tol: float | None = None,
        max_iterations: int = 200,
        initial_values: npt.ArrayLike | None = None,
        relative_tol: float = SOFT_DEFAULT_RELATIVE_TOLERANCE,
    ) -> SoftPlanningResult:
        """The soft-optimal values and policy for ``reward`` (as :func:`soft_policy_iteration`).

        Args:
            reward: state rewards ``(S,)``, feature weights ``(k,)`` or an ``(S, A)`` table.
            tol: as for :func:`soft_value_iteration`; default ``relative_tol`` times the
                largest soft value ``(max|r| + log A) / (1 - gamma)``.
            max_iterations: cap on steps (Newton and chord); ``converged`` is False if hit.
            initial_values: warm start; default the previous result's values, else 0.
            relative_tol: the default ``tol`` in units of the largest soft value.
        """
        mdp = self.mdp
        rewards = _compact_rewards(mdp, reward)
        tol = default_tolerance(tol, relative_tol, _soft_scale(mdp, rewards))
        if initial_values is None and self.values is not None:
            values = self.values
        else:
            values = _initial_values(mdp, initial_values)
        result = _infinite_horizon(mdp, rewards, self.causal, tol, max_iterations, values, self)
        self.values = result.values
        return result

    def occupancy(self, result: SoftPlanningResult, *, optimistic: bool = False) -> np.ndarray:
        """:func:`soft_occupancy_measure` of ``result``, solved with the held factor."""
        _check_result(self.mdp, result)
        if result.horizon is not None:
            return soft_occupancy_measure(self.mdp, result, optimistic=optimistic)
        mdp = self.mdp
        matrix = _soft_policy_matrix(mdp.transitions, result, optimistic)
        tol = OCCUPANCY_TOLERANCE / (1.0 - mdp.gamma)
        if self._system is not None:
            occupancy = _refined_occupancy(
                self._system, matrix, mdp.initial, mdp.gamma, tol, self._refactorisation_cost
            )
            if occupancy is not None:
                return occupancy
        self._factorise(matrix)
        assert self._system is not None
        occupancy = self._system.solve(mdp.initial, transpose=True, tol=tol).x
        self._keep_if_factor()
        return occupancy

    # ------------------------------------------------------------------ the held factor
    @property
    def holds_factor(self) -> bool:
        """Whether a factor is held for the next chord step."""
        return self._system is not None

    def _factorise(self, matrix: sp.csr_matrix) -> None:
        """Hold ``I - gamma matrix`` (its factor is made on first solve); the old one goes
        first, so that two large factors never coexist."""
        self._system = None
        self._system = DiscountedSystem(matrix, self.mdp.gamma, self._method, factor=self._pardiso)
        self.factorisations += 1

    def _solve(self, change: np.ndarray, tol: float) -> np.ndarray:
        """One step ``(I - gamma J_held)^-1 change``."""
        assert self._system is not None
        step = self._system.solve(change, tol=tol).x
        self._keep_if_factor()
        return step

    def _keep_if_factor(self) -> None:
        """Only a factor (SuperLU's or PARDISO's) is worth holding: the fixed point's next
        solve would cost as much as a new one."""
        if self._system is not None and self._system.method not in ("direct", "pardiso"):
            self._system = None

    def _release(self) -> None:
        self._system = None

    def _chord_too_slow(self, contraction: float, remaining: float) -> bool:
        """Whether reaching the target, ``remaining`` times below the present error, by steps
        that shrink it ``contraction``-fold each costs more than refactorising."""
        if remaining <= 1.0 or contraction <= 0.0:
            return False
        steps = math.log(remaining) / -math.log(contraction)
        return steps > self._refactorisation_cost + STEPS_AFTER_REFACTORISATION

    @property
    def _refactorisation_cost(self) -> float:
        return REFACTORISATION_COST_IN_SOLVES.get(self._method, 0.0)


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
        matrix = _soft_policy_matrix(transitions, result, optimistic)
        tol = OCCUPANCY_TOLERANCE / (1.0 - mdp.gamma)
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


def _soft_backup(
    transitions: sp.csr_matrix, rewards: np.ndarray, values: np.ndarray, gamma: float, causal: bool
) -> np.ndarray:
    """``Q = r + gamma B(V)``, shape ``(S, A)``, in the expectation's own buffer; ``rewards``
    is ``(S, 1)`` (state rewards, broadcast over the actions) or ``(S, A)``."""
    q_values = _expectation(transitions, values, causal).reshape(values.shape[0], -1)
    q_values *= gamma
    q_values += rewards
    return q_values


def _logsumexp_rows(q_values: np.ndarray) -> np.ndarray:
    """``log sum_a exp Q(s, a)`` per row, shape ``(S,)``: the row maximum is subtracted before
    exponentiating. Column by column: rows are a few actions wide, where numpy's ``axis=1``
    reductions (and :func:`scipy.special.logsumexp`) are slow."""
    columns = q_values.shape[1]
    largest = q_values[:, 0].copy()
    for action in range(1, columns):
        np.maximum(largest, q_values[:, action], out=largest)
    total = np.zeros_like(largest)
    work = np.empty_like(largest)
    for action in range(columns):
        np.subtract(q_values[:, action], largest, out=work)
        np.exp(work, out=work)
        total += work
    np.log(total, out=total)
    total += largest
    return total


def _compact_rewards(mdp: TabularMDP, reward: RewardLike) -> np.ndarray:
    """The reward as ``(S, 1)`` (state rewards, a view broadcast over actions) or ``(S, A)``."""
    rewards = mdp.resolve_reward(reward)
    return rewards[:, None] if rewards.ndim == 1 else rewards


def _soft_scale(mdp: TabularMDP, rewards: np.ndarray) -> float:
    """:func:`soft_value_scale` of the compact reward (the ``(S, A)`` table it stands for)."""
    return soft_value_scale(np.broadcast_to(rewards, (mdp.n_states, mdp.n_actions)), mdp.gamma)


def _initial_values(mdp: TabularMDP, initial_values: npt.ArrayLike | None) -> np.ndarray:
    if initial_values is None:
        return np.zeros(mdp.n_states)
    return as_float_vector(initial_values, "initial_values", mdp.n_states)


def _policy_matrix_of(
    transitions: sp.csr_matrix, log_probabilities: np.ndarray, tilt: np.ndarray | None
) -> sp.csr_matrix:
    """``M_pi`` for ``pi = exp(log_probabilities)``: over ``P``, or over the tilted dynamics
    of the non-causal model at values ``tilt``."""
    stacked = transitions if tilt is None else _tilted_transitions(transitions, tilt)
    return average_over_actions(stacked, np.exp(log_probabilities))


def _soft_policy_matrix(
    transitions: sp.csr_matrix, result: SoftPlanningResult, optimistic: bool
) -> sp.csr_matrix:
    """The transition matrix a soft result's occupancy follows (tilted if ``optimistic``)."""
    tilt = result.values if optimistic else None
    return _policy_matrix_of(transitions, result.log_probabilities, tilt)


def _refined_occupancy(
    system: DiscountedSystem,
    matrix: sp.csr_matrix,
    initial: np.ndarray,
    gamma: float,
    tol: float,
    refactorisation_cost: float,
) -> np.ndarray | None:
    """``(I - gamma M^T)^-1 D`` by iterative refinement with another matrix's factor, to an
    l1 error of at most ``tol``; None if the refinement stalls (the factor is too far off) or
    its contraction predicts more passes than ``refactorisation_cost`` (in solves)."""
    transposed = matrix.T
    occupancy = system.solve(initial, transpose=True).x
    previous = np.inf
    for _ in range(OCCUPANCY_REFINEMENT_PASSES):
        residual = np.asarray(transposed @ occupancy)
        residual *= gamma
        residual += initial
        residual -= occupancy
        size = float(np.abs(residual).sum())
        if size / (1.0 - gamma) <= tol:
            return occupancy
        if size > CHORD_CONTRACTION * previous:
            return None
        if np.isfinite(previous) and size > 0.0:
            passes = math.log(size / ((1.0 - gamma) * tol)) / -math.log(size / previous)
            if passes > refactorisation_cost:
                return None
        previous = size
        occupancy = occupancy + system.solve(residual, transpose=True).x
    return None


def _infinite_horizon(
    mdp: TabularMDP,
    rewards: np.ndarray,
    causal: bool,
    tol: float,
    max_iterations: int,
    values: np.ndarray,
    newton: SoftPolicyIterationSolver | None,
) -> SoftPlanningResult:
    """Soft value iteration (``newton`` None) or Newton's method with chord steps, with the
    MacQueen stopping rule."""
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    gamma = mdp.gamma
    transitions = mdp.transitions
    converged = False
    iterations = 0
    # The point a chord step started from, to fall back on: (V, Q, T V, T V - V, bounds).
    before_chord: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, MacQueenBounds] | None
    before_chord = None
    while True:
        iterations += 1
        q_values = _soft_backup(transitions, rewards, values, gamma, causal)
        backed_up = _logsumexp_rows(q_values)
        change = backed_up - values
        bounds = MacQueenBounds.of(change, gamma)
        if bounds.values_within(tol):
            converged = True
            break
        if iterations >= max_iterations:
            break
        if newton is None:
            values = backed_up
            continue
        if before_chord is not None:
            span, previous_span = _span(bounds), _span(before_chord[4])
            if span > CHORD_CONTRACTION * previous_span:
                # The held factor's policy is too far from this one: an exact Newton step
                # instead, from the better of the two points.
                newton._release()
                if span > previous_span:
                    values, q_values, backed_up, change, bounds = before_chord
            elif newton._chord_too_slow(span / previous_span, span * bounds.factor / (2 * tol)):
                newton._release()  # converging, but a new factor gets there for less
        before_chord = None
        if newton.holds_factor:
            before_chord = (values, q_values, backed_up, change, bounds)
        else:
            log_probabilities = q_values - backed_up[:, None]
            tilt = None if causal else values
            newton._factorise(_policy_matrix_of(transitions, log_probabilities, tilt))
        values = values + newton._solve(change, tol * (1.0 - gamma))
    # T V moved to the middle of the MacQueen bounds: within ``bound`` of V* (also when the
    # iteration cap was hit, for the last V whose backup was examined).
    centre = backed_up + bounds.centre_shift
    q_values = _soft_backup(transitions, rewards, centre, gamma, causal)
    return SoftPlanningResult(
        values=_logsumexp_rows(q_values),
        q_values=q_values,
        causal=causal,
        horizon=None,
        iterations=iterations,
        converged=converged,
        error_bound=gamma * bounds.value_error_bound,
        method="value_iteration" if newton is None else "policy_iteration",
    )


def _span(bounds: MacQueenBounds) -> float:
    return bounds.high - bounds.low


def _backward_induction(
    mdp: TabularMDP, rewards: np.ndarray, horizon: int, causal: bool
) -> SoftPlanningResult:
    """Exact finite-horizon soft backups from ``V_H = 0``."""
    n_states, n_actions = mdp.n_states, mdp.n_actions
    values = np.zeros((horizon + 1, n_states))
    q_values = np.empty((horizon, n_states, n_actions))
    for t in range(horizon - 1, -1, -1):
        q_values[t] = _soft_backup(mdp.transitions, rewards, values[t + 1], mdp.gamma, causal)
        values[t] = _logsumexp_rows(q_values[t])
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
