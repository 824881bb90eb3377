"""Subnormals flushed to zero around the factorisations.

Only inside the block, only in the calling thread, and without changing any solution beyond the
subnormal range.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

from apprenticeship import _floating_point, _linear
from apprenticeship._floating_point import flushing_supported, subnormals_flushed
from apprenticeship._linear import SolveMethod, solve_discounted

TINY = np.finfo(np.float64).tiny  # the smallest normal double, ~2.2e-308

needs_flushing = pytest.mark.skipif(
    not flushing_supported(), reason="flush-to-zero is set on x86-64 Linux with glibc only"
)


def _methods() -> list[SolveMethod]:
    return ["direct", "pardiso"] if _linear.pardiso_available() else ["direct"]


@needs_flushing
def test_subnormals_are_zero_inside_the_block_and_back_after_it_even_after_an_error() -> None:
    smallest_subnormal = np.float64(5e-324)
    assert np.multiply(TINY, 0.5) > 0 and np.add(smallest_subnormal, 0.0) > 0
    with pytest.raises(RuntimeError, match="inside"), subnormals_flushed():
        assert np.multiply(TINY, 0.5) == 0  # flush to zero: a subnormal result is 0
        assert np.add(smallest_subnormal, 0.0) == 0  # denormals are zero: so is an operand
        raise RuntimeError("inside")
    assert np.multiply(TINY, 0.5) == TINY / 2 and np.add(smallest_subnormal, 0.0) > 0


@needs_flushing
def test_other_threads_keep_their_subnormals_while_one_thread_flushes() -> None:
    entered, done = threading.Event(), threading.Event()
    results: list[float] = []

    def other_thread() -> None:
        entered.wait(timeout=10)
        results.append(float(np.multiply(TINY, 0.5)))
        done.set()

    thread = threading.Thread(target=other_thread)
    thread.start()
    with subnormals_flushed():
        entered.set()
        done.wait(timeout=10)
        flushed_here = float(np.multiply(TINY, 0.5))
    thread.join()
    assert results == [TINY / 2] and flushed_here == 0.0


def test_the_switch_turns_flushing_off(monkeypatch: pytest.MonkeyPatch) -> None:
    with subnormals_flushed(when=False):
        assert np.multiply(TINY, 0.5) == TINY / 2
    monkeypatch.setattr(_floating_point, "FLUSH_SUBNORMALS", False)
    with subnormals_flushed():
        assert np.multiply(TINY, 0.5) == TINY / 2


def test_small_systems_are_solved_without_touching_the_modes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    entered: list[bool] = []
    original = _floating_point.subnormals_flushed

    def recording(*, when: bool = True) -> Any:
        entered.append(when)
        return original(when=when)

    monkeypatch.setattr(_linear, "subnormals_flushed", recording)
    rhs = np.ones(2)
    solve_discounted(sp.csr_matrix(np.eye(2)), rhs, 0.5, method="direct")
    monkeypatch.setattr(_linear, "FLUSH_MIN_STATES", 2)
    solve_discounted(sp.csr_matrix(np.eye(2)), rhs, 0.5, method="direct")
    assert entered == [False, False, True, True]  # factorisation, solve; then flushed


@pytest.mark.parametrize("method", _methods())
def test_a_cycles_occupancy_meets_its_closed_form_where_the_factor_underflows(
    method: SolveMethod, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The deterministic cycle s_k -> s_{k+1 mod n} from s_0: d_k = g^k / (1 - g^n). With
    # g = 1/2 and n = 1,100 the elimination multiplies g along the cycle, so factor entries
    # (and d_k from k = 1,022 on) fall below TINY; every normal d_k must keep full precision.
    n_states, gamma = 1_100, 0.5
    cycle = sp.csr_matrix(
        (np.ones(n_states), (np.arange(n_states), (np.arange(n_states) + 1) % n_states))
    )
    start = np.zeros(n_states)
    start[0] = 1.0
    exact = gamma ** np.arange(n_states) / (1 - gamma**n_states)
    monkeypatch.setattr(_linear, "FLUSH_MIN_STATES", 0)  # flush at this size too
    solves = {}
    for flush in (True, False):
        monkeypatch.setattr(_floating_point, "FLUSH_SUBNORMALS", flush)
        solves[flush] = solve_discounted(cycle, start, gamma, transpose=True, method=method).x
    for x in solves.values():
        normal = exact >= TINY
        np.testing.assert_allclose(x[normal], exact[normal], rtol=1e-14, atol=0)
        assert np.abs(x[~normal] - exact[~normal]).max() <= TINY
    assert np.abs(solves[True] - solves[False]).max() <= TINY


@pytest.mark.parametrize("method", _methods())
def test_flushing_leaves_a_solve_without_subnormals_bit_for_bit_unchanged(
    method: SolveMethod, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Flush-to-zero only touches results below TINY: rounding of every normal result (and so
    # of a whole factorisation that never underflows) is exactly as without it.
    rng = np.random.default_rng(7)
    dense = rng.random((300, 300)) * (rng.random((300, 300)) < 0.05) + np.eye(300, k=1)
    dense[-1, 0] = 1.0
    matrix = sp.csr_matrix(dense / dense.sum(axis=1, keepdims=True))
    rhs = rng.random(300)
    monkeypatch.setattr(_linear, "FLUSH_MIN_STATES", 0)
    solves = []
    for flush in (True, False):
        monkeypatch.setattr(_floating_point, "FLUSH_SUBNORMALS", flush)
        for transpose in (False, True):
            solves.append(solve_discounted(matrix, rhs, 0.95, transpose=transpose, method=method).x)
    assert np.array_equal(solves[0], solves[2]) and np.array_equal(solves[1], solves[3])
