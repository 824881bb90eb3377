"""The discounted sparse solves.

Every method against closed forms and dense solves, and the fixed point's contraction-derived
iteration cap and non-convergence error.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import scipy.sparse as sp

import apprenticeship as ap
from apprenticeship import _linear
from apprenticeship._linear import (
    DiscountedSystem,
    SolverConvergenceError,
    auto_method,
    fixed_point_iteration_cap,
    solve_discounted,
)

SWAP = sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0]]))


def _random_stochastic(n_states: int, seed: int) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    dense = rng.random((n_states, n_states)) * (rng.random((n_states, n_states)) < 0.2)
    dense += np.eye(n_states, k=1) + np.eye(n_states, k=1 - n_states)  # no empty rows
    return sp.csr_matrix(dense / dense.sum(axis=1, keepdims=True))


@pytest.mark.slow
def test_swap_chain_at_gamma_0_9999_reaches_the_requested_tolerance() -> None:
    # d = (I - g M^T)^-1 e_0 for the 2-cycle: d_0 = 1 / (1 - g^2), d_1 = g / (1 - g^2). The
    # contraction needs ~184,000 iterations here; a fixed cap of 100,000 stopped 0.45 short.
    gamma, tol = 0.9999, 1e-4
    solve = solve_discounted(
        SWAP, np.array([1.0, 0.0]), gamma, transpose=True, tol=tol, method="iterative"
    )
    exact = np.array([1.0, gamma]) / (1.0 - gamma**2)
    assert np.abs(solve.x - exact).sum() <= tol
    assert solve.error_bound <= tol
    assert solve.iterations > 100_000


def test_hitting_the_cap_raises_instead_of_returning(monkeypatch: pytest.MonkeyPatch) -> None:
    # Only round-off can keep the bound above tol past the contraction's count (in practice the
    # iteration lands on an exact floating-point fixed point first); a negative slack stands in
    # for that case: the solver must raise rather than return a result that misses tol.
    monkeypatch.setattr(_linear, "FIXED_POINT_SLACK", -0.5)
    matrix = _random_stochastic(40, seed=1)
    rhs = np.random.default_rng(2).random(40)
    with pytest.raises(SolverConvergenceError, match=r"above tol=1e-09.*method='direct'"):
        solve_discounted(matrix, rhs, 0.9, tol=1e-9, method="iterative")


@pytest.mark.parametrize("gamma", [0.3, 0.9, 0.99])
@pytest.mark.parametrize("transpose", [False, True])
def test_fixed_point_stops_within_the_contraction_count(gamma: float, transpose: bool) -> None:
    matrix = _random_stochastic(40, seed=3)
    rhs = np.random.default_rng(4).random(40)
    tol = 1e-9
    solve = solve_discounted(matrix, rhs, gamma, transpose=transpose, tol=tol, method="iterative")
    operator = matrix.T if transpose else matrix
    exact = np.linalg.solve(np.eye(40) - gamma * operator.toarray(), rhs)
    error = np.abs(solve.x - exact)
    assert (error.sum() if transpose else error.max()) <= tol
    # The first bound is gamma / (1 - gamma) ||b + gamma M b - b||; it shrinks by gamma per step.
    first = gamma / (1 - gamma) * np.abs(gamma * (operator @ rhs))
    first_bound = float(first.sum() if transpose else first.max())
    needed = 1 + math.ceil(math.log(tol / first_bound) / math.log(gamma))
    assert solve.iterations <= needed <= fixed_point_iteration_cap(gamma, first_bound, tol)


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
def test_scheduled_checks_stop_an_occupancy_solve_at_its_first_iteration_within_tol(
    gamma: float,
) -> None:
    # For a distribution D the l1 norm of x_n - x_{n-1} = (gamma M^T)^n D is exactly gamma^n:
    # the bound falls at the contraction's rate, so checking it only at scheduled iterations
    # must still stop at the first iteration whose bound is below tol.
    matrix = _random_stochastic(50, seed=9)
    initial = np.random.default_rng(10).dirichlet(np.ones(50))
    tol = 1e-9
    solve = solve_discounted(matrix, initial, gamma, transpose=True, tol=tol, method="iterative")
    first = next(n for n in range(1, 10**5) if gamma / (1 - gamma) * gamma**n <= tol)
    assert first <= solve.iterations <= first + 1  # +1: round-off at the boundary
    assert solve.error_bound <= tol
    exact = np.linalg.solve(np.eye(50) - gamma * matrix.toarray().T, initial)
    assert np.abs(solve.x - exact).sum() <= tol


def test_pardiso_is_pointed_at_the_mkl_runtime_library(monkeypatch: pytest.MonkeyPatch) -> None:
    # pypardiso finds MKL by a recursive glob over the environment (seconds) unless told where
    # it is; the mkl wheel's file list names the library.
    pytest.importorskip("pypardiso")
    monkeypatch.delenv("PYPARDISO_MKL_RT", raising=False)
    library = _linear._mkl_runtime_library()
    if library is None:
        pytest.skip("MKL is not installed as the mkl wheel here")
    assert "mkl_rt" in library and os.path.isfile(library)
    _linear._import_pypardiso()
    assert os.environ["PYPARDISO_MKL_RT"] == library


@pytest.mark.parametrize("ordering_threshold", [0, 10**9])  # MMD_AT_PLUS_A, COLAMD
def test_direct_orderings_agree_with_a_dense_solve(
    ordering_threshold: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(_linear, "COLAMD_MAX_STATES", ordering_threshold)
    matrix = _random_stochastic(60, seed=5)
    rhs = np.random.default_rng(6).random(60)
    system = DiscountedSystem(matrix, 0.95, "direct")
    dense = np.eye(60) - 0.95 * matrix.toarray()
    np.testing.assert_allclose(system.solve(rhs).x, np.linalg.solve(dense, rhs), atol=1e-11)
    np.testing.assert_allclose(
        system.solve(rhs, transpose=True).x, np.linalg.solve(dense.T, rhs), atol=1e-11
    )


@pytest.mark.slow  # loading MKL takes seconds
def test_pardiso_agrees_with_a_dense_solve() -> None:
    pytest.importorskip("pypardiso")
    matrix = _random_stochastic(60, seed=7)
    rhs = np.random.default_rng(8).random(60)
    system = DiscountedSystem(matrix, 0.95, "pardiso")
    dense = np.eye(60) - 0.95 * matrix.toarray()
    # One factor serves both directions.
    for transpose, operator in ((False, dense), (True, dense.T), (False, dense)):
        solve = system.solve(rhs, transpose=transpose)
        assert solve.method == "pardiso"
        np.testing.assert_allclose(solve.x, np.linalg.solve(operator, rhs), atol=1e-11)


def test_a_pardiso_factor_solves_both_directions_and_keeps_the_analysis_of_a_pattern() -> None:
    pytest.importorskip("pypardiso")
    from apprenticeship._linear import PardisoFactor

    rng = np.random.default_rng(9)
    factor = PardisoFactor()
    first = _random_stochastic(50, seed=10)
    # The same pattern with other values, then another pattern.
    second = sp.csr_matrix((rng.random(first.nnz), first.indices, first.indptr), shape=(50, 50))
    second = sp.csr_matrix(second / second.sum(axis=1))
    third = _random_stochastic(50, seed=11)
    assert not np.array_equal(third.indices, first.indices)
    for matrix, analyses in zip((first, second, third), [1, 1, 2], strict=True):
        system = (sp.identity(50, format="csr") - 0.9 * matrix).tocsr()
        factor.factorise(system)
        assert factor.analyses == analyses
        dense = system.toarray()
        for transpose, operator in ((False, dense), (True, dense.T)):
            rhs = rng.random(50)
            solution = factor.solve(rhs, transpose=transpose)
            np.testing.assert_allclose(solution, np.linalg.solve(operator, rhs), atol=1e-12)
    factor.free()
    with pytest.raises(RuntimeError, match="factorise"):
        factor.solve(np.ones(50))


def test_pardiso_solves_of_a_large_system_repeat_bit_for_bit_and_meet_the_residual() -> None:
    # PARDISO_SETTINGS promise repeatable results with its threaded (two-level) factorisation:
    # two fresh factors of a 128 x 128 gridworld's I - gamma P_pi (16,384 states, big enough
    # for the parallel code paths) give the same bits, in both directions, to a tight residual.
    pytest.importorskip("pypardiso")
    from apprenticeship._linear import PardisoFactor

    mdp = ap.gridworld(128, 16)
    actions = np.random.default_rng(12).integers(0, mdp.n_actions, mdp.n_states)
    system = sp.csr_matrix(
        sp.identity(mdp.n_states, format="csr") - mdp.gamma * mdp.transitions_for_actions(actions)
    )
    rhs = np.random.default_rng(13).random(mdp.n_states)
    solutions = []
    for _ in range(2):
        factor = PardisoFactor()
        factor.factorise(system)
        solutions.append((factor.solve(rhs), factor.solve(rhs, transpose=True)))
        factor.free()
    for first, second in zip(*solutions, strict=True):
        assert np.array_equal(first, second)
    forward, transposed = solutions[0]
    # (I - gamma M) has an inverse of sup norm <= 1 / (1 - gamma): residuals bound the errors.
    assert np.abs(system @ forward - rhs).max() < 1e-12
    assert np.abs(system.T @ transposed - rhs).max() < 1e-12


def test_a_pardiso_factor_refuses_a_matrix_that_needs_pivoting() -> None:
    pytest.importorskip("pypardiso")
    from apprenticeship._linear import PardisoFactor

    # A tridiagonal matrix with a zero first pivot: PARDISO without pivoting perturbs it, and
    # the solves would be wrong.
    diagonal = np.r_[0.0, np.full(19, 4.0)]
    matrix = sp.diags([np.ones(19), diagonal, np.ones(19)], [-1, 0, 1], format="csr")
    matrix.eliminate_zeros()
    with pytest.raises(ValueError, match="splu"):
        PardisoFactor().factorise(matrix)


def test_pardiso_without_the_extra_names_the_fix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_linear, "pardiso_available", lambda: False)
    with pytest.raises(ValueError, match=r"apprenticeship\[fast\]"):
        DiscountedSystem(SWAP, 0.5, "pardiso")
    assert auto_method(_linear.DIRECT_SOLVER_MAX_STATES + 1) == "iterative"


def test_auto_picks_direct_up_to_the_public_threshold() -> None:
    assert ap.DIRECT_SOLVER_MAX_STATES == _linear.DIRECT_SOLVER_MAX_STATES
    assert auto_method(_linear.DIRECT_SOLVER_MAX_STATES) == "direct"
    expected = "pardiso" if _linear.pardiso_available() else "iterative"
    assert auto_method(_linear.DIRECT_SOLVER_MAX_STATES + 1) == expected


def test_unknown_method_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="method must be"):
        DiscountedSystem(SWAP, 0.5, "cholesky")  # type: ignore[arg-type]


@pytest.mark.slow
def test_issue_case_gamma_0_9999_on_32_x_32_meets_tol() -> None:
    # The audit's case: a fixed cap of 100,000 iterations returned mu 0.44 off at gamma 0.9999.
    # The uniform policy's P_pi is symmetric (bumps stay put), so the uniform D is stationary
    # and each of the 64 macrocells gets d = (16 / 1024) / (1 - gamma) = 156.25 exactly.
    mdp = ap.gridworld(32, 4, gamma=0.9999)
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    tol = 1e-8  # relative 1e-12 of sum(d) = 10^4: above round-off (the bound is exact math)
    mu = ap.feature_expectations(mdp, policy, method="iterative", tol=tol)
    assert np.abs(mu - 156.25).max() <= tol


def test_direct_solves_keep_the_fill_reducing_order_on_any_policy() -> None:
    # Partial pivoting would reorder rows and multiply the fill on policies like this one
    # (uniformly random actions per cell); diagonal pivots are stable (diagonal dominance)
    # and keep the minimum-degree order's fill.
    from scipy.sparse.linalg import splu

    mdp = ap.gridworld(32, 4)
    actions = np.random.default_rng(12).integers(0, mdp.n_actions, mdp.n_states)
    matrix = mdp.policy_transition_matrix(ap.TabularPolicy.deterministic(actions, mdp.n_actions))
    system = DiscountedSystem(matrix, mdp.gamma, "direct")
    rhs = np.random.default_rng(13).random(mdp.n_states)
    dense = np.eye(mdp.n_states) - mdp.gamma * matrix.toarray()
    np.testing.assert_allclose(system.solve(rhs).x, np.linalg.solve(dense, rhs), atol=1e-10)
    np.testing.assert_allclose(
        system.solve(rhs, transpose=True).x, np.linalg.solve(dense.T, rhs), atol=1e-8
    )
    pivoting = splu(sp.csc_matrix(dense), permc_spec="MMD_AT_PLUS_A")
    fill = system._factor.L.nnz + system._factor.U.nnz
    assert fill < 0.7 * (pivoting.L.nnz + pivoting.U.nnz)  # 23,016 against 39,167


@pytest.mark.slow  # loading MKL takes seconds
def test_a_pardiso_factor_releases_its_memory_when_collected(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # pypardiso alone keeps MKL's buffers until told to free them: every dropped factor would
    # leak its memory (57 MB per 256 x 256 gridworld system).
    pytest.importorskip("pypardiso")
    import gc

    released: list[object] = []
    original = _linear._free_pardiso

    def recording_release(solver: object) -> None:
        released.append(solver)
        original(solver)

    monkeypatch.setattr(_linear, "_free_pardiso", recording_release)
    system = DiscountedSystem(_random_stochastic(30, seed=15), 0.9, "pardiso")
    system.solve(np.ones(30))
    solver = system._pardiso._solver
    del system
    gc.collect()
    assert released == [solver]


@pytest.mark.slow  # loading MKL takes seconds
def test_the_tabular_inner_loop_chains_pardiso_factors_through_one_analysis(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Above PARDISO_CHAIN_MIN_STATES the responses' systems share one PARDISO factor: every
    # gridworld policy matrix has the same pattern, so one analysis serves all, and mu
    # matches SuperLU's.
    pytest.importorskip("pypardiso")
    mdp = ap.gridworld(16, 4)
    rng = np.random.default_rng(14)
    weight_list = [rng.standard_normal(mdp.n_features) for _ in range(4)]
    monkeypatch.setattr(_linear, "PARDISO_CHAIN_MIN_STATES", 10**9)
    direct = ap.TabularInnerLoop(mdp)
    expected = [direct.best_response(w, rng).feature_expectations for w in weight_list]
    monkeypatch.setattr(_linear, "PARDISO_CHAIN_MIN_STATES", 0)
    chained = ap.TabularInnerLoop(mdp)
    for weights, mu in zip(weight_list, expected, strict=True):
        response = chained.best_response(weights, rng)
        np.testing.assert_allclose(response.feature_expectations, mu, atol=1e-10)
    assert chained._previous is not None and chained._previous[1].method == "pardiso"
    assert chained._factor.analyses == 1
