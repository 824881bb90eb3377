"""Intel MKL PARDISO (the optional ``fast`` extra, through ``pypardiso``) for discounted systems.

:class:`PardisoFactor` holds one factorisation of a square CSR matrix ``A`` and solves both
``A x = b`` and ``A^T x = b`` with it (PARDISO's transposed solve, ``iparm(12) = 2``), so one
factor gives a policy's values and its occupancy measure. Its two phases are kept apart:

* the analysis (fill-reducing ordering and symbolic factorisation, PARDISO's phase 11) depends
  on the sparsity pattern only, because the value-dependent steps (scaling and weighted
  matching) are turned off: ``I - gamma M`` with a row-stochastic ``M`` and ``gamma < 1`` is
  strictly diagonally dominant by rows, so elimination needs no pivoting and none of them helps;
* the numeric factorisation (phase 22) is redone for each new matrix.

:meth:`PardisoFactor.refactorize` therefore skips the analysis when the new matrix has the same
pattern as the analysed one, which is the common case in an outer loop: successive policies of a
gridworld differ in their actions, but every action's row reaches the same neighbours, so all
policy matrices share one pattern. The MKL memory of a factor is released when the object is
garbage collected (pypardiso's own solver keeps it until ``free_memory`` is called).

pypardiso's public API factorises and solves in one phase sequence; the phase-by-phase calls
here go through its ``_call_pardiso`` (pypardiso 0.4), the one function that passes a matrix and
a right-hand side to MKL.
"""

from __future__ import annotations

import importlib.metadata
import os
import weakref
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

# PARDISO's iparm entries (1-based, as in MKL's documentation) that this module sets; the others
# are 0 (MKL's defaults once iparm(1) = 1 says that the caller supplies them).
_IPARM = {
    1: 1,  # the caller supplies iparm
    2: 2,  # nested-dissection ordering from METIS
    8: 2,  # at most two steps of iterative refinement
    10: 13,  # pivot perturbation 1e-13 (never needed: the systems are diagonally dominant)
    11: 0,  # no scaling: it would make the analysis depend on the values
    13: 0,  # no weighted matching: the same
    18: -1,  # report the factor's non-zero count in iparm(18)
}
_TRANSPOSE_IPARM = 12  # 0: solve A x = b; 2: solve A^T x = b (CSR input)


class PardisoFactor:
    """A PARDISO factorisation of a square float64 CSR matrix, for solves with it or its transpose.

    Example:
        >>> import numpy as np, scipy.sparse as sp
        >>> from apprenticeship._pardiso import PardisoFactor
        >>> factor = PardisoFactor(sp.csr_matrix([[2.0, 1.0], [0.0, 1.0]]))
        >>> factor.solve(np.array([3.0, 1.0]))
        array([1., 1.])
        >>> factor.solve(np.array([2.0, 2.0]), transpose=True)
        array([1., 1.])
    """

    def __init__(self, matrix: sp.csr_matrix) -> None:
        pypardiso = import_pypardiso()
        solver = pypardiso.PyPardisoSolver()
        for index, value in _IPARM.items():
            solver.set_iparm(index, value)
        self._solver = solver
        self._finalizer = weakref.finalize(self, _release, solver)
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._matrix: sp.csr_matrix = matrix
        #: How many analyses (phase 11) and numeric factorisations (phase 22) this factor ran.
        self.analyses = 0
        self.factorizations = 0
        self.refactorize(matrix)

    @property
    def factor_nonzeros(self) -> int:
        """Non-zeros of the L and U factors, as PARDISO reports them."""
        return int(self._solver.get_iparm(18))

    def refactorize(self, matrix: sp.csr_matrix) -> None:
        """Factorise ``matrix``; the analysis is reused when its pattern is the analysed one."""
        matrix = _checked(matrix)
        same_pattern = self._pattern is not None and _same_pattern(matrix, self._pattern)
        if not same_pattern:
            self._run(11, matrix, np.zeros(matrix.shape[0]))
            self._pattern = (matrix.indptr.copy(), matrix.indices.copy())
            self.analyses += 1
        self._run(22, matrix, np.zeros(matrix.shape[0]))
        self._matrix = matrix
        self.factorizations += 1

    def solve(self, rhs: np.ndarray, *, transpose: bool = False) -> np.ndarray:
        """``A^-1 rhs``, or ``A^-T rhs`` with ``transpose``."""
        self._solver.set_iparm(_TRANSPOSE_IPARM, 2 if transpose else 0)
        try:
            rhs = np.ascontiguousarray(rhs, dtype=np.float64)
            return np.asarray(self._run(33, self._matrix, rhs), dtype=np.float64)
        finally:
            self._solver.set_iparm(_TRANSPOSE_IPARM, 0)

    def free(self) -> None:
        """Release MKL's memory for this factor now (it is also released on garbage collection)."""
        self._finalizer()

    def _run(self, phase: int, matrix: sp.csr_matrix, rhs: np.ndarray) -> Any:
        if not self._finalizer.alive:
            raise RuntimeError("this PARDISO factor was freed; build a new PardisoFactor")
        self._solver.set_phase(phase)
        return self._solver._call_pardiso(matrix, rhs)


def _checked(matrix: sp.csr_matrix) -> sp.csr_matrix:
    """``matrix`` as PARDISO needs it: square float64 CSR with sorted indices."""
    matrix = sp.csr_matrix(matrix, dtype=np.float64)
    if matrix.shape[0] != matrix.shape[1]:
        raise ValueError(f"PARDISO factorises square matrices, got shape {matrix.shape}")
    if not matrix.has_sorted_indices:
        matrix = matrix.sorted_indices()
    return matrix


def _same_pattern(matrix: sp.csr_matrix, pattern: tuple[np.ndarray, np.ndarray]) -> bool:
    indptr, indices = pattern
    return np.array_equal(matrix.indptr, indptr) and np.array_equal(matrix.indices, indices)


def _release(solver: Any) -> None:
    """Free every MKL buffer of ``solver`` (its factor and its analysis)."""
    solver.free_memory(everything=True)


def import_pypardiso() -> Any:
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
