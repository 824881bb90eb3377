"""LPAL: apprenticeship learning as one linear program (Syed, Bowling & Schapire 2008).

The game of MWAL (:mod:`apprenticeship.algorithms.multiplicative_weights`) solved directly, over
the discounted state-action occupancy ``x(s, a) = sum_t gamma^t Pr(s_t = s, a_t = a)`` instead
of policies:

    maximise ``B`` over ``x >= 0`` and free ``B`` subject to

    * flow (Bellman) constraints, for every state ``s``:
      ``sum_a x(s, a) - gamma sum_{s', a'} P(s | s', a') x(s', a') = D(s)``;
    * for every feature ``i``: ``sum_{s, a} x(s, a) phi_i(s) - mu_E,i >= B``.

In matrix form the equality block is ``E - gamma P^T`` with ``E`` the ``S x (S A)``
action-summing matrix and ``P`` the stacked ``(S A) x S`` transition matrix of
:class:`~apprenticeship.TabularMDP` (both sparse, ``O(nnz(P))`` to build; nothing dense), and the
feature block is ``Phi^T E``. Every ``x`` satisfying the flow constraints is the occupancy of the
stationary policy ``pi(a | s) = x(s, a) / sum_a' x(s, a')`` (any policy in states with zero
occupancy, which it never reaches; uniform here), so the optimum ``B`` is the game value
``v* = max_pi min_i (mu_i(pi) - mu_E,i)``, and ``pi`` attains it with ``mu(pi) = Phi^T x``.
The optimum may need a stochastic policy. No inner RL loop runs: one solve replaces MWAL's
``T`` best responses.

Three ways to solve it (``method=``):

* **The full LP** with HiGHS through :func:`scipy.optimize.linprog`: its interior-point method
  (``"highs-ipm"``, which ends with a crossover to a vertex), ``"highs-ds"`` (dual simplex) or
  ``"highs"`` (HiGHS chooses). Exact to the LP tolerance; its time grows faster than ``S^2``
  (timings: ``docs/performance.md``).
* **The full LP with Clarabel** (``"clarabel"``, the ``lp`` extra: ``pip install
  'apprenticeship[lp]'``): an interior-point method with a sparse direct LDL factorisation, on
  the conic form of the same LP (flow rows in the zero cone, feature rows and ``x >= 0`` in the
  non-negative cone), to feasibility and gap tolerance ``tol``. No crossover: the result is a
  point of the optimal face (an equally optimal, possibly more stochastic policy). Equal to
  HiGHS's ``B`` to about ``1e-10`` on small problems, and faster than ``"highs-ipm"`` on
  large ones (timings: ``docs/performance.md``).
* **Column generation** (``"column_generation"``, Dantzig-Wolfe decomposition of the same LP).
  The flow polytope's vertices are the occupancies ``x_j`` of deterministic stationary policies,
  so ``v* = max_lambda min_i (sum_j lambda_j mu_j - mu_E)_i`` over mixture weights ``lambda`` on
  the simplex. A master LP with ``k + 1`` rows over the policies found so far gives ``lambda``,
  the lower bound ``min_i (sum_j lambda_j mu_j - mu_E)_i`` (attained) and dual prices ``w`` on
  the simplex; the pricing step plans exactly for the reward ``R = Phi w``
  (:func:`~apprenticeship.policy_iteration`) and adds the optimal policy. For every ``w`` on the
  simplex, ``v* <= max_pi w . (mu(pi) - mu_E) <= w . (mu_new - mu_E) + epsilon`` (``epsilon``
  the planner's suboptimality bound), so the smallest such value is a certified upper bound;
  the loop stops when it is within ``gap_tol`` of the lower bound. The returned policy is
  stationary: the mixture's occupancy ``x = sum_j lambda_j x_j`` is in the flow polytope, and
  ``pi(a | s) = x(s, a) / sum_a x(s, a)`` has occupancy ``x`` and so exactly the mixture's
  ``mu`` (state or state-action features alike). Each step costs one plan and one occupancy
  solve, so its time grows like planning's, not like the LP's; the bound converges quickly to
  a few parts in 10^4 of ``1 / (1 - gamma)`` and then slowly (the tail of Dantzig-Wolfe).

``"auto"`` (the default) takes ``"clarabel"`` above :data:`CLARABEL_MIN_PAIRS` state-action
pairs when the ``lp`` extra is installed; otherwise (and always at and below that size, so that
small results do not depend on the extra) ``"highs-ipm"`` up to :data:`FULL_LP_MAX_PAIRS` pairs
and column generation above.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._extras import extra_available
from apprenticeship._validation import as_float_vector, check_gamma, check_positive_int
from apprenticeship.algorithms.column_generation import (
    ColumnGenerationCallback,
    generate_columns,
)
from apprenticeship.algorithms.lp_solvers import FullProgram, solve_with_clarabel, solve_with_highs
from apprenticeship.feature_expectations import (
    DEFAULT_TOLERANCE,
    feature_expectations,
)
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.tabular.policies import TabularPolicy

#: The methods :func:`lpal` accepts: ``"auto"``, the full LP with HiGHS or Clarabel, or column
#: generation.
LPMethod = Literal["auto", "highs-ipm", "highs-ds", "highs", "clarabel", "column_generation"]

#: The full-LP methods (HiGHS through :func:`scipy.optimize.linprog`).
FULL_LP_METHODS = ("highs-ipm", "highs-ds", "highs")

#: ``"auto"`` solves the full LP with Clarabel (the ``lp`` extra, when installed) above this many
#: state-action pairs ``S A`` and with ``"highs-ipm"`` at and below (timings:
#: ``docs/performance.md``), so results on small problems do not depend on the extra.
CLARABEL_MIN_PAIRS = 10_000

#: ``"auto"`` solves the full LP up to this many state-action pairs ``S A`` and uses column
#: generation above (timings: ``docs/performance.md``).
FULL_LP_MAX_PAIRS = 10_000

#: Default HiGHS primal and dual feasibility tolerance (HiGHS's own default is ``1e-7``).
DEFAULT_LP_TOLERANCE = 1e-9

#: Column generation's default certified gap, relative to the value scale ``1 / (1 - gamma)``.
DEFAULT_RELATIVE_GAP = 1e-4

#: Column generation's default cap on pricing steps.
DEFAULT_MAX_COLUMNS = 2_000


@dataclass(frozen=True, eq=False)
class LPALResult:
    """The LP's solution: the policy, its occupancy, the margin ``B`` and the solver's report.

    Attributes:
        policy: ``pi(a | s) = x(s, a) / sum_a' x(s, a')`` (uniform where the occupancy is 0).
        occupancy: ``x``, shape ``(S, A)``, non-negative (solver round-off below 0 is clipped),
            summing to ``1 / (1 - gamma)``.
        margin: ``B``, the LP optimum: ``min_i (mu_i - mu_E,i)`` of the policy, the game value
            ``v*`` (negative when no policy matches the expert on every feature).
        feature_expectations: the LP's ``mu = Phi^T x``, shape ``(k,)``.
        mu_expert: the ``mu_E`` matched.
        gamma: the MDP's discount.
        method: the method used (``"auto"`` resolved).
        status: 0 for the full LP (optimal; HiGHS's or Clarabel's other outcomes raise); for column
            generation 0 when the certified gap reached ``gap_tol``, 1 when ``max_columns`` or
            ``time_limit`` stopped it first (the result is then the best mixture found).
        message: the solver's message.
        solver_iterations: interior-point or simplex iterations; pricing steps (columns
            generated) for column generation.
        solve_seconds: time inside ``linprog`` or Clarabel (its set-up included); the whole loop
            for column generation.
        build_seconds: time building the sparse constraint matrices.
        flow_residual: ``max_s |sum_a x(s, a) - gamma (P^T x)(s) - D(s)|`` of the returned ``x``.
        upper_bound: column generation's certified upper bound on ``v*`` (``margin <= v* <=
            upper_bound``); ``None`` for the full LP (exact to its tolerance).
    """

    policy: TabularPolicy
    occupancy: np.ndarray
    margin: float
    feature_expectations: np.ndarray
    mu_expert: np.ndarray
    gamma: float
    method: str
    status: int
    message: str
    solver_iterations: int
    solve_seconds: float
    build_seconds: float
    flow_residual: float
    upper_bound: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.policy, TabularPolicy):
            raise ValueError(f"policy must be a TabularPolicy, got {type(self.policy).__name__}")
        occupancy = np.array(self.occupancy, dtype=np.float64)
        if occupancy.shape != (self.policy.n_states, self.policy.n_actions):
            raise ValueError(
                f"occupancy must have the policy's shape "
                f"{(self.policy.n_states, self.policy.n_actions)}, got {occupancy.shape}"
            )
        if not np.isfinite(occupancy).all() or (occupancy < 0).any():
            raise ValueError("occupancy must be finite and non-negative")
        mu = as_float_vector(self.feature_expectations, "feature_expectations", copy=True)
        expert = as_float_vector(self.mu_expert, "mu_expert", mu.shape[0], copy=True)
        check_gamma(self.gamma)
        if not math.isfinite(self.margin):
            raise ValueError(f"margin must be finite, got {self.margin}")
        if self.upper_bound is not None and not math.isfinite(self.upper_bound):
            raise ValueError(f"upper_bound must be finite or None, got {self.upper_bound}")
        for array in (occupancy, mu, expert):
            array.setflags(write=False)
        object.__setattr__(self, "occupancy", occupancy)
        object.__setattr__(self, "feature_expectations", mu)
        object.__setattr__(self, "mu_expert", expert)

    @property
    def gaps(self) -> np.ndarray:
        """``mu - mu_E`` per feature, from the LP's ``mu``."""
        return np.asarray(self.feature_expectations - self.mu_expert)

    @property
    def optimality_gap(self) -> float:
        """``upper_bound - margin``: how far ``margin`` may be below ``v*``.

        Column generation's certified gap; 0.0 for the full LP, exact to its tolerance.
        """
        return 0.0 if self.upper_bound is None else self.upper_bound - self.margin

    @property
    def worst_case_gap(self) -> float:
        """``min_i (mu_i - mu_E,i)`` from ``x``; equals :attr:`margin` within solver tolerance."""
        return float(self.gaps.min())

    def exact_feature_expectations(
        self, mdp: TabularMDP, *, tol: float = DEFAULT_TOLERANCE
    ) -> np.ndarray:
        """``mu(policy)`` re-computed by the sparse engine.

        By :func:`~apprenticeship.feature_expectations`; it matches
        :attr:`feature_expectations` to the LP's feasibility tolerance divided by
        ``1 - gamma``.

        Args:
            mdp: the MDP the LP was solved on.
            tol: the engine's per-feature tolerance.
        """
        return feature_expectations(mdp, self.policy, tol=tol)

    def __repr__(self) -> str:
        return (
            f"LPALResult(margin={self.margin:.6g}, method={self.method!r}, status={self.status}, "
            f"solve_seconds={self.solve_seconds:.3g}, flow_residual={self.flow_residual:.2g}, "
            f"optimality_gap={self.optimality_gap:.2g})"
        )


def lpal_constraints(mdp: TabularMDP) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The sparse blocks of the LP: ``E - gamma P^T`` and ``Phi^T E``.

    ``E - gamma P^T`` is ``S x SA``, ``Phi^T E`` is ``k x SA`` (``Phi^T`` itself for
    state-action features ``phi(s, a)``).

    Column ``s * A + a`` is ``x(s, a)``, the row order of ``mdp.transitions``.

    Args:
        mdp: the model.

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.algorithms.linear_program import lpal_constraints
        >>> flow, features = lpal_constraints(ap.gridworld(size=8, macrocell_size=4))
        >>> flow.shape, features.shape, features.nnz
        ((64, 256), (4, 256), 256)
    """
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"mdp must be an ap.TabularMDP, got {type(mdp).__name__}")
    n_states, n_actions = mdp.n_states, mdp.n_actions
    n_pairs = n_states * n_actions
    summing = sp.csr_matrix(
        (
            np.ones(n_pairs),
            np.arange(n_pairs, dtype=np.int64),
            np.arange(0, n_pairs + 1, n_actions, dtype=np.int64),
        ),
        shape=(n_states, n_pairs),
    )
    flow = (summing - mdp.gamma * mdp.transitions.T).tocsr()
    features = sp.csr_matrix(mdp.features)
    # State-action features are already one row per (s, a); state features repeat per action.
    feature_block = (features.T if mdp.state_action_features else features.T @ summing).tocsr()
    return flow, feature_block


# Over 80 lines: a forty-line docstring and spelled-out options; the body is a dispatch.
def lpal(
    mdp: TabularMDP,
    mu_expert: npt.ArrayLike,
    *,
    method: LPMethod = "auto",
    tol: float = DEFAULT_LP_TOLERANCE,
    crossover: bool = True,
    time_limit: float | None = None,
    gap_tol: float | None = None,
    max_columns: int = DEFAULT_MAX_COLUMNS,
    callback: ColumnGenerationCallback | None = None,
) -> LPALResult:
    """Solve LPAL's linear program on ``mdp`` for ``mu_E`` (see the module docstring).

    Args:
        mdp: a :class:`~apprenticeship.TabularMDP` (features in ``[0, 1]``).
        mu_expert: ``mu_E``, length ``k``, in the units of ``mu`` (same ``gamma``).
        method: ``"auto"`` (default: ``"clarabel"`` above :data:`CLARABEL_MIN_PAIRS`
            state-action pairs when the ``lp`` extra is installed; otherwise ``"highs-ipm"`` up
            to :data:`FULL_LP_MAX_PAIRS` pairs and ``"column_generation"`` above),
            ``"highs-ipm"`` (interior point), ``"highs-ds"`` (dual simplex), ``"highs"``
            (HiGHS chooses), ``"clarabel"`` (Clarabel's interior point, the ``lp`` extra) or
            ``"column_generation"`` (Dantzig-Wolfe, see the module docstring).
        tol: HiGHS's primal and dual feasibility tolerance (and the interior-point optimality
            tolerance), in ``(0, 1e-3]``; Clarabel's feasibility and (absolute and relative)
            gap tolerance; for column generation, that of its master LP.
        crossover: for ``"highs-ipm"``, push the interior solution to a vertex (HiGHS's
            default: at most ``S + k`` non-zero ``x(s, a)``, so the policy randomises in at
            most about ``k`` states). ``False`` returns a point inside the optimal face (a
            stochastic policy, equally optimal), sometimes faster (``benchmarks/bench_lpal.py``).
            Clarabel has no crossover (its result is always such an interior point).
        time_limit: seconds HiGHS, Clarabel or the column-generation loop may spend; ``None`` for no
            limit.
        gap_tol: column generation stops once ``upper_bound - margin <= gap_tol`` (default
            :data:`DEFAULT_RELATIVE_GAP` ``/ (1 - gamma)``); ignored by the full LP.
        max_columns: column generation's cap on pricing steps.
        callback: column generation only: called after every pricing step with its
            :class:`~apprenticeship.algorithms.column_generation.ColumnGenerationStep`;
            returning ``True`` stops there (``status`` 1, as ``max_columns`` would).

    Returns:
        An :class:`LPALResult`.

    Raises:
        RuntimeError: when HiGHS or Clarabel stops without an optimal solution of the full
            LP (time or iteration limit, numerical trouble), naming its status. Column
            generation stopped by ``max_columns`` or ``time_limit`` returns its best mixture
            with ``status`` 1 and the certified gap instead.
        MissingExtraError: ``method="clarabel"`` without the ``lp`` extra (an
            :class:`ImportError` naming ``pip install 'apprenticeship[lp]'``).

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.algorithms.linear_program import lpal
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> expert = ap.policy_iteration(mdp, [0.7, 0.3, 0.0, 0.0]).policy
        >>> result = lpal(mdp, ap.feature_expectations(mdp, expert))
        >>> abs(result.margin) < 1e-6, round(float(result.occupancy.sum()), 6)
        (True, 10.0)
        >>> columns = lpal(mdp, ap.feature_expectations(mdp, expert), method="column_generation")
        >>> columns.upper_bound - columns.margin <= 1e-4 / (1 - mdp.gamma)
        True
    """
    expert = _check_arguments(mdp, mu_expert, method, tol, time_limit)
    if method == "auto":
        method = _auto_method(mdp.n_states * mdp.n_actions)
    if callback is not None and method != "column_generation":
        raise ValueError(
            f"callback follows column generation's pricing steps; method {method!r} solves "
            "the LP in one call: pass method='column_generation' or no callback"
        )
    if method == "column_generation":
        if gap_tol is None:
            gap_tol = DEFAULT_RELATIVE_GAP / (1.0 - mdp.gamma)
        if not (math.isfinite(gap_tol) and gap_tol > 0):
            raise ValueError(f"gap_tol must be a positive number or None, got {gap_tol}")
        max_columns = check_positive_int(max_columns, "max_columns")
        return _column_generation(mdp, expert, gap_tol, max_columns, tol, time_limit, callback)
    return _full_lp(mdp, expert, method, tol, crossover, time_limit)


def _full_lp(
    mdp: TabularMDP,
    expert: np.ndarray,
    method: str,
    tol: float,
    crossover: bool,
    time_limit: float | None,
) -> LPALResult:
    """The whole LP in one HiGHS or Clarabel call."""
    start = time.perf_counter()
    flow, feature_block = lpal_constraints(mdp)
    n_states, n_actions = mdp.n_states, mdp.n_actions
    n_pairs = n_states * n_actions
    n_features = mdp.n_features
    # Variables z = [x, B]. Flow: [E - gamma P^T, 0] z = D. Features: B - Phi^T E x <= -mu_E.
    equality = sp.hstack([flow, sp.csr_matrix((n_states, 1))], format="csc")
    inequality = sp.hstack([-feature_block, np.ones((n_features, 1))], format="csc")
    objective = np.zeros(n_pairs + 1)
    objective[-1] = -1.0  # maximise B
    program = FullProgram(equality, mdp.initial, inequality, -expert, objective)
    build_seconds = time.perf_counter() - start
    start = time.perf_counter()
    if method == "clarabel":
        solution = solve_with_clarabel(program, tol, time_limit)
    else:
        solution = solve_with_highs(program, method, tol, crossover, time_limit)
    solve_seconds = time.perf_counter() - start
    occupancy = np.maximum(solution.z[:n_pairs], 0.0)
    flow_residual = float(np.abs(flow @ occupancy - mdp.initial).max())
    table = occupancy.reshape(n_states, n_actions)
    mu = np.asarray(feature_block @ occupancy, dtype=np.float64).ravel()
    return LPALResult(
        policy=_policy_of(table),
        occupancy=table,
        margin=float(solution.z[-1]),
        feature_expectations=mu,
        mu_expert=expert,
        gamma=mdp.gamma,
        method=method,
        status=0,
        message=solution.message,
        solver_iterations=solution.iterations,
        solve_seconds=solve_seconds,
        build_seconds=build_seconds,
        flow_residual=flow_residual,
    )


def _column_generation(
    mdp: TabularMDP,
    expert: np.ndarray,
    gap_tol: float,
    max_columns: int,
    tol: float,
    time_limit: float | None,
    callback: ColumnGenerationCallback | None,
) -> LPALResult:
    """LPAL by column generation (:mod:`~apprenticeship.algorithms.column_generation`)."""
    start = time.perf_counter()
    flow, feature_block = lpal_constraints(mdp)
    build_seconds = time.perf_counter() - start
    outcome = generate_columns(mdp, expert, gap_tol, max_columns, tol, time_limit, callback)
    table = outcome.occupancy
    occupancy = table.ravel()
    mu = np.asarray(feature_block @ occupancy, dtype=np.float64).ravel()
    margin = float((mu - expert).min())
    return LPALResult(
        policy=_policy_of(table),
        occupancy=table,
        margin=margin,
        feature_expectations=mu,
        mu_expert=expert,
        gamma=mdp.gamma,
        method="column_generation",
        status=outcome.status,
        message=outcome.message,
        solver_iterations=outcome.n_columns,
        solve_seconds=outcome.solve_seconds,
        build_seconds=build_seconds,
        flow_residual=float(np.abs(flow @ occupancy - mdp.initial).max()),
        upper_bound=max(outcome.upper_bound, margin),
    )


def _auto_method(n_pairs: int) -> LPMethod:
    """``"auto"``'s choice for ``S A`` state-action pairs.

    ``"clarabel"`` above :data:`CLARABEL_MIN_PAIRS` when the ``lp`` extra is installed;
    otherwise ``"highs-ipm"`` up to :data:`FULL_LP_MAX_PAIRS` and ``"column_generation"`` above.
    """
    if n_pairs > CLARABEL_MIN_PAIRS and extra_available("clarabel"):
        return "clarabel"
    return "highs-ipm" if n_pairs <= FULL_LP_MAX_PAIRS else "column_generation"


def _check_arguments(
    mdp: TabularMDP,
    mu_expert: npt.ArrayLike,
    method: str,
    tol: float,
    time_limit: float | None,
) -> np.ndarray:
    """``mu_E`` as a float vector, once every argument of :func:`lpal` is checked."""
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"mdp must be an ap.TabularMDP, got {type(mdp).__name__}")
    expert = as_float_vector(mu_expert, "mu_expert", copy=True)
    largest = 1e6 / (1.0 - mdp.gamma)  # mu lies in [0, 1 / (1 - gamma)]
    if expert.size and float(np.abs(expert).max()) > largest:
        raise ValueError(
            f"mu_expert has an entry of magnitude {float(np.abs(expert).max()):.3g}, a million "
            f"times beyond the range [0, {1.0 / (1.0 - mdp.gamma):.6g}] of feature expectations "
            f"at gamma = {mdp.gamma}; compute mu_E with the MDP's features and gamma"
        )
    if expert.shape[0] != mdp.n_features:
        raise ValueError(
            f"mu_expert has {expert.shape[0]} features but the MDP has {mdp.n_features}"
        )
    if method not in ("auto", *FULL_LP_METHODS, "clarabel", "column_generation"):
        raise ValueError(
            f"method must be 'auto', 'highs-ipm', 'highs-ds', 'highs', 'clarabel' or "
            f"'column_generation', got {method!r}"
        )
    if not math.isfinite(tol) or not 0.0 < tol <= 1e-3:
        raise ValueError(f"tol must lie in (0, 1e-3], got {tol}")
    if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(
            f"time_limit must be a positive number of seconds or None, got {time_limit}"
        )
    return expert


def _policy_of(table: np.ndarray) -> TabularPolicy:
    """The policy of a state-action occupancy: ``x(s, a) / sum_a x(s, a)``.

    Uniform in states that are never visited.
    """
    n_states, n_actions = table.shape
    state_occupancy = table.sum(axis=1)
    probabilities = np.full((n_states, n_actions), 1.0 / n_actions)
    visited = state_occupancy > 0
    probabilities[visited] = table[visited] / state_occupancy[visited, None]
    return TabularPolicy(probabilities)
