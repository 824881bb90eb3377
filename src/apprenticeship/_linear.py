"""Sparse solves of the discounted linear systems behind exact evaluation.

Both exact policy evaluation, ``(I - gamma P_pi) V = R``, and the discounted occupancy measure,
``(I - gamma P_pi^T) d = D``, are systems ``(I - gamma M) x = b`` with a row-stochastic ``M``.

Solvers (``method``), and what ``"auto"`` picks by the state count ``S`` (timings and memory in
``docs/performance.md``):

* ``"direct"``: SuperLU (``scipy.sparse.linalg.splu``), exact to round-off. Up to
  :data:`COLAMD_MAX_STATES` states with the COLAMD column ordering (the results of earlier
  releases, bit for bit), above with the minimum-degree ordering of ``A^T + A``
  (``MMD_AT_PLUS_A``), which halves the fill of the gridworld systems and is 1.3-2x faster.
  ``"auto"`` uses it up to :data:`DIRECT_SOLVER_MAX_STATES` states (a 512 x 512 gridworld
  factorises in ~0.6 GB).
* ``"pardiso"``: Intel MKL PARDISO through ``pypardiso`` (the optional extra
  ``apprenticeship[fast]``), exact to round-off. ``"auto"`` uses it above
  :data:`DIRECT_SOLVER_MAX_STATES` states when it is installed.
* ``"iterative"``: the fixed point ``x <- b + gamma M x``, what ``"auto"`` uses above
  :data:`DIRECT_SOLVER_MAX_STATES` states without PARDISO (SuperLU's fill there passes 2 GB,
  and Krylov methods stall or break down on these strongly non-normal systems). Because
  ``gamma M`` is a ``gamma``-contraction (sup norm for ``M``, l1 norm for ``M^T``), the
  a-posteriori bound ``||x - x_n|| <= gamma / (1 - gamma) ||x_n - x_{n-1}||`` is rigorous, and
  iteration stops once it is below the requested tolerance. The same contraction gives the
  iteration cap: the bound shrinks by ``gamma`` per iteration, so from its first value ``b_1``
  it must reach ``tol`` within ``1 + log(tol / b_1) / log(gamma)`` iterations
  (:func:`fixed_point_iteration_cap`). Only round-off can keep it above ``tol`` (a ``tol``
  below the precision of doubles), and then :class:`SolverConvergenceError` is raised rather
  than returning a result that misses the requested tolerance.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

#: Largest state count solved with SuperLU under ``method="auto"`` (about 550 x 550 cells).
DIRECT_SOLVER_MAX_STATES = 300_000

#: Largest state count factorised with the COLAMD ordering; larger ones use ``MMD_AT_PLUS_A``.
COLAMD_MAX_STATES = 20_000

#: Extra fixed-point iterations allowed past the contraction's count, for round-off.
FIXED_POINT_SLACK = 0.1

SolveMethod = Literal["auto", "direct", "iterative", "pardiso"]

_METHODS = ("direct", "iterative", "pardiso")


class SolverConvergenceError(RuntimeError):
    """The fixed-point solver could not reach the requested tolerance (round-off floor)."""


@dataclass(frozen=True)
class DiscountedSolve:
    """A solution ``x`` with the method used, its iteration count and its error bound."""

    x: np.ndarray
    method: str
    iterations: int
    error_bound: float


def pardiso_available() -> bool:
    """Whether the optional PARDISO backend (``pip install apprenticeship[fast]``) is installed."""
    return importlib.util.find_spec("pypardiso") is not None


def auto_method(n_states: int) -> str:
    """The solver ``method="auto"`` uses for ``n_states`` states (see the module docstring)."""
    if n_states <= DIRECT_SOLVER_MAX_STATES:
        return "direct"
    return "pardiso" if pardiso_available() else "iterative"


def fixed_point_iteration_cap(gamma: float, first_bound: float, tol: float) -> int:
    """Iterations within which the fixed point's error bound must fall from ``first_bound`` to
    ``tol`` at contraction rate ``gamma``, plus :data:`FIXED_POINT_SLACK` for round-off.

    Example:
        >>> from apprenticeship._linear import fixed_point_iteration_cap
        >>> fixed_point_iteration_cap(0.5, 1.0, 1e-3)  # 1 + ceil(log2(1000)) = 11, plus 10%
        13
    """
    if first_bound <= tol or gamma == 0.0:
        return 1
    needed = 1 + math.ceil(math.log(tol / first_bound) / math.log(gamma))
    return needed + math.ceil(FIXED_POINT_SLACK * needed)


class DiscountedSystem:
    """``(I - gamma M)`` for one row-stochastic ``M``, solvable for many right-hand sides.

    With a direct method the factorisation is computed once, on first use. SuperLU's factor
    serves both ``(I - gamma M) x = b`` and the transposed system (``trans="T"``): so one
    factorisation gives a policy's values for any reward *and* its occupancy measure.
    PARDISO factorises one direction at a time (see :meth:`_pardiso_solve`).
    """

    def __init__(self, matrix: sp.csr_matrix, gamma: float, method: SolveMethod = "auto") -> None:
        if method == "auto":
            method = auto_method(matrix.shape[0])  # type: ignore[assignment]
        if method not in _METHODS:
            raise ValueError(
                f"method must be 'auto', 'direct', 'iterative' or 'pardiso', got {method!r}"
            )
        if method == "pardiso" and not pardiso_available():
            raise ValueError(
                "method='pardiso' needs the optional PARDISO backend: "
                "pip install 'apprenticeship[fast]' (pypardiso), or use method='direct'"
            )
        self.matrix = matrix
        self.gamma = gamma
        self.method = method
        self._factor: Any = None
        self._pardiso: dict[bool, tuple[Any, sp.csr_matrix]] = {}

    def solve(
        self,
        rhs: np.ndarray,
        *,
        transpose: bool = False,
        tol: float = 1e-10,
        x0: np.ndarray | None = None,
    ) -> DiscountedSolve:
        """Solve the system (or its transpose); ``tol`` applies to the iterative method only.

        Raises:
            SolverConvergenceError: the iterative method cannot reach ``tol`` (round-off).
        """
        if self.method == "iterative":
            return _fixed_point(self.matrix, rhs, self.gamma, transpose=transpose, tol=tol, x0=x0)
        rhs = np.ascontiguousarray(rhs, dtype=np.float64)
        if self.method == "pardiso":
            return DiscountedSolve(self._pardiso_solve(rhs, transpose), "pardiso", 1, 0.0)
        if self._factor is None:
            from scipy.sparse.linalg import splu  # imported here: it is slow to import

            n_states = self.matrix.shape[0]
            system = sp.identity(n_states, format="csc") - self.gamma * self.matrix.tocsc()
            ordering = "COLAMD" if n_states <= COLAMD_MAX_STATES else "MMD_AT_PLUS_A"
            self._factor = splu(system, permc_spec=ordering)
        x = self._factor.solve(rhs, trans="T" if transpose else "N")
        return DiscountedSolve(np.asarray(x), "direct", 1, 0.0)

    def _pardiso_solve(self, rhs: np.ndarray, transpose: bool) -> np.ndarray:
        """PARDISO's solve of ``I - gamma M`` (or its transpose), factorised on first use.

        One factorisation is held at a time: asking for the other direction frees it first, so
        a system used both ways (the tabular inner loop) never holds two large factors.
        """
        held = self._pardiso.get(transpose)
        if held is None:
            import pypardiso  # the optional extra

            for solver, _ in self._pardiso.values():
                solver.free_memory(everything=True)
            self._pardiso.clear()
            operator = self.matrix.T if transpose else self.matrix
            n_states = self.matrix.shape[0]
            system = sp.csr_matrix(sp.identity(n_states, format="csr") - self.gamma * operator)
            solver = pypardiso.PyPardisoSolver()
            solver.factorize(system)
            held = self._pardiso[transpose] = (solver, system)
        solver, system = held
        return np.asarray(solver.solve(system, rhs), dtype=np.float64)


def solve_discounted(
    matrix: sp.csr_matrix,
    rhs: np.ndarray,
    gamma: float,
    *,
    transpose: bool = False,
    tol: float = 1e-10,
    method: SolveMethod = "auto",
    x0: np.ndarray | None = None,
) -> DiscountedSolve:
    """Solve ``(I - gamma M) x = rhs`` (``M^T`` if ``transpose``) for a row-stochastic ``M``.

    ``tol`` bounds the error of ``x`` in the sup norm (``transpose=False``) or the l1 norm
    (``transpose=True``) when the iterative method is used; the direct methods are exact to
    round-off and report a bound of 0.

    Raises:
        SolverConvergenceError: the iterative method cannot reach ``tol`` (round-off).
    """
    system = DiscountedSystem(matrix, gamma, method)
    return system.solve(rhs, transpose=transpose, tol=tol, x0=x0)


def _fixed_point(
    matrix: sp.csr_matrix,
    rhs: np.ndarray,
    gamma: float,
    *,
    transpose: bool,
    tol: float,
    x0: np.ndarray | None,
) -> DiscountedSolve:
    """Iterate ``x <- rhs + gamma M x`` until the a-posteriori error bound is below ``tol``."""
    operator = matrix.T.tocsr() if transpose else matrix
    x = np.array(rhs if x0 is None else x0, dtype=np.float64)
    factor_bound = gamma / (1.0 - gamma) if gamma > 0 else 0.0
    bound = np.inf
    cap = 1
    iteration = 0
    while iteration < cap:
        iteration += 1
        updated = rhs + gamma * (operator @ x)
        change = updated - x
        step = float(np.abs(change).sum() if transpose else np.abs(change).max())
        x = updated
        bound = factor_bound * step
        if bound <= tol:
            return DiscountedSolve(x, "iterative", iteration, bound)
        if iteration == 1:
            cap = fixed_point_iteration_cap(gamma, bound, tol) if np.isfinite(bound) else 1
    raise SolverConvergenceError(
        f"the fixed-point solve stopped at an error bound of {bound:.3g} after {iteration} "
        f"iterations, above tol={tol:.3g} (gamma={gamma}): round-off limits its accuracy; "
        "ask for a larger tol or use method='direct'"
    )
