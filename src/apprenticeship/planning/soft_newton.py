"""Newton's method on the soft Bellman equation with held LU factors, and the shared loop.

:class:`SoftPolicyIterationSolver` holds the factors; :func:`solve_infinite_horizon` is the
infinite-horizon loop it shares with soft value iteration. The method is described in
:mod:`apprenticeship.planning.soft`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._linear import DiscountedSystem, PardisoFactor, SolveMethod, auto_method
from apprenticeship._validation import check_positive_int
from apprenticeship.planning.soft_backups import (
    compact_rewards,
    finite_horizon_occupancy,
    logsumexp_rows,
    soft_backup,
    soft_policy_transitions,
    soft_scale,
    starting_values,
)
from apprenticeship.planning.soft_result import (
    SoftPlanningResult,
    check_causal,
    check_result,
    result_policy_transitions,
)
from apprenticeship.planning.tolerance import (
    SOFT_DEFAULT_RELATIVE_TOLERANCE,
    MacQueenBounds,
    default_tolerance,
)
from apprenticeship.tabular.mdp import RewardLike, TabularMDP

#: A step with a reused LU factor (a chord step) is kept only if it shrinks the span of
#: ``T V - V`` at least this much; otherwise it is undone and an exact Newton step is taken.
CHORD_CONTRACTION = 0.5

#: The occupancy solves' l1 tolerance, in units of ``1 / (1 - gamma)`` (the occupancy's mass).
OCCUPANCY_TOLERANCE = 1e-12

#: Most refinement passes of an occupancy solve with a reused factor before a fresh one is made.
OCCUPANCY_REFINEMENT_PASSES = 20

#: What a refactorisation costs in solves with a held factor, by backend (the lower ends of
#: the ranges measured on the gridworlds' systems: ``docs/performance.md``). Chord steps (and
#: occupancy refinement passes) go on only while the count their observed contraction
#: predicts stays below this plus :data:`STEPS_AFTER_REFACTORISATION`.
REFACTORISATION_COST_IN_SOLVES = {"direct": 40.0, "pardiso": 12.0}

#: The solves a fresh factor still needs after it is made (one Newton step, then chord steps
#: with a near-exact factor, each gaining several digits).
STEPS_AFTER_REFACTORISATION = 3.0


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
        self.causal = check_causal(causal)
        self.values: np.ndarray | None = None
        self.factorisations = 0
        self._system: DiscountedSystem | None = None
        # The held factors form one chain (every M_pi has the dynamics' pattern).
        self._method: SolveMethod = auto_method(mdp.n_states, chained=True)  # type: ignore[assignment]
        # PARDISO's factor (its analysis and memory) outlives each system it factorises.
        # (Chord steps solve many times with each factor: the classic factorisation, whose
        # solves are the faster.)
        self._pardiso = PardisoFactor(two_level=False) if self._method == "pardiso" else None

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
        rewards = compact_rewards(mdp, reward)
        tol = default_tolerance(tol, relative_tol, soft_scale(mdp, rewards))
        if initial_values is None and self.values is not None:
            values = self.values
        else:
            values = starting_values(mdp, initial_values)
        result = solve_infinite_horizon(
            mdp, rewards, self.causal, tol, max_iterations, values, self
        )
        self.values = result.values
        return result

    def occupancy(self, result: SoftPlanningResult, *, optimistic: bool = False) -> np.ndarray:
        """:func:`soft_occupancy_measure` of ``result``, solved with the held factor."""
        check_result(self.mdp, result)
        if result.horizon is not None:
            return finite_horizon_occupancy(
                self.mdp, result.log_probabilities, result.values, optimistic
            )
        mdp = self.mdp
        matrix = result_policy_transitions(mdp.transitions, result, optimistic)
        tol = OCCUPANCY_TOLERANCE / (1.0 - mdp.gamma)
        if self._system is not None:
            occupancy = refined_occupancy(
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
        """Hold ``I - gamma matrix``; its factor is made on first solve.

        The old one goes first, so that two large factors never coexist.
        """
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
        """Only a factor (SuperLU's or PARDISO's) is worth holding.

        The fixed point's next solve would cost as much as a new one.
        """
        if self._system is not None and self._system.method not in ("direct", "pardiso"):
            self._system = None

    def _release(self) -> None:
        self._system = None

    def _chord_too_slow(self, contraction: float, remaining: float) -> bool:
        """Whether the steps to the target cost more than refactorising.

        The target is ``remaining`` times below the present error, reached by steps that
        shrink it ``contraction``-fold each.
        """
        if remaining <= 1.0 or contraction <= 0.0:
            return False
        steps = math.log(remaining) / -math.log(contraction)
        return steps > self._refactorisation_cost + STEPS_AFTER_REFACTORISATION

    @property
    def _refactorisation_cost(self) -> float:
        return REFACTORISATION_COST_IN_SOLVES.get(self._method, 0.0)


def refined_occupancy(
    system: DiscountedSystem,
    matrix: sp.csr_matrix,
    initial: np.ndarray,
    gamma: float,
    tol: float,
    refactorisation_cost: float,
) -> np.ndarray | None:
    """``(I - gamma M^T)^-1 D`` by iterative refinement with another matrix's factor.

    To an l1 error of at most ``tol``; None if the refinement stalls (the factor is too far off)
    or its contraction predicts more passes than ``refactorisation_cost`` (in solves).
    """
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


#: The largest soft value the planners compute with: ``V`` and ``gamma V`` stay well inside
#: float64 (max ~1.8e308) while the backups add rewards to them.
SOFT_VALUE_LIMIT = 1e300


def solve_infinite_horizon(
    mdp: TabularMDP,
    rewards: np.ndarray,
    causal: bool,
    tol: float,
    max_iterations: int,
    values: np.ndarray,
    newton: SoftPolicyIterationSolver | None,
) -> SoftPlanningResult:
    """Soft value iteration or Newton's method with chord steps, to the MacQueen stopping rule.

    ``newton`` None gives soft value iteration.
    """
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    gamma = mdp.gamma
    largest = (float(np.abs(rewards).max()) + math.log(mdp.n_actions)) / (1.0 - gamma)
    if not largest <= SOFT_VALUE_LIMIT:
        raise ValueError(
            f"soft values would reach (max|r| + log A) / (1 - gamma) = {largest:.3g}, beyond "
            f"{SOFT_VALUE_LIMIT:g} where float64 loses them; rescale the reward (in MaxEnt "
            "IRL, theta grew without bound: pass l2 > 0)"
        )
    transitions = mdp.transitions
    converged = False
    iterations = 0
    # The point a chord step started from, to fall back on: (V, Q, T V, T V - V, bounds).
    before_chord: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, MacQueenBounds] | None
    before_chord = None
    while True:
        iterations += 1
        q_values = soft_backup(transitions, rewards, values, gamma, causal)
        backed_up = logsumexp_rows(q_values)
        change = backed_up - values
        if not np.isfinite(change).all():
            raise ValueError(
                f"soft values lost all precision (largest |reward| {np.abs(rewards).max():.3g}, "
                f"largest |V| {np.abs(values).max():.3g}): the backup's exponentials cancel to "
                "NaN at this scale; rescale the reward (in MaxEnt IRL, theta grew without "
                "bound: pass l2 > 0)"
            )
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
            newton._factorise(soft_policy_transitions(transitions, log_probabilities, tilt))
        values = values + newton._solve(change, tol * (1.0 - gamma))
    # T V moved to the middle of the MacQueen bounds: within ``bound`` of V* (also when the
    # iteration cap was hit, for the last V whose backup was examined).
    centre = backed_up + bounds.centre_shift
    q_values = soft_backup(transitions, rewards, centre, gamma, causal)
    return SoftPlanningResult(
        values=logsumexp_rows(q_values),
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
