"""Sparse solves of the discounted linear systems behind exact evaluation.

Both exact policy evaluation, ``(I - gamma P_pi) V = R``, and the discounted occupancy measure,
``(I - gamma P_pi^T) d = D``, are systems ``(I - gamma M) x = b`` with a row-stochastic ``M``.

Solvers (``method``), and what ``"auto"`` picks by the state count ``S`` (timings and memory in
``docs/performance.md``):

* ``"direct"``: SuperLU (``scipy.sparse.linalg.splu``), exact to round-off. Up to
  :data:`COLAMD_MAX_STATES` states with the COLAMD column ordering (the results of earlier
  releases, bit for bit, on small models), above with the minimum-degree ordering of
  ``A^T + A`` (``MMD_AT_PLUS_A``), which halves the fill of the gridworld systems and is
  faster from 32 x 32 cells up, and without row pivoting (diagonal pivots in SuperLU's
  symmetric mode). ``I - gamma M`` is strictly diagonally dominant by rows (its
  diagonal ``1 - gamma M_ss`` exceeds ``gamma sum_{t != s} M_st``), so elimination in any
  symmetric order is stable without pivoting (the growth factor is at most 2); partial
  pivoting adds nothing but fill, and on some policies a lot of it (a gridworld under
  uniformly random actions per cell: ``docs/performance.md``).
  ``"auto"`` uses it up to :data:`DIRECT_SOLVER_MAX_STATES` states.
* ``"pardiso"``: Intel MKL PARDISO through ``pypardiso`` (the optional extra
  ``apprenticeship[fast]``), exact to round-off. ``"auto"`` uses it above
  :data:`DIRECT_SOLVER_MAX_STATES` states when it is installed. One factor
  (:class:`PardisoFactor`) serves both the system and its transpose, and a matrix with the
  same sparsity pattern is refactorised without a new symbolic analysis. A chain of systems
  that share one factor (``DiscountedSystem(..., factor=)``: an outer loop's successive
  policies, whose matrices share the dynamics' pattern) is solved with PARDISO by ``"auto"``
  from :data:`PARDISO_CHAIN_MIN_STATES` states, where one analysis serves the whole chain
  and each policy costs a numeric factorisation only.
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
  than returning a result that misses the requested tolerance. Each iteration is one pass of
  the sparse kernel (:func:`add_product`); the bound is checked on a schedule that the same
  contraction fixes (see :func:`_fixed_point`), not at every iteration.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import math
import os
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from apprenticeship._floating_point import subnormals_flushed
from apprenticeship.errors import SolverConvergenceError

try:  # scipy's compiled CSR kernel: ``y += A x`` in one pass, without ``A @ x``'s dispatch
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a scipy that moved its private kernels
    _csr_matvec = None

#: Largest state count solved with SuperLU under ``method="auto"`` (about 550 x 550 cells).
DIRECT_SOLVER_MAX_STATES = 300_000

#: Smallest state count at which ``"auto"`` solves a chain of systems sharing one
#: :class:`PardisoFactor` (an outer loop's policies, the soft planner's held factors) with
#: PARDISO, when it is installed: with the symbolic analysis kept, a refactorisation is faster
#: than SuperLU's from 128 x 128 gridworld cells up, for solves at most a little slower; at
#: 64 x 64 the two are even (timings: ``docs/performance.md``).
PARDISO_CHAIN_MIN_STATES = 10_000

#: Smallest state count whose factorisations and solves run with subnormal numbers flushed to
#: zero (:mod:`apprenticeship._floating_point`): subnormal factor entries need long paths (a
#: 1,024 x 1,024 gridworld's planned policy has them, 256 x 256 not yet), and setting the modes
#: has a fixed cost per call, large next to the solves of small models.
FLUSH_MIN_STATES = 10_000

#: Largest state count factorised with the COLAMD ordering; larger ones use ``MMD_AT_PLUS_A``.
COLAMD_MAX_STATES = 1_000

#: Extra fixed-point iterations allowed past the contraction's count, for round-off.
FIXED_POINT_SLACK = 0.1

#: PARDISO's settings (``iparm``, 1-based) for the discounted systems, which are strictly
#: diagonally dominant by rows (``I - gamma M``, ``M`` row-stochastic), so no pivot is ever
#: perturbed: user values (1), nested-dissection ordering from METIS (2), no iterative
#: refinement (8: MKL's default runs two steps per solve, which multiplies a solve's cost for a
#: residual hardly smaller), the nonsymmetric pivot threshold 1e-13 (10), no scaling and no
#: weighted matching (11, 13: both serve matrices far from diagonal dominance), and sequential
#: forward and backward substitution (25): the threaded one differs from run to run in the last
#: bits, and so would every MaxEnt fit; sequential, a solve repeats bit for bit at a little more
#: cost (MKL's reproducibility mode, ``iparm[34]``, also repeats but makes solves several times
#: slower). The factorisation algorithm (24) is chosen per factor (:class:`PardisoFactor`'s
#: ``two_level``). Timings: ``docs/performance.md``.
PARDISO_SETTINGS = {1: 1, 2: 2, 8: 0, 10: 13, 11: 0, 13: 0, 25: 1}

#: ``iparm[24]`` of a :class:`PardisoFactor` with ``two_level=True``: MKL's two-level parallel
#: factorisation. On a gridworld's ``I - gamma P_pi`` it factorises faster than the classic
#: algorithm from 256 x 256 cells up, with results repeating bit for bit, but its solves are
#: slower (timings: ``docs/performance.md``): it serves factors solved a few times each (a
#: policy's values and occupancy), the classic one factors solved many times (the soft
#: planner's chord steps). MKL's "improved" two-level variant (10) is not used: it crashed (a
#: segmentation fault in a solve) once torch had been imported in the process.
PARDISO_TWO_LEVEL = 1

SolveMethod = Literal["auto", "direct", "iterative", "pardiso"]

_METHODS = ("direct", "iterative", "pardiso")


@dataclass(frozen=True)
class DiscountedSolve:
    """A solution ``x`` with the method used, its iteration count and its error bound."""

    x: np.ndarray
    method: str
    iterations: int
    error_bound: float


def add_product(matrix: sp.csr_matrix, x: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out += matrix @ x`` in place and in one pass; returns ``out``.

    The loops' hot spot (Bellman backups, evaluation sweeps, fixed-point solves): ``out`` starts
    as the reward (or right-hand side), so ``R + M x`` costs one kernel call and no temporary.
    ``matrix`` is a float64 CSR matrix and ``x``, ``out`` are contiguous float64 vectors of its
    column and row counts (unchecked: this is an internal kernel). scipy's own compiled kernel
    is called directly, which saves ``@``'s argument checks and the zeroed result array (a
    third of a policy sweep's time at 16,384 states); without it, ``out += matrix @ x``.

    Example:
        >>> import numpy as np, scipy.sparse as sp
        >>> from apprenticeship._linear import add_product
        >>> add_product(sp.csr_matrix([[0.0, 2.0], [1.0, 0.0]]), np.array([1.0, 3.0]), np.ones(2))
        array([7., 2.])
    """
    if _csr_matvec is None:  # pragma: no cover - see the import
        out += matrix @ x
        return out
    n_rows, n_columns = matrix.shape
    _csr_matvec(n_rows, n_columns, matrix.indptr, matrix.indices, matrix.data, x, out)
    return out


def pardiso_available() -> bool:
    """Whether the optional PARDISO backend (``pip install apprenticeship[fast]``) is installed."""
    return importlib.util.find_spec("pypardiso") is not None


def auto_method(n_states: int, *, chained: bool = False) -> str:
    """The solver ``method="auto"`` uses for ``n_states`` states (see the module docstring).

    ``chained``: the system shares a :class:`PardisoFactor` with others.
    """
    if chained and n_states >= PARDISO_CHAIN_MIN_STATES and pardiso_available():
        return "pardiso"
    if n_states <= DIRECT_SOLVER_MAX_STATES:
        return "direct"
    return "pardiso" if pardiso_available() else "iterative"


def fixed_point_iteration_cap(gamma: float, first_bound: float, tol: float) -> int:
    """Iterations within which the fixed point's error bound must reach ``tol``.

    The bound falls from ``first_bound`` at contraction rate ``gamma``;
    :data:`FIXED_POINT_SLACK` iterations are added for round-off.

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
    factorisation gives a policy's values for any reward *and* its occupancy measure; so does
    PARDISO's (:class:`PardisoFactor`, which ``factor`` may pass in to reuse its symbolic
    analysis for a matrix of the same sparsity pattern).
    """

    def __init__(
        self,
        matrix: sp.csr_matrix,
        gamma: float,
        method: SolveMethod = "auto",
        *,
        factor: PardisoFactor | None = None,
    ) -> None:
        if method == "auto":
            chained = factor is not None
            method = auto_method(matrix.shape[0], chained=chained)  # type: ignore[assignment]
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
        self._pardiso = factor
        self._pardiso_system: sp.csr_matrix | None = None  # what the factor holds for us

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
            with subnormals_flushed(when=n_states >= FLUSH_MIN_STATES):
                if n_states <= COLAMD_MAX_STATES:
                    self._factor = splu(system, permc_spec="COLAMD")
                else:  # diagonal pivots in the fill-reducing order (the module docstring: why)
                    self._factor = splu(
                        system,
                        permc_spec="MMD_AT_PLUS_A",
                        diag_pivot_thresh=0.0,
                        options={"SymmetricMode": True},
                    )
        with subnormals_flushed(when=self.matrix.shape[0] >= FLUSH_MIN_STATES):
            x = self._factor.solve(rhs, trans="T" if transpose else "N")
        return DiscountedSolve(np.asarray(x), "direct", 1, 0.0)

    def _pardiso_solve(self, rhs: np.ndarray, transpose: bool) -> np.ndarray:
        """PARDISO's solve of ``I - gamma M`` (or its transpose), factorised on first use."""
        if self._pardiso is None:
            self._pardiso = PardisoFactor()
        if self._pardiso_system is None or self._pardiso.matrix is not self._pardiso_system:
            n_states = self.matrix.shape[0]
            system = sp.csr_matrix(sp.identity(n_states, format="csr") - self.gamma * self.matrix)
            self._pardiso.factorise(system)
            self._pardiso_system = self._pardiso.matrix
        return self._pardiso.solve(rhs, transpose=transpose)


class PardisoFactor:
    """PARDISO's LU factor of a diagonally dominant sparse matrix.

    For solves with it and with its transpose.

    :meth:`factorise` runs PARDISO's symbolic analysis (ordering and fill pattern) only when
    the sparsity pattern differs from the last matrix's, and its numeric factorisation every
    time, in the same memory: the soft planner refactorises ``I - gamma M_pi`` for policy after
    policy, whose pattern stays that of the dynamics. Transposed solves use the same factor
    (PARDISO's ``iparm[12] = 2``). Settings: :data:`PARDISO_SETTINGS`. MKL's memory is freed
    when the object is collected (or by :meth:`free`). ``two_level`` picks MKL's two-level
    parallel factorisation (:data:`PARDISO_TWO_LEVEL`: faster factorisations, slower solves)
    over the classic one.

    Example:
        >>> import numpy as np, scipy.sparse as sp
        >>> from apprenticeship._linear import PardisoFactor
        >>> factor = PardisoFactor()
        >>> factor.factorise(sp.csr_matrix([[2.0, 1.0], [0.0, 4.0]]))
        >>> factor.solve(np.array([3.0, 4.0])), factor.solve(np.array([2.0, 5.0]), transpose=True)
        (array([1., 1.]), array([1., 1.]))
    """

    def __init__(self, *, two_level: bool = True) -> None:
        self.two_level = two_level
        self._solver: Any = None
        self._matrix: sp.csr_matrix | None = None
        self._release: weakref.finalize[[Any], PardisoFactor] | None = None
        self.analyses = 0

    def factorise(self, matrix: sp.csr_matrix) -> None:
        """Factorise ``matrix`` (float64 CSR), reusing the analysis of an equal pattern."""
        matrix = sp.csr_matrix(matrix, dtype=np.float64)
        matrix.sort_indices()
        previous = self._matrix
        self._matrix = None  # unusable until the new factorisation succeeds
        same_pattern = (
            previous is not None
            and np.array_equal(previous.indptr, matrix.indptr)
            and np.array_equal(previous.indices, matrix.indices)
        )
        if self._solver is None or not same_pattern:
            self.free()
            solver = _import_pypardiso().PyPardisoSolver()
            for index, value in PARDISO_SETTINGS.items():
                solver.set_iparm(index, value)
            solver.set_iparm(24, PARDISO_TWO_LEVEL if self.two_level else 0)
            self._release = weakref.finalize(self, _free_pardiso, solver)
            self._solver = solver
            self._run(11, matrix, np.zeros(matrix.shape[0]))
            self.analyses += 1
        self._run(22, matrix, np.zeros(matrix.shape[0]))
        perturbed = int(self._solver.get_iparm(14))
        if perturbed:
            raise ValueError(
                f"PARDISO perturbed {perturbed} pivot(s): the matrix is too far from diagonal "
                "dominance for PardisoFactor's settings (no pivoting, no refinement); factorise "
                "it with scipy.sparse.linalg.splu instead"
            )
        self._matrix = matrix

    @property
    def matrix(self) -> sp.csr_matrix | None:
        """The matrix now factorised (None before :meth:`factorise` or after :meth:`free`)."""
        return self._matrix

    def solve(self, rhs: np.ndarray, *, transpose: bool = False) -> np.ndarray:
        """``matrix^-1 rhs`` (``matrix^-T rhs`` if ``transpose``) with the held factor."""
        if self._matrix is None:
            raise RuntimeError("PardisoFactor.solve needs a factorise() first")
        self._solver.set_iparm(12, 2 if transpose else 0)
        rhs = np.ascontiguousarray(rhs, dtype=np.float64)
        return np.asarray(self._run(33, self._matrix, rhs), dtype=np.float64)

    def free(self) -> None:
        """Release MKL's memory for this factor (a later :meth:`factorise` starts afresh)."""
        if self._release is not None:
            self._release()
        self._solver = None
        self._matrix = None
        self._release = None

    def _run(self, phase: int, matrix: sp.csr_matrix, rhs: np.ndarray) -> Any:
        # pypardiso's public solve() always runs analysis and factorisation together (phase
        # 13) for a matrix it has not seen; its phase-by-phase call is what keeps the analysis.
        # Subnormal numbers flushed: the factors of near-deterministic policies' systems hold
        # them, and they made factorisations ~3x slower (apprenticeship._floating_point).
        self._solver.set_phase(phase)
        with subnormals_flushed(when=matrix.shape[0] >= FLUSH_MIN_STATES):
            return self._solver._call_pardiso(matrix, rhs)


def _free_pardiso(solver: Any) -> None:
    solver.free_memory(everything=True)


def _import_pypardiso() -> Any:
    """``import pypardiso`` (the optional extra), pointing it at MKL's runtime library first.

    pypardiso builds a solver at import and, unless ``PYPARDISO_MKL_RT`` names the library or
    the loader's search path has it, finds ``mkl_rt`` by a recursive glob over the whole
    environment: seconds in an environment with large packages. The ``mkl`` wheel's own file
    list names the library, so ``PYPARDISO_MKL_RT`` is set from it when not set already.
    """
    if "PYPARDISO_MKL_RT" not in os.environ:
        library = _mkl_runtime_library()
        if library is not None:
            os.environ["PYPARDISO_MKL_RT"] = library
    import pypardiso

    return pypardiso


def _mkl_runtime_library() -> str | None:
    """The path of ``libmkl_rt`` as installed by the ``mkl`` distribution, if any."""
    try:
        files = importlib.metadata.files("mkl") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.name.startswith(("libmkl_rt.so", "libmkl_rt.dylib", "mkl_rt")):
            path = Path(str(file.locate())).resolve()
            if path.is_file():
                return str(path)
    return None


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
    """Iterate ``x <- rhs + gamma M x`` until the a-posteriori error bound is below ``tol``.

    Each iteration is one kernel pass into a buffer that starts as ``rhs``, with ``gamma``
    folded into a copy of ``M``'s values. The bound is not evaluated at every iteration: it
    falls by at least ``gamma`` per iteration, so after a check at bound ``b`` it cannot reach
    ``tol`` within fewer than ``r = log(tol / b) / log(gamma)`` further iterations at the
    contraction's worst rate; the next check comes after half of ``r`` (at least one), which
    stops at most a few iterations late when the bound falls at the rate ``gamma`` itself
    (occupancy measures do) and never past the contraction's count.
    """
    operator = scaled_csr((matrix.T if transpose else matrix).tocsr(), gamma)
    rhs = np.ascontiguousarray(rhs, dtype=np.float64)
    x = np.array(rhs if x0 is None else x0, dtype=np.float64)
    previous = np.empty_like(x)
    change = np.empty_like(x)
    factor_bound = gamma / (1.0 - gamma) if gamma > 0 else 0.0
    bound = np.inf
    cap = 1
    next_check = 1
    iteration = 0
    while iteration < cap:
        iteration += 1
        x, previous = previous, x
        np.copyto(x, rhs)
        add_product(operator, previous, x)
        if iteration < next_check:
            continue
        np.subtract(x, previous, out=change)
        if transpose:
            step = float(np.abs(change, out=change).sum())
        else:
            step = max(float(change.max()), -float(change.min())) if change.size else 0.0
        bound = factor_bound * step
        if bound <= tol:
            return DiscountedSolve(x, "iterative", iteration, bound)
        if iteration == 1:
            cap = fixed_point_iteration_cap(gamma, bound, tol) if np.isfinite(bound) else 1
        next_check = min(cap, iteration + max(1, _iterations_to_reach(gamma, bound, tol) // 2))
    raise SolverConvergenceError(
        f"the fixed-point solve stopped at an error bound of {bound:.3g} after {iteration} "
        f"iterations, above tol={tol:.3g} (gamma={gamma}): round-off limits its accuracy; "
        "ask for a larger tol or use method='direct'"
    )


def _iterations_to_reach(gamma: float, bound: float, tol: float) -> int:
    """Iterations a bound shrinking by ``gamma`` per iteration needs from ``bound`` to ``tol``.

    0 if ``gamma == 0`` or the bound is not finite.
    """
    if gamma == 0.0 or not np.isfinite(bound) or bound <= tol:
        return 0
    return math.floor(math.log(tol / bound) / math.log(gamma))


def scaled_csr(matrix: sp.csr_matrix, factor: float) -> sp.csr_matrix:
    """``factor * matrix`` as a CSR matrix sharing ``matrix``'s index arrays (new values only).

    Example:
        >>> import scipy.sparse as sp
        >>> from apprenticeship._linear import scaled_csr
        >>> scaled_csr(sp.csr_matrix([[0.0, 2.0], [1.0, 0.0]]), 0.5).toarray()
        array([[0. , 1. ],
               [0.5, 0. ]])
    """
    return sp.csr_matrix(
        (factor * matrix.data, matrix.indices, matrix.indptr), shape=matrix.shape, copy=False
    )
