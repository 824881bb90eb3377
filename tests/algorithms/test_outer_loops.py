"""Projection and max-margin: the tutorial's worked example, steps, QP and guarantee.

The pure steps, the QP, the guarantee.
"""

from __future__ import annotations

import inspect
import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.optimize import minimize

import apprenticeship as ap

SEED_EXPERT = [0.80, 0.60]
SEED_INITIAL = [0.20, 0.20]
SEED_RESPONSES = [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]]


@pytest.mark.parametrize("run", [ap.projection, ap.max_margin])
def test_the_seeds_worked_example(run) -> None:  # type: ignore[no-untyped-def]
    inner = ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES)
    result = run(SEED_EXPERT, inner, eps=0.10)
    assert np.round(result.margins, 4).tolist() == [0.7211, 0.3536, 0.0943]
    assert [np.round(w, 4).tolist() for w in result.weights] == [[0.8321, 0.5547], [0.7071, 0.7071]]
    assert result.iterations == 2 and result.converged and result.stop_reason == "margin <= eps"
    assert round(result.guarantee, 4) == 0.0943
    assert len(inner.requested_weights) == 2  # the third response is never asked for


def test_worked_example_projection_details() -> None:
    result = ap.projection(SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), eps=0.1)
    assert [record.beta for record in result.history] == [None, 1.0, 1.0]
    np.testing.assert_allclose(result.history[1].mu_bar, [0.55, 0.35])
    np.testing.assert_allclose(result.history[2].mu_bar, [0.75, 0.52])
    np.testing.assert_allclose(result.projection_weights, [0, 0, 1])
    np.testing.assert_allclose(result.mixture_weights, [0, 0, 1], atol=1e-12)


vectors = arrays(np.float64, 3, elements=st.floats(-5, 5, allow_nan=False))


@settings(max_examples=300, deadline=None)
@given(expert=vectors, mu_bar=vectors, mu_new=vectors)
def test_projection_step_properties(
    expert: np.ndarray, mu_bar: np.ndarray, mu_new: np.ndarray
) -> None:
    step = ap.projection_step(expert, mu_bar, mu_new)
    assert 0.0 <= step.beta <= 1.0
    # The new point is on the segment, no farther from mu_E than either end (monotone margin).
    np.testing.assert_allclose(step.mu_bar, mu_bar + step.beta * (mu_new - mu_bar), atol=1e-12)
    assert step.margin <= np.linalg.norm(expert - mu_bar) + 1e-9
    assert step.margin <= np.linalg.norm(expert - mu_new) + 1e-9
    # It is the nearest point of the segment (checked on a fine grid).
    grid = mu_bar + np.linspace(0, 1, 201)[:, None] * (mu_new - mu_bar)
    assert step.margin <= np.linalg.norm(expert - grid, axis=1).min() + 1e-9
    np.testing.assert_allclose(step.weights, expert - step.mu_bar)


def test_projection_step_degenerate_segment() -> None:
    step = ap.projection_step([1.0, 1.0], [0.5, 0.5], [0.5, 0.5])
    assert step.beta == 0.0 and step.mu_bar.tolist() == [0.5, 0.5]


def _qp_reference(target: np.ndarray, points: np.ndarray) -> float:
    """A general QP solver (SLSQP) for min ||target - lambda @ points|| on the simplex."""
    n_points = points.shape[0]
    solution = minimize(
        lambda lam: float(np.sum((target - lam @ points) ** 2)),
        np.full(n_points, 1.0 / n_points),
        jac=lambda lam: -2 * points @ (target - lam @ points),
        bounds=[(0, 1)] * n_points,
        constraints=[{"type": "eq", "fun": lambda lam: lam.sum() - 1}],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )
    return float(np.sqrt(solution.fun))


def _socp_reference(target: np.ndarray, points: np.ndarray) -> float:
    """Max t s.t. w.(target - mu_j) >= t, ||w||^2 <= 1, by SLSQP over (w, t)."""
    k = target.shape[0]
    gaps = target - points
    solution = minimize(
        lambda z: -z[-1],
        np.concatenate([np.zeros(k), [0.0]]),
        constraints=[
            {"type": "ineq", "fun": lambda z: gaps @ z[:k] - z[-1]},
            {"type": "ineq", "fun": lambda z: 1.0 - z[:k] @ z[:k]},
        ],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 1000},
    )
    return float(-solution.fun)


@pytest.mark.parametrize("seed", range(20))
def test_hull_projection_and_max_margin_match_general_solvers(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k, n_points = rng.integers(2, 6), rng.integers(1, 12)
    points = rng.random((n_points, k))
    target = rng.random(k) * (1.5 if seed % 2 else 0.6)  # some inside the hull, some outside
    hull = ap.nearest_point_in_hull(target, points)
    assert hull.weights.min() >= 0 and hull.weights.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(hull.point, hull.weights @ points, atol=1e-12)
    assert hull.distance <= _qp_reference(target, points) + 1e-7
    assert hull.distance >= _qp_reference(target, points) - 1e-6
    step = ap.max_margin_step(target, points)
    socp = _socp_reference(target, points)
    if socp > 1e-6:  # mu_E outside the hull: duality, t = distance
        assert step.margin == pytest.approx(socp, abs=1e-6)
        assert np.linalg.norm(step.weights) == pytest.approx(1.0)
        assert np.min((target - points) @ step.weights) == pytest.approx(step.margin, abs=1e-9)
    else:
        assert step.margin <= 1e-6


@pytest.fixture(scope="module")
def grid32() -> tuple[ap.TabularMDP, np.ndarray, ap.TabularPolicy, np.ndarray]:
    mdp = ap.gridworld(size=32, macrocell_size=4)
    true_weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(2))
    expert = ap.policy_iteration(mdp, true_weights, evaluation_sweeps=20).policy
    return mdp, true_weights, expert, ap.feature_expectations(mdp, expert)


@pytest.mark.parametrize("run", [ap.projection, ap.max_margin])
def test_exact_expert_on_the_32_grid(grid32, run) -> None:  # type: ignore[no-untyped-def]
    mdp, true_weights, expert, mu_expert = grid32
    eps = 0.01 / (1 - mdp.gamma)  # (1 - gamma) t <= 0.01
    result = run(mu_expert, ap.TabularInnerLoop(mdp), eps=eps, max_iterations=100, seed=0)
    assert result.converged, result
    assert result.scaled_guarantee is not None and result.scaled_guarantee <= 0.01 + 1e-12
    margins = result.margins
    if run is ap.projection:
        assert all(later <= earlier + 1e-12 for earlier, later in itertools.pairwise(margins))
        mu = result.feature_expectations
        np.testing.assert_allclose(
            result.projection_weights @ mu, result.history[-1].mu_bar, atol=1e-9
        )
        assert result.projection_weights.min() >= 0
        assert result.projection_weights.sum() == pytest.approx(1.0)
        # At every iteration mu_bar_i = sum_j lambda_j mu_j with lambda on the simplex, where
        # lambda follows lambda <- (1 - beta) lambda + beta e_i.
        lam = np.ones(1)
        for record in result.history[1:]:
            assert record.beta is not None and 0.0 <= record.beta <= 1.0
            lam = np.append((1 - record.beta) * lam, record.beta)
            assert lam.min() >= 0 and lam.sum() == pytest.approx(1.0)
            np.testing.assert_allclose(lam @ mu[: lam.size], record.mu_bar, atol=1e-9)
    mixture = result.mixture_policy()
    exact_mixture_mu = ap.feature_expectations(mdp, mixture)
    np.testing.assert_allclose(exact_mixture_mu, result.mixture_feature_expectations, atol=1e-9)
    expert_value = ap.expected_return(mdp, expert, true_weights)
    mixture_value = ap.expected_return(mdp, mixture, true_weights)
    # |J(mixture) - J(expert)| <= ||w||_2 * guarantee (the true w has ||w||_1 = 1, so ||w||_2 <= 1).
    assert (
        abs(mixture_value - expert_value) <= np.linalg.norm(true_weights) * result.guarantee + 1e-9
    )
    # The guarantee, for 1,000 random unit reward weights.
    directions = np.random.default_rng(1).normal(size=(1000, mdp.n_features))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    gaps = np.abs(directions @ (exact_mixture_mu - mu_expert))
    assert gaps.max() <= result.guarantee + 1e-9


@pytest.mark.slow
def test_max_margin_versus_projection_iterations() -> None:
    """Which is faster on the 32 x 32 macrocell gridworld with exact mu_E, to (1-gamma) t <= 0.001.

    Measured iterations (instance seeds 2, 3, 4, 5, 7): projection 31, 25, 53, 192, 117;
    max-margin 22, 27, 48, 25, 16. They agree exactly up to iteration 1 (the hull of two points is
    the segment projection uses) and are close while mu_E is far, but an exact expert's mu_E lies
    on the boundary of the achievable set, where projection's one-segment steps zigzag (like
    Frank-Wolfe) and max-margin's use of the whole hull wins: max-margin is the faster here.
    """
    mdp = ap.gridworld(size=32, macrocell_size=4)
    eps = 0.001 / (1 - mdp.gamma)
    totals = {"projection": 0, "max_margin": 0}
    for seed in (2, 3, 4, 5, 7):
        true_weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(seed))
        expert = ap.policy_iteration(mdp, true_weights, evaluation_sweeps=20).policy
        mu_expert = ap.feature_expectations(mdp, expert)
        runs = [
            run(mu_expert, ap.TabularInnerLoop(mdp), eps=eps, max_iterations=300)
            for run in (ap.projection, ap.max_margin)
        ]
        assert all(result.converged for result in runs)
        np.testing.assert_allclose(runs[0].margins[:2], runs[1].margins[:2], rtol=1e-9)
        for result in runs:
            totals[result.algorithm] += result.iterations
        assert runs[1].iterations <= 2 * runs[0].iterations
    assert totals["max_margin"] < totals["projection"] / 2


@pytest.mark.slow
def test_sampled_expert_on_the_64_grid() -> None:
    mdp = ap.gridworld(size=64, macrocell_size=8)
    rng = np.random.default_rng(4)
    true_weights = ap.sample_sparse_weights(mdp.n_features, rng)
    expert = ap.policy_iteration(mdp, true_weights, evaluation_sweeps=20).policy
    demos = ap.rollout(mdp, expert, 100, ap.truncation_horizon(mdp.gamma, 0.01), rng)
    mu_expert = ap.empirical_feature_expectations(demos, mdp, mdp.gamma)
    result = ap.projection(
        mu_expert, ap.TabularInnerLoop(mdp), eps=0.01 / (1 - mdp.gamma), max_iterations=30
    )
    best = result.policies[result.best_policy_index(true_weights)]
    expert_value = ap.expected_return(mdp, expert, true_weights)
    assert ap.expected_return(mdp, best, true_weights) >= 0.95 * expert_value


def test_result_round_trip(tmp_path: Path, grid32) -> None:  # type: ignore[no-untyped-def]
    mdp, _, _, mu_expert = grid32
    result = ap.projection(mu_expert, ap.TabularInnerLoop(mdp), eps=5.0, max_iterations=5)
    folder = result.save(tmp_path / "run")
    loaded = ap.ApprenticeshipResult.load(folder)
    assert loaded == result
    assert loaded.guarantee == result.guarantee
    np.testing.assert_array_equal(loaded.mixture_policy().weights, result.mixture_policy().weights)
    replay = ap.projection(SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), eps=0.1)
    assert ap.ApprenticeshipResult.load(replay.save(tmp_path / "replay")) == replay
    with pytest.raises(ValueError, match="readable result"):
        ap.ApprenticeshipResult.load(tmp_path / "missing")


def test_stalled_loop_is_reported() -> None:
    inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.5, 0.3], [0.5, 0.3], [0.5, 0.3]])
    result = ap.max_margin([0.8, 0.6], inner, eps=0.01)
    assert result.stop_reason == "stalled" and not result.converged
    assert result.history[-1].repeated


def test_max_iterations_stop_and_errors() -> None:
    result = ap.projection(
        SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), eps=0.01, max_iterations=2
    )
    assert result.stop_reason == "max_iterations" and result.iterations == 2
    assert isinstance(ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), ap.InnerLoop)
    with pytest.raises(ValueError, match="mu_expert has 3 features"):
        ap.projection([0.1, 0.2, 0.3], ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), eps=0.1)
    with pytest.raises(ValueError, match="eps must be"):
        ap.projection(SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), eps=-1.0)
    with pytest.raises(ValueError, match="algorithm must be"):
        ap.apprenticeship_learning(
            SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, []), algorithm="svm", eps=0.1
        )  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ran out of responses"):
        ap.projection(SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES[:1]), eps=0.01)


def test_bounds() -> None:
    # m >= 2k / (eps (1 - gamma))^2 log(2k / delta), checked by hand for k = 2.
    assert ap.sample_bound(2, 0.9, 1.0, 0.1) == int(np.ceil(2 * 2 / 0.01 * np.log(40)))
    accuracy = ap.achieved_accuracy(2, 0.9, ap.sample_bound(2, 0.9, 1.0, 0.1), 0.1)
    assert accuracy <= 1.0 and accuracy == pytest.approx(1.0, rel=1e-3)
    summary = ap.bounds(64, 0.99, 1.0)
    assert summary.horizon == ap.truncation_horizon(0.99, 1.0)
    assert summary.iterations == pytest.approx(64 / 1e-4 * np.log(64 / 0.01))
    with pytest.raises(ValueError, match="delta"):
        ap.sample_bound(2, 0.9, 1.0, 1.5)


def test_interrupted_run_resumes_to_the_same_history(grid32) -> None:  # type: ignore[no-untyped-def]
    mdp, _, _, mu_expert = grid32
    eps = 0.001 / (1 - mdp.gamma)
    wholes = []
    for run in (ap.projection, ap.max_margin):
        whole = run(
            mu_expert, ap.TabularInnerLoop(mdp, warm_start=False), eps=eps, max_iterations=12
        )
        wholes.append(whole)
        part = run(mu_expert, ap.TabularInnerLoop(mdp, warm_start=False), eps=eps, max_iterations=5)
        assert part.iterations == 5
        resumed = run(
            mu_expert,
            ap.TabularInnerLoop(mdp, warm_start=False),
            eps=eps,
            max_iterations=12,
            resume=part,
        )
        assert resumed.iterations == whole.iterations
        np.testing.assert_allclose(resumed.margins, whole.margins, rtol=1e-12)
        np.testing.assert_allclose(resumed.mixture_weights, whole.mixture_weights, atol=1e-9)
    with pytest.raises(ValueError, match="same algorithm"):
        ap.max_margin(mu_expert, ap.TabularInnerLoop(mdp), eps=eps, resume=wholes[0])


@pytest.mark.parametrize(
    ("run", "other", "pointer"),
    [
        (ap.projection, "max_margin", "ap.max_margin"),
        (ap.max_margin, "projection", "ap.projection"),
    ],
)
def test_a_named_algorithm_refuses_to_run_another(run, other, pointer) -> None:  # type: ignore[no-untyped-def]
    inner = ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES)
    with pytest.raises(ValueError, match=rf"{pointer}\(") as raised:
        run(SEED_EXPERT, inner, eps=0.1, algorithm=other)
    assert "apprenticeship_learning" in str(raised.value)
    assert inner.requested_weights == []  # refused before any inner-loop call
    with pytest.raises(ValueError, match="algorithm='mwal'"):
        run(SEED_EXPERT, inner, eps=0.1, algorithm="mwal")


def test_the_named_algorithms_match_apprenticeship_learning() -> None:
    """Each runs its own algorithm (also when told so explicitly): max-margin keeps no mu_bar."""
    for name, run in (("projection", ap.projection), ("max_margin", ap.max_margin)):
        inner = ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES)
        ours = run(SEED_EXPERT, inner, eps=0.1, algorithm=name)
        assert ours.algorithm == name
        reference = ap.apprenticeship_learning(
            SEED_EXPERT, ap.ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), algorithm=name, eps=0.1
        )
        assert ours.margins == reference.margins
        assert (ours.history[1].mu_bar is None) == (name == "max_margin")
    assert "algorithm" not in inspect.signature(ap.projection).parameters
    assert "eps" in inspect.signature(ap.max_margin).parameters
