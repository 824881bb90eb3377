"""stop_not_improving: a run whose margin does not fall warns once and stops."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.algorithms.stopping import margin_not_improving


def _flat_responses(n: int) -> list[list[float]]:
    """Responses that all land next to pi_0.

    Features that cannot tell the expert apart from what the learner finds (each moves mu by
    1e-4 towards mu_E = (1, 1)).
    """
    return [[1e-4 * (i + 1), 1e-4 * (i + 1)] for i in range(n)]


def test_a_flat_margin_warns_within_three_iterations_and_stops(tmp_path: Path) -> None:
    inner = ap.ReplayInnerLoop([0.0, 0.0], _flat_responses(20))
    with pytest.warns(ap.NotImprovingWarning, match=r"not fallen by 1% in 3 iterations") as caught:
        result = ap.projection([1.0, 1.0], inner, eps=0.01, max_iterations=20,
                               stop_not_improving=3)  # fmt: skip
    assert len(caught) == 1
    message = str(caught[0].message)
    assert "features" in message and "timesteps" in message and "pretrain" in message
    assert result.stop_reason == "not improving" and result.iterations == 3
    assert len(inner.requested_weights) == 3  # no inner-loop call after the warning
    assert ap.ApprenticeshipResult.load(result.save(tmp_path / "r")).stop_reason == "not improving"


def test_a_falling_margin_does_not_stop() -> None:
    # The tutorial's worked example: 0.7211 -> 0.3536 -> 0.0943 (halving each time).
    inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ap.NotImprovingWarning)
        result = ap.projection([0.8, 0.6], inner, eps=0.1, stop_not_improving=1)
    assert result.stop_reason == "margin <= eps"


def test_a_pi_0_that_already_meets_eps_is_flagged() -> None:
    inner = ap.ReplayInnerLoop([1.0, 1.0], [])
    with pytest.warns(ap.NotImprovingWarning, match="pi_0 already has a margin"):
        result = ap.projection([1.0, 1.0], inner, eps=0.01, stop_not_improving=3)
    assert result.converged and result.iterations == 0


def test_the_rule() -> None:
    assert margin_not_improving([1.0, 0.995, 0.991, 0.9901], 3)
    assert not margin_not_improving([1.0, 0.995, 0.991, 0.989], 3)  # 1.1% off
    assert not margin_not_improving([1.0, 1.0, 1.0], 3)  # not yet k iterations
    with pytest.raises(ValueError, match="stop_not_improving"):
        ap.projection([1.0], ap.ReplayInnerLoop([0.0], []), eps=0.1, stop_not_improving=0)
    assert np.isclose(ap.projection([1.0], ap.ReplayInnerLoop([1.0], []), eps=0.1).margins[0], 0)
