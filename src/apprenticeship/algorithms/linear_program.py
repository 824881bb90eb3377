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

Solved with HiGHS through :func:`scipy.optimize.linprog`, by default its interior-point method
(``"highs-ipm"``, which ends with a crossover to a vertex); ``"highs-ds"`` (dual simplex) and
``"highs"`` (HiGHS chooses) are also accepted.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.optimize import OptimizeWarning, linprog

from apprenticeship._validation import as_float_vector, check_gamma
from apprenticeship.feature_expectations import DEFAULT_TOLERANCE, feature_expectations
from apprenticeship.mdp import TabularMDP
from apprenticeship.policies import TabularPolicy

#: The HiGHS methods :func:`lpal` accepts.
LPMethod = Literal["highs-ipm", "highs-ds", "highs"]

#: Default HiGHS primal and dual feasibility tolerance (HiGHS's own default is ``1e-7``).
DEFAULT_LP_TOLERANCE = 1e-9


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
        method: the HiGHS method used.
        status: ``scipy.optimize.linprog``'s status (0: optimal).
        message: the solver's message.
        solver_iterations: interior-point or simplex iterations.
        solve_seconds: time inside ``linprog``.
        build_seconds: time building the sparse constraint matrices.
        flow_residual: ``max_s |sum_a x(s, a) - gamma (P^T x)(s) - D(s)|`` of the returned ``x``.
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
        mu = as_float_vector(self.feature_expectations, "feature_expectations")
        expert = as_float_vector(self.mu_expert, "mu_expert", mu.shape[0])
        check_gamma(self.gamma)
        if not math.isfinite(self.margin):
            raise ValueError(f"margin must be finite, got {self.margin}")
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
    def worst_case_gap(self) -> float:
        """``min_i (mu_i - mu_E,i)`` from ``x``; equals :attr:`margin` within solver tolerance."""
        return float(self.gaps.min())

    def exact_feature_expectations(
        self, mdp: TabularMDP, *, tol: float = DEFAULT_TOLERANCE
    ) -> np.ndarray:
        """``mu(policy)`` re-computed by the sparse engine
        (:func:`~apprenticeship.feature_expectations`); it matches :attr:`feature_expectations`
        to the LP's feasibility tolerance divided by ``1 - gamma``.

        Args:
            mdp: the MDP the LP was solved on.
            tol: the engine's per-feature tolerance.
        """
        return feature_expectations(mdp, self.policy, tol=tol)

    def __repr__(self) -> str:
        return (
            f"LPALResult(margin={self.margin:.6g}, method={self.method!r}, status={self.status}, "
            f"solve_seconds={self.solve_seconds:.3g}, flow_residual={self.flow_residual:.2g})"
        )


def lpal_constraints(mdp: TabularMDP) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The sparse blocks of the LP: ``E - gamma P^T`` (``S x SA``) and ``Phi^T E`` (``k x SA``;
    ``Phi^T`` itself for state-action features ``phi(s, a)``).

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


# Over 80 lines: a thirty-line docstring and eleven spelled-out options; the body is about fifty.
def lpal(
    mdp: TabularMDP,
    mu_expert: npt.ArrayLike,
    *,
    method: LPMethod = "highs-ipm",
    tol: float = DEFAULT_LP_TOLERANCE,
    crossover: bool = True,
    time_limit: float | None = None,
) -> LPALResult:
    """Solve LPAL's linear program on ``mdp`` for ``mu_E`` (see the module docstring).

    Args:
        mdp: a :class:`~apprenticeship.TabularMDP` (features in ``[0, 1]``).
        mu_expert: ``mu_E``, length ``k``, in the units of ``mu`` (same ``gamma``).
        method: ``"highs-ipm"`` (interior point, default), ``"highs-ds"`` (dual simplex) or
            ``"highs"`` (HiGHS chooses).
        tol: HiGHS's primal and dual feasibility tolerance (and the interior-point optimality
            tolerance), in ``(0, 1e-3]``.
        crossover: for ``"highs-ipm"``, push the interior solution to a vertex (HiGHS's
            default: at most ``S + k`` non-zero ``x(s, a)``, so the policy randomises in at
            most about ``k`` states). ``False`` returns a point inside the optimal face (a
            stochastic policy, equally optimal), sometimes faster (``benchmarks/bench_lpal.py``).
        time_limit: seconds HiGHS may spend; ``None`` for no limit.

    Returns:
        An :class:`LPALResult`.

    Raises:
        RuntimeError: when HiGHS stops without an optimal solution (time or iteration limit,
            numerical trouble), naming its status and message.

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.algorithms.linear_program import lpal
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> expert = ap.policy_iteration(mdp, [0.7, 0.3, 0.0, 0.0]).policy
        >>> result = lpal(mdp, ap.feature_expectations(mdp, expert))
        >>> abs(result.margin) < 1e-6, round(float(result.occupancy.sum()), 6)
        (True, 10.0)
    """
    expert = _check_arguments(mdp, mu_expert, method, tol, time_limit)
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
    bounds = np.zeros((n_pairs + 1, 2))
    bounds[:, 1] = np.inf
    bounds[-1] = (-np.inf, np.inf)
    options = _highs_options(method, tol, crossover, time_limit)
    build_seconds = time.perf_counter() - start
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Unrecognized options", OptimizeWarning)
        solution = linprog(
            objective,
            A_ub=inequality,
            b_ub=-expert,
            A_eq=equality,
            b_eq=mdp.initial,
            bounds=bounds,
            method=method,
            options=options,
        )
    solve_seconds = time.perf_counter() - start
    if solution.status != 0 or solution.x is None:
        raise RuntimeError(
            f"HiGHS ({method}) did not solve the LPAL program: status {solution.status}, "
            f"{solution.message!r}; try method='highs-ds', a looser tol or a larger time_limit"
        )
    occupancy = np.maximum(np.asarray(solution.x[:n_pairs], dtype=np.float64), 0.0)
    margin = float(solution.x[-1])
    flow_residual = float(np.abs(flow @ occupancy - mdp.initial).max())
    table = occupancy.reshape(n_states, n_actions)
    mu = np.asarray(feature_block @ occupancy, dtype=np.float64).ravel()
    return LPALResult(
        policy=_policy_of(table),
        occupancy=table,
        margin=margin,
        feature_expectations=mu,
        mu_expert=expert,
        gamma=mdp.gamma,
        method=method,
        status=int(solution.status),
        message=str(solution.message),
        solver_iterations=int(getattr(solution, "nit", 0) or 0),
        solve_seconds=solve_seconds,
        build_seconds=build_seconds,
        flow_residual=flow_residual,
    )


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
    expert = as_float_vector(mu_expert, "mu_expert")
    if expert.shape[0] != mdp.n_features:
        raise ValueError(
            f"mu_expert has {expert.shape[0]} features but the MDP has {mdp.n_features}"
        )
    if method not in ("highs-ipm", "highs-ds", "highs"):
        raise ValueError(f"method must be 'highs-ipm', 'highs-ds' or 'highs', got {method!r}")
    if not math.isfinite(tol) or not 0.0 < tol <= 1e-3:
        raise ValueError(f"tol must lie in (0, 1e-3], got {tol}")
    if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(
            f"time_limit must be a positive number of seconds or None, got {time_limit}"
        )
    return expert


def _highs_options(
    method: str, tol: float, crossover: bool, time_limit: float | None
) -> dict[str, float | str]:
    """The options :func:`scipy.optimize.linprog` passes on to HiGHS."""
    options: dict[str, float | str] = {
        "primal_feasibility_tolerance": tol,
        "dual_feasibility_tolerance": tol,
    }
    if method == "highs-ipm":
        options["ipm_optimality_tolerance"] = tol
        if not crossover:
            options["run_crossover"] = "off"  # a HiGHS option linprog passes on verbatim
    if time_limit is not None:
        options["time_limit"] = float(time_limit)
    return options


def _policy_of(table: np.ndarray) -> TabularPolicy:
    """The policy of a state-action occupancy ``x(s, a)``: ``x(s, a) / sum_a x(s, a)``, uniform
    in states that are never visited."""
    n_states, n_actions = table.shape
    state_occupancy = table.sum(axis=1)
    probabilities = np.full((n_states, n_actions), 1.0 / n_actions)
    visited = state_occupancy > 0
    probabilities[visited] = table[visited] / state_occupancy[visited, None]
    return TabularPolicy(probabilities)
