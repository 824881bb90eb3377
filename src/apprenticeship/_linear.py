"""Sparse solves of the discounted linear systems behind exact evaluation.

Both exact policy evaluation, ``(I - gamma P_pi) V = R``, and the discounted occupancy measure,
``(I - gamma P_pi^T) d = D``, are systems ``(I - gamma M) x = b`` with a row-stochastic ``M``.

* Up to :data:`DIRECT_SOLVER_MAX_STATES` states they are factorised with SuperLU
  (``scipy.sparse.linalg.splu``, COLAMD ordering): exact to round-off.
* Above, the fill-in of a direct factorisation grows too fast (a 512 x 512 gridworld already
  needs gigabytes), and Krylov methods (BiCGSTAB, GMRES) stall or break down on these strongly
  non-normal systems, so the fixed point ``x <- b + gamma M x`` is iterated. Because ``gamma M``
  is a ``gamma``-contraction (sup norm for ``M``, l1 norm for ``M^T``), the a-posteriori bound
  ``||x - x_n|| <= gamma / (1 - gamma) ||x_n - x_{n-1}||`` is rigorous, and iteration stops once
  it is below the requested tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

#: Largest state count solved with a direct sparse LU factorisation under ``method="auto"``.
DIRECT_SOLVER_MAX_STATES = 100_000

#: Cap on fixed-point iterations (enough for tolerance 1e-14 at gamma = 0.999).
MAX_FIXED_POINT_ITERATIONS = 100_000

SolveMethod = Literal["auto", "direct", "iterative"]


@dataclass(frozen=True)
class DiscountedSolve:
    """A solution ``x`` with the method used, its iteration count and its error bound."""

    x: np.ndarray
    method: str
    iterations: int
    error_bound: float


class DiscountedSystem:
    """``(I - gamma M)`` for one row-stochastic ``M``, solvable for many right-hand sides.

    With the direct method the LU factorisation is computed once, on first use, and serves
    both ``(I - gamma M) x = b`` and the transposed system (SuperLU's ``trans="T"``): so one
    factorisation gives a policy's values for any reward *and* its occupancy measure.
    """

    def __init__(self, matrix: sp.csr_matrix, gamma: float, method: SolveMethod = "auto") -> None:
        if method == "auto":
            method = "direct" if matrix.shape[0] <= DIRECT_SOLVER_MAX_STATES else "iterative"
        if method not in ("direct", "iterative"):
            raise ValueError(f"method must be 'auto', 'direct' or 'iterative', got {method!r}")
        self.matrix = matrix
        self.gamma = gamma
        self.method = method
        self._factor: Any = None

    def solve(
        self,
        rhs: np.ndarray,
        *,
        transpose: bool = False,
        tol: float = 1e-10,
        x0: np.ndarray | None = None,
    ) -> DiscountedSolve:
        """Solve the system (or its transpose); ``tol`` applies to the iterative method only."""
        if self.method == "direct":
            if self._factor is None:
                from scipy.sparse.linalg import splu  # imported here: it is slow to import

                n_states = self.matrix.shape[0]
                system = sp.identity(n_states, format="csc") - self.gamma * self.matrix.tocsc()
                self._factor = splu(system, permc_spec="COLAMD")
            rhs = np.ascontiguousarray(rhs, dtype=np.float64)
            x = self._factor.solve(rhs, trans="T" if transpose else "N")
            return DiscountedSolve(np.asarray(x), "direct", 1, 0.0)
        return _fixed_point(self.matrix, rhs, self.gamma, transpose=transpose, tol=tol, x0=x0)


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
    (``transpose=True``) when the iterative method is used; the direct method is exact to
    round-off and reports a bound of 0.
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
    for iteration in range(1, MAX_FIXED_POINT_ITERATIONS + 1):
        updated = rhs + gamma * (operator @ x)
        change = updated - x
        step = float(np.abs(change).sum() if transpose else np.abs(change).max())
        x = updated
        bound = factor_bound * step
        if bound <= tol:
            return DiscountedSolve(x, "iterative", iteration, bound)
    return DiscountedSolve(x, "iterative", MAX_FIXED_POINT_ITERATIONS, bound)
