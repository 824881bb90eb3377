"""The full LPAL linear program handed to one solver: HiGHS or Clarabel.

HiGHS runs through :func:`scipy.optimize.linprog`; Clarabel needs the ``lp`` extra.

:class:`FullProgram` is the LP over ``z = [x, B]`` that
:func:`~apprenticeship.algorithms.linear_program.lpal` builds; :func:`solve_with_highs` and
:func:`solve_with_clarabel` return its optimal ``z`` (:class:`FullSolution`) or raise a
``RuntimeError`` that names the solver's status and what to try.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeWarning, linprog

from apprenticeship._extras import require_extra


@dataclass(frozen=True)
class FullProgram:
    """The full LP over ``z = [x, B]``, as matrices any solver takes.

    Minimise ``objective . z`` subject to ``equality z = equality_rhs``,
    ``inequality z <= inequality_rhs`` and ``x >= 0``.
    """

    equality: sp.csc_matrix
    equality_rhs: np.ndarray
    inequality: sp.csc_matrix
    inequality_rhs: np.ndarray
    objective: np.ndarray


@dataclass(frozen=True)
class FullSolution:
    """An optimal ``z = [x, B]`` with the solver's message and iteration count."""

    z: np.ndarray
    message: str
    iterations: int


def solve_with_highs(
    program: FullProgram, method: str, tol: float, crossover: bool, time_limit: float | None
) -> FullSolution:
    """HiGHS through :func:`scipy.optimize.linprog`; ``RuntimeError`` unless optimal."""
    bounds = np.zeros((program.objective.shape[0], 2))
    bounds[:, 1] = np.inf
    bounds[-1] = (-np.inf, np.inf)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Unrecognized options", OptimizeWarning)
        solution = linprog(
            program.objective,
            A_ub=program.inequality,
            b_ub=program.inequality_rhs,
            A_eq=program.equality,
            b_eq=program.equality_rhs,
            bounds=bounds,
            method=method,
            options=highs_options(method, tol, crossover, time_limit),
        )
    if solution.status != 0 or solution.x is None:
        raise RuntimeError(
            f"HiGHS ({method}) did not solve the LPAL program: status {solution.status}, "
            f"{solution.message!r}; try method='highs-ds', a looser tol or a larger time_limit"
        )
    return FullSolution(
        z=np.asarray(solution.x, dtype=np.float64),
        message=str(solution.message),
        iterations=int(getattr(solution, "nit", 0) or 0),
    )


def solve_with_clarabel(program: FullProgram, tol: float, time_limit: float | None) -> FullSolution:
    """Solve with Clarabel's interior point (sparse LDL) on the conic form ``A z + s = b``.

    The flow rows lie in the zero cone, the feature rows and ``-x <= 0`` in the non-negative
    cone. Its feasibility and gap tolerances are ``tol``. ``RuntimeError`` unless Clarabel
    reports ``Solved``.
    """
    clarabel = require_extra("clarabel", "lpal(method='clarabel')")
    n_variables = program.objective.shape[0]
    n_pairs = n_variables - 1
    sign = sp.hstack([-sp.identity(n_pairs, format="csc"), sp.csc_matrix((n_pairs, 1))])
    constraints = sp.vstack([program.equality, program.inequality, sign], format="csc")
    rhs = np.concatenate([program.equality_rhs, program.inequality_rhs, np.zeros(n_pairs)])
    cones = [
        clarabel.ZeroConeT(program.equality.shape[0]),
        clarabel.NonnegativeConeT(program.inequality.shape[0] + n_pairs),
    ]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_feas = tol
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    if time_limit is not None:
        settings.time_limit = float(time_limit)
    no_quadratic_term = sp.csc_matrix((n_variables, n_variables))
    solver = clarabel.DefaultSolver(
        no_quadratic_term, program.objective, constraints, rhs, cones, settings
    )
    solution = solver.solve()
    status = str(solution.status)
    if solution.status != clarabel.SolverStatus.Solved:
        raise RuntimeError(
            f"Clarabel did not solve the LPAL program: status {status}; try a looser tol, a "
            f"larger time_limit or method='highs-ipm'"
        )
    return FullSolution(
        z=np.asarray(solution.x, dtype=np.float64),
        message=f"Clarabel: {status} after {solution.iterations} iterations",
        iterations=int(solution.iterations),
    )


def highs_options(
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
