"""Standard errors of mu carried into the outer loop: the margin's standard error and its files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.algorithms.stopping import margin_standard_error
from apprenticeship.inner_loops.base import InnerLoopResponse

OLD_RESULT = Path(__file__).parent / "data" / "result_before_standard_errors"


class NoisyReplay:
    """Replayed responses that report a per-feature standard error."""

    gamma = None

    def __init__(self, mus: list[list[float]], errors: list[list[float]]) -> None:
        self.mus, self.errors, self.calls = np.array(mus), np.array(errors), 0

    @property
    def n_features(self) -> int:
        return int(self.mus.shape[1])

    def initial_policy(self) -> int:
        return 0

    def _response(self, index: int) -> InnerLoopResponse[int]:
        return InnerLoopResponse(index, self.mus[index], {}, self.errors[index])

    def evaluate(self, policy: int, rng: np.random.Generator) -> InnerLoopResponse[int]:
        return self._response(policy)

    def best_response(self, weights: np.ndarray, rng: np.random.Generator) -> Any:
        self.calls += 1
        return self._response(self.calls)


MUS = [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]]
ERRORS = [[0.01, 0.02], [0.03, 0.0], [0.02, 0.01]]
EXPERT_ERROR = np.array([0.005, 0.01])


def run(algorithm: str = "projection") -> ap.ApprenticeshipResult:
    return ap.apprenticeship_learning(
        np.array([0.8, 0.6]),
        NoisyReplay(MUS, ERRORS),
        algorithm=algorithm,  # type: ignore[arg-type]
        eps=0.0,
        max_iterations=2,
        seed=0,
        expert_standard_error=EXPERT_ERROR,
    )


def test_the_margin_standard_error_is_the_delta_method_bound_by_hand() -> None:
    result = run()
    mus = np.array(MUS)
    for record, weights in zip(
        result.history, [np.ones(1), np.array([0.0, 1.0]), np.array([0.0, 0.0, 1.0])], strict=True
    ):
        # Projection's mu_bar after these steps (beta = 1 each time, as the margins show).
        gap = np.array([0.8, 0.6]) - weights @ mus[: len(weights)]
        u = np.abs(gap) / np.linalg.norm(gap)
        variance = (u @ EXPERT_ERROR) ** 2 + sum(
            w**2 * (u @ np.array(e)) ** 2 for w, e in zip(weights, ERRORS, strict=False)
        )
        assert record.margin == pytest.approx(np.linalg.norm(gap))
        assert record.margin_standard_error == pytest.approx(math.sqrt(variance), rel=1e-12)
        assert np.array_equal(record.feature_standard_error, ERRORS[record.iteration])
    last = result.history[-1]
    half = 1.96 * last.margin_standard_error  # type: ignore[operator]
    assert last.margin_interval() == (max(last.margin - half, 0.0), last.margin + half)
    assert last.margin - half < 0  # clipped at 0: a margin cannot be negative


def test_max_margin_uses_the_hull_weights_and_exact_runs_report_none() -> None:
    result = run("max_margin")
    assert all(error is not None and error > 0 for error in result.margin_standard_errors)
    exact = ap.projection(
        np.array([0.8, 0.6]),
        ap.ReplayInnerLoop([0.2, 0.2], MUS),
        eps=0.0,
        max_iterations=2,
        seed=0,
    )
    assert exact.margin_standard_errors == [None, None, None]
    assert exact.history[0].margin_interval() is None


def test_a_margin_that_is_no_distance_to_the_combination_gets_no_standard_error() -> None:
    mus = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert (
        margin_standard_error(
            np.array([3.0, 0.0]), mus, np.array([0.0, 1.0]), 0.7, None, [None, np.ones(2)]
        )
        is None
    )


def test_the_interval_covers_the_true_margin_in_a_seeded_simulation() -> None:
    """One noisy feature, where the bound is the delta method itself.

    t_hat +/- 1.96 se_hat covers the true margin in about 95% of 4,000 draws.
    """
    rng = np.random.default_rng(0)
    mu_expert, mu_policy = np.array([3.0, 1.0]), np.array([1.0, 1.0])
    error = np.array([0.2, 0.0])
    truth = float(np.linalg.norm(mu_expert - mu_policy))
    covered = 0
    for _ in range(4_000):
        estimate_e = mu_expert + rng.normal(0.0, error)
        estimate_p = mu_policy + rng.normal(0.0, error)
        mus = estimate_p[None]
        t_hat = float(np.linalg.norm(estimate_e - estimate_p))
        se = margin_standard_error(estimate_e, mus, np.ones(1), t_hat, error, [error])
        assert se == pytest.approx(math.sqrt(2) * 0.2)
        covered += abs(t_hat - truth) <= 1.96 * se
    assert 0.935 <= covered / 4_000 <= 0.965


def test_correlated_features_stay_covered_by_the_bound() -> None:
    """Two perfectly correlated noisy features: the per-feature bound still covers ~95%."""
    rng = np.random.default_rng(1)
    mu_expert, error = np.array([2.0, 2.0]), np.array([0.1, 0.1])
    truth = float(np.linalg.norm(mu_expert))
    covered = 0
    for _ in range(2_000):
        estimate = mu_expert + rng.normal(0.0, 0.1) * np.ones(2)
        t_hat = float(np.linalg.norm(estimate))
        se = margin_standard_error(estimate, np.zeros((1, 2)), np.ones(1), t_hat, error, [None])
        covered += abs(t_hat - truth) <= 1.96 * se  # type: ignore[operator]
    assert covered / 2_000 >= 0.93


def test_the_new_history_fields_round_trip_through_the_result_files(tmp_path: Path) -> None:
    result = run()
    loaded = ap.ApprenticeshipResult.load(result.save(tmp_path / "run"))
    assert loaded == result
    assert loaded.margin_standard_errors == result.margin_standard_errors
    for before, after in zip(result.history, loaded.history, strict=True):
        assert np.array_equal(before.feature_standard_error, after.feature_standard_error)


def test_a_result_saved_before_standard_errors_existed_still_loads() -> None:
    old = ap.ApprenticeshipResult.load(OLD_RESULT)
    assert [round(t, 4) for t in old.margins] == [0.7211, 0.3536, 0.0943]
    assert old.margin_standard_errors == [None, None, None]
    assert all(record.feature_standard_error is None for record in old.history)


def test_bad_standard_errors_are_refused() -> None:
    with pytest.raises(ValueError, match="standard_error must be finite"):
        InnerLoopResponse(0, np.zeros(2), {}, np.array([-1.0, 0.0]))
    with pytest.raises(ValueError, match="expert_standard_error must hold 2"):
        ap.projection(
            np.array([0.8, 0.6]),
            NoisyReplay(MUS, ERRORS),
            eps=0.0,
            max_iterations=1,
            expert_standard_error=np.ones(3),
        )


def test_a_margin_within_its_noise_of_eps_stops_the_run() -> None:
    full = run()
    assert full.stop_reason == "max_iterations" and len(full.history) == 3
    z = 1.96
    within = [r.margin - z * r.margin_standard_error <= 0.0 for r in full.history]  # type: ignore[operator]
    assert within == [False, False, True]  # the last margin's interval reaches eps = 0
    stopped = ap.apprenticeship_learning(
        np.array([0.8, 0.6]), NoisyReplay(MUS, ERRORS), eps=0.0, max_iterations=10, seed=0,
        expert_standard_error=EXPERT_ERROR, stop_within_noise=z,
    )  # fmt: skip
    assert stopped.stop_reason == "within noise" and not stopped.converged
    assert stopped.margins == full.margins  # stopped at the first margin within the noise
    # A z so large that pi_0's margin already reaches eps: no best response is asked for.
    inner = NoisyReplay(MUS, ERRORS)
    at_once = ap.projection(np.array([0.8, 0.6]), inner, eps=0.0, seed=0,
                            expert_standard_error=EXPERT_ERROR, stop_within_noise=1e6)  # fmt: skip
    assert (at_once.stop_reason, inner.calls, len(at_once.history)) == ("within noise", 0, 1)
    # Exact responses carry no standard error: the option changes nothing.
    exact = ap.projection(np.array([0.8, 0.6]), ap.ReplayInnerLoop([0.2, 0.2], MUS), eps=0.0,
                          max_iterations=2, seed=0, stop_within_noise=z)  # fmt: skip
    assert exact.stop_reason == "max_iterations"
    with pytest.raises(ValueError, match="stop_within_noise must be a z-score >= 0"):
        ap.projection(np.array([0.8, 0.6]), inner, eps=0.0, stop_within_noise=-1.0)


def test_a_result_stopped_within_noise_saves_and_loads(tmp_path: Path) -> None:
    stopped = ap.projection(np.array([0.8, 0.6]), NoisyReplay(MUS, ERRORS), eps=0.0, seed=0,
                            expert_standard_error=EXPERT_ERROR, stop_within_noise=1.96)  # fmt: skip
    loaded = ap.ApprenticeshipResult.load(stopped.save(tmp_path / "run"))
    assert loaded.stop_reason == "within noise" and loaded == stopped


def test_the_mixture_keeps_pi_0_unless_it_beats_it_beyond_the_noise() -> None:
    from apprenticeship.algorithms.mixing import mixture_or_initial_policy

    # mu_E is the midpoint of the two responses: the hull reaches it (distance 0), while
    # t_0 = ||(0.1, 0.1)|| = 0.1414; u = (1, 1) / sqrt 2, so se(t_0) = sum |u_f| se_f.
    mus, expert = [[0.7, 0.5], [0.9, 0.7]], np.array([0.8, 0.6])

    def result(errors: list[list[float]], z: float | None) -> ap.ApprenticeshipResult:
        return ap.projection(expert, NoisyReplay(mus, errors), eps=0.0, max_iterations=1,
                             seed=0, keep_initial_within_noise=z)  # fmt: skip

    noisy = [[0.06, 0.06], [0.06, 0.06]]  # se(t_0) = 0.0849: t_0 = 1.667 se(t_0)
    precise = [[0.01, 0.01], [0.01, 0.01]]  # se(t_0) = 0.0141: t_0 = 10 se(t_0)
    assert result(noisy, 1.96).history[0].margin_standard_error == pytest.approx(0.12 / 2**0.5)
    np.testing.assert_allclose(result(noisy, 1.96).mixture_weights, [1.0, 0.0])
    np.testing.assert_allclose(result(noisy, None).mixture_weights, [0.5, 0.5], atol=1e-9)
    np.testing.assert_allclose(result(precise, 1.96).mixture_weights, [0.5, 0.5], atol=1e-9)
    # the threshold: z just above t_0 / se(t_0) = 5 / 3 keeps pi_0, z just below does not
    np.testing.assert_allclose(result(noisy, 1.67).mixture_weights, [1.0, 0.0])
    np.testing.assert_allclose(result(noisy, 1.66).mixture_weights, [0.5, 0.5], atol=1e-9)
    default = ap.projection(expert, NoisyReplay(mus, noisy), eps=0.0, max_iterations=1, seed=0)
    np.testing.assert_allclose(default.mixture_weights, [1.0, 0.0])
    # exact responses (no standard errors): the hull's weights whatever z
    exact = ap.projection(expert, ap.ReplayInnerLoop(mus[0], mus[1:]), eps=0.0, max_iterations=1)
    np.testing.assert_allclose(exact.mixture_weights, [0.5, 0.5], atol=1e-9)
    assert mixture_or_initial_policy([0.5, 0.5], expert, mus, None, 1.96).tolist() == [0.5, 0.5]
    with pytest.raises(ValueError, match="one mu per weight"):
        mixture_or_initial_policy([0.5, 0.5], expert, mus[:1], 0.1, 1.96)
    with pytest.raises(ValueError, match="keep_initial_within_noise must be a z-score"):
        result(noisy, -1.0)


@pytest.mark.parametrize("algorithm", ["projection", "max_margin"])
def test_a_mixture_kept_on_pi_0_within_the_noise_saves_and_loads(
    algorithm: str, tmp_path: Path
) -> None:
    # mu_0's error (0.5 per feature) dwarfs the hull's gain over pi_0: the mixture stays on
    # pi_0, whose margin t_0 exceeds the last margin, and the saved result must still load
    result = ap.apprenticeship_learning(
        np.array([0.8, 0.6]),
        NoisyReplay(MUS, [[0.5, 0.5], [0.01, 0.01], [0.01, 0.01]]),
        algorithm=algorithm,  # type: ignore[arg-type]
        eps=0.0,
        max_iterations=2,
        seed=0,
        expert_standard_error=EXPERT_ERROR,
    )
    assert result.mixture_weights.tolist() == [1.0, 0.0, 0.0]
    assert result.guarantee == pytest.approx(result.margins[0])
    assert result.guarantee > result.margins[-1]
    result.save(tmp_path / "run")
    loaded = ap.ApprenticeshipResult.load(tmp_path / "run")
    assert loaded.guarantee == pytest.approx(result.guarantee)
    assert loaded.mixture_weights.tolist() == [1.0, 0.0, 0.0]
