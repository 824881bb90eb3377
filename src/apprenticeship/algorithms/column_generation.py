"""Column generation (Dantzig-Wolfe decomposition) for LPAL's linear program.

The flow polytope's vertices are the occupancy measures of deterministic stationary policies, so
LPAL's value ``max_x min_i (Phi^T x - mu_E)_i`` is also ``max`` over mixtures of deterministic
policies. :func:`generate_columns` keeps a master LP over the policies found so far
(:func:`master_lp`: ``k + 1`` rows) and prices a new column by exact planning for the master's
dual reward; any simplex ``w`` bounds the value from above by ``max_pi w . (mu(pi) - mu_E)``,
which the plan gives up to its own bound, so every step certifies the gap it stops at.
:func:`apprenticeship.algorithms.linear_program.lpal` turns the mixture into LPAL's stationary
policy and result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from apprenticeship._linear import DiscountedSystem, PardisoFactor
from apprenticeship._validation import callback_stops
from apprenticeship.feature_expectations import DEFAULT_TOLERANCE
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.mdp import FeatureWeights, TabularMDP
from apprenticeship.tabular.policies import TabularPolicy

__all__ = [
    "ColumnGenerationCallback",
    "ColumnGenerationOutcome",
    "ColumnGenerationStep",
    "PolicyColumns",
    "column_index",
    "generate_columns",
    "master_lp",
]


@dataclass(frozen=True)
class ColumnGenerationOutcome:
    """What :func:`generate_columns` found.

    Attributes:
        occupancy: the mixture's state-action occupancy ``x = sum_j lambda_j x_j``, ``(S, A)``.
        upper_bound: the certified upper bound on LPAL's value.
        status: 0 when the certified gap reached ``gap_tol``, 1 otherwise.
        message: why it stopped, with the column counts.
        n_columns: the deterministic policies generated.
        solve_seconds: the time spent in the loop.
    """

    occupancy: np.ndarray
    upper_bound: float
    status: int
    message: str
    n_columns: int
    solve_seconds: float


@dataclass(frozen=True)
class ColumnGenerationStep:
    """One pricing step of column generation, as LPAL's ``callback`` sees it.

    Attributes:
        iteration: the step's number (1 for the first).
        n_columns: the deterministic policies generated so far.
        margin: the master LP's value ``min_i (lambda @ mus - mu_E)_i`` after this step.
        upper_bound: the certified upper bound on LPAL's value so far.
        weights: the master's mixture weights ``lambda`` over the columns.
        prices: its dual prices ``w`` (the next step's reward weights).
    """

    iteration: int
    n_columns: int
    margin: float
    upper_bound: float
    weights: np.ndarray
    prices: np.ndarray


#: Called after every pricing step; returning ``True`` stops column generation there.
ColumnGenerationCallback = Callable[[ColumnGenerationStep], bool | None]


@dataclass
class PolicyColumns:
    """The deterministic policies found so far: actions, state occupancies ``d_j`` and ``mu_j``.

    Each occupancy is one solve of ``(I - gamma P_pi^T) d = D``; the systems share one
    PARDISO factor (``DiscountedSystem``'s ``factor``), so with the fast extra the columns
    share one analysis.
    """

    actions: list[np.ndarray] = field(default_factory=list)
    occupancies: list[np.ndarray] = field(default_factory=list)
    mus: list[np.ndarray] = field(default_factory=list)
    seen: set[bytes] = field(default_factory=set)
    factor: PardisoFactor = field(default_factory=PardisoFactor)

    def add(self, mdp: TabularMDP, policy: TabularPolicy) -> bool:
        """Add ``policy``'s column; ``False`` (nothing added) if it is one of the columns."""
        actions = np.argmax(policy.probabilities, axis=1)
        key = actions.tobytes()
        if key in self.seen:
            return False
        self.seen.add(key)
        system = DiscountedSystem(
            mdp.policy_transition_matrix(policy), mdp.gamma, factor=self.factor
        )
        occupancy = system.solve(mdp.initial, transpose=True, tol=DEFAULT_TOLERANCE).x
        self.actions.append(actions)
        self.occupancies.append(occupancy)
        self.mus.append(mdp.expected_features(occupancy[:, None] * policy.probabilities))
        return True

    def mixture(self, weights: np.ndarray, n_actions: int) -> np.ndarray:
        """``x = sum_j lambda_j x_j``, shape ``(S, A)``, over the columns with weight > 0."""
        n_states = self.occupancies[0].shape[0]
        table = np.zeros((n_states, n_actions))
        rows = np.arange(n_states)
        for j in np.flatnonzero(weights > 0.0):
            np.add.at(table, (rows, self.actions[j]), weights[j] * self.occupancies[j])
        return table


def column_index(columns: PolicyColumns, policy: TabularPolicy) -> int:
    """The index of the column of deterministic ``policy`` (already among ``columns``)."""
    actions = np.argmax(policy.probabilities, axis=1)
    return next(j for j, known in enumerate(columns.actions) if np.array_equal(known, actions))


def master_lp(mus: np.ndarray, expert: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The restricted master LP ``max_{lambda in simplex} min_i (lambda @ mus - mu_E)_i``.

    Returns the mixture weights ``lambda`` and the dual prices ``w`` (on the simplex) of the
    ``k`` feature rows.
    """
    n_columns, n_features = mus.shape
    # Variables [lambda, t]: maximise t s.t. t - (lambda @ mus)_i <= -mu_E,i, sum(lambda) = 1.
    solution = linprog(
        np.r_[np.zeros(n_columns), -1.0],
        A_ub=np.hstack([-mus.T, np.ones((n_features, 1))]),
        b_ub=-expert,
        A_eq=np.r_[np.ones(n_columns), 0.0][None, :],
        b_eq=[1.0],
        bounds=[(0.0, None)] * n_columns + [(None, None)],
        method="highs-ds",
        options={"primal_feasibility_tolerance": tol, "dual_feasibility_tolerance": tol},
    )
    if solution.status != 0 or solution.x is None:
        raise RuntimeError(
            f"HiGHS did not solve LPAL's master LP: status {solution.status}, {solution.message!r}"
        )
    weights = np.maximum(np.asarray(solution.x[:n_columns], dtype=np.float64), 0.0)
    prices = np.maximum(-np.asarray(solution.ineqlin.marginals, dtype=np.float64), 0.0)
    return weights / weights.sum(), prices / prices.sum()


def generate_columns(
    mdp: TabularMDP,
    expert: np.ndarray,
    gap_tol: float,
    max_columns: int,
    tol: float,
    time_limit: float | None,
    callback: ColumnGenerationCallback | None = None,
) -> ColumnGenerationOutcome:
    """Column generation to a certified gap of ``gap_tol`` (see the module docstring).

    ``callback`` sees each pricing step that did not end the run; returning ``True`` stops it.
    """
    start = time.perf_counter()
    # Plan to a quarter of the gap: the planner's bound enters the certified upper bound.
    planning_tol = 0.25 * gap_tol
    columns = PolicyColumns()
    prices = np.full(mdp.n_features, 1.0 / mdp.n_features)
    warm_values: np.ndarray | None = None
    upper = math.inf
    margin = -math.inf
    weights = np.ones(1)
    status, message = 1, f"stopped after max_columns={max_columns} pricing steps"
    for step in range(1, max_columns + 1):
        plan = policy_iteration(
            mdp,
            FeatureWeights(prices),
            evaluation_sweeps=20,
            tol=planning_tol,
            initial_values=warm_values,
        )
        # The next plan starts from these values: the prices move little between steps, and
        # a start needs no solve (an initial policy would be evaluated exactly first).
        warm_values = plan.values
        policy = plan.policy
        added = columns.add(mdp, policy)
        index = len(columns.mus) - 1 if added else column_index(columns, policy)
        # v* <= max_pi w . (mu(pi) - mu_E) <= w . (mu_new - mu_E) + planning and mu errors.
        bound = float(prices @ (columns.mus[index] - expert)) + plan.suboptimality_bound
        upper = min(upper, bound + DEFAULT_TOLERANCE)
        if not added:  # the master cannot change: the planner's tolerance limits the gap
            gap = upper - margin
            if gap <= gap_tol:
                status, message = 0, f"certified gap {gap:.3g} <= gap_tol {gap_tol:.3g}"
            else:
                message = f"pricing repeated a column at certified gap {gap:.3g}"
            break
        mus = np.array(columns.mus)
        weights, prices = master_lp(mus, expert, tol)
        mixture_mu = weights @ mus
        margin = float((mixture_mu - expert).min())
        if upper - margin <= gap_tol:
            status, message = 0, f"certified gap {upper - margin:.3g} <= gap_tol {gap_tol:.3g}"
            break
        if time_limit is not None and time.perf_counter() - start > time_limit:
            message = f"stopped by time_limit={time_limit:g} s"
            break
        if callback is not None:
            shown = ColumnGenerationStep(step, len(columns.mus), margin, upper, weights, prices)
            if callback_stops(callback(shown)):
                message = f"stopped by the callback after {step} pricing steps"
                break
    return ColumnGenerationOutcome(
        occupancy=columns.mixture(weights, mdp.n_actions),
        upper_bound=upper,
        status=status,
        message=f"{message}; {len(columns.mus)} columns, {int((weights > 0).sum())} in the mixture",
        n_columns=len(columns.mus),
        solve_seconds=time.perf_counter() - start,
    )
