"""The highway mode's API: drives are sample paths of the exact model, learning is the library's.

Every number is checked against the library computed independently here: the session's
generator (seed 0) replayed through ``sample_initial_states`` / ``sample_next_states``, the
planned style experts, and projection / max-margin / MWAL on the model started from the
drive's own state distribution.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from playground_helpers import Tab, TestClient

import apprenticeship as ap
from apprenticeship.experiments.reproductions.highway import STYLES
from apprenticeship.playground import create_app
from apprenticeship.worlds import highway

GAMMA = 0.99


@pytest.fixture
def tab() -> Iterator[Tab]:
    with TestClient(create_app()) as client:
        yield Tab(client)


def columns(mu: np.ndarray) -> list[float]:
    """Table 1's columns and tailgating: collision, the five positions, a car one cell ahead."""
    scaled = (1.0 - GAMMA) * math.sqrt(2.0) * mu
    return [scaled[12], *scaled[:5], scaled[11]]


def time_average(states: np.ndarray, mdp: ap.TabularMDP) -> np.ndarray:
    phi = mdp.features.toarray()
    return np.asarray(phi[states].mean(axis=0) / (1.0 - GAMMA))


def batch_means_error(states: np.ndarray, mdp: ap.TabularMDP) -> np.ndarray:
    phi = mdp.features.toarray()
    means = np.array([phi[block].mean(axis=0) for block in np.array_split(states, 12)])
    return np.asarray(means.std(axis=0, ddof=1) / math.sqrt(12) / (1.0 - GAMMA))


def drive(tab: Tab, actions: list[int]) -> list[dict[str, object]]:
    frames = [tab.post("/api/highway/drive/start")]
    frames += [tab.post("/api/highway/drive/step", {"action": a}) for a in actions]
    return frames


def test_a_drive_is_a_sample_path_of_the_model(tab: Tab) -> None:
    tab.post("/api/highway/drive/step", {"action": 1}, status=409)
    actions = [2] * 30 + [0] * 30 + [4] * 10
    frames = drive(tab, actions)
    mdp = ap.highway_mdp()
    rng = np.random.default_rng(0)
    states = [int(mdp.sample_initial_states(1, rng)[0])]
    for action in actions:
        states.append(
            int(mdp.sample_next_states(np.array([states[-1]]), np.array([action]), rng)[0])
        )
    assert [frame["state"] for frame in frames] == states
    assert frames[0]["position"] == 2 and frames[0]["t"] == 0  # where the model starts
    position, lanes = highway.decode(states)
    assert [frame["position"] for frame in frames] == position.tolist()
    for frame, codes in zip(frames, lanes, strict=True):
        assert frame["cars"] == [None if c == highway.NO_CAR else int(c) - 7 for c in codes]
    assert frames[30]["position"] == 3 and frames[-1]["position"] == 4
    tab.post("/api/highway/drive/step", {"action": 5}, status=400)
    tab.post("/api/highway/drive/step", {"action": "left"}, status=400)
    summary = tab.post("/api/highway/drive/keep")
    (kept,) = summary["drives"]
    assert kept["name"] == "your drive 1" and kept["steps"] == len(actions)
    visited = np.array(states)
    assert kept["row"] == pytest.approx(columns(time_average(visited, mdp)), abs=1e-12)
    assert kept["row_se"] == pytest.approx(columns(batch_means_error(visited, mdp)), abs=1e-12)
    assert summary["driving"] is None


def test_short_drives_cannot_be_kept(tab: Tab) -> None:
    drive(tab, [1] * 10)
    assert "at least 60 steps" in tab.post("/api/highway/drive/keep", status=409)["error"]
    tab.post("/api/highway/drive/discard")
    assert tab.get("/api/highway")["drives"] == []
    tab.post("/api/highway/learn/start", status=409)
    tab.post("/api/highway/learn/step", status=409)
    tab.post("/api/highway/preset", {"style": "reckless"}, status=400)


def test_a_preset_is_the_planned_expert_driving(tab: Tab) -> None:
    summary = tab.post("/api/highway/preset", {"style": "nasty", "steps": 300})
    mdp = ap.highway_mdp()
    expert = ap.policy_iteration(mdp, np.asarray(STYLES["nasty"]), evaluation_sweeps=20).policy
    demo = ap.rollout(mdp, expert, 1, 300, np.random.default_rng(0))
    (row,) = summary["drives"]
    assert row["name"] == "nasty (scripted)" and row["steps"] == 300
    assert row["row"] == pytest.approx(columns(time_average(demo.observations, mdp)), abs=1e-12)
    assert row["row"][0] > 0.05  # the nasty expert hits cars
    replay = tab.post("/api/highway/replay", {"drive": 0})
    assert [frame["state"] for frame in replay["frames"]] == demo.observations.tolist()


@pytest.mark.parametrize("algorithm", ["projection", "max_margin"])
def test_stepping_equals_the_library_run(tab: Tab, algorithm: str) -> None:
    tab.post("/api/highway/preset", {"style": "right lane nasty"})
    replay = tab.post("/api/highway/replay")
    states = np.array([frame["state"] for frame in replay["frames"]])
    body = {"algorithm": algorithm, "eps": 0.5, "max_iterations": 50}
    answer = tab.post("/api/highway/learn/start", body)
    events = answer["events"]
    while not answer["finished"]:
        answer = tab.post("/api/highway/learn/step")
        events += answer["events"]
    base = ap.highway_mdp()
    counts = np.bincount(states, minlength=highway.N_STATES) / states.size
    learner = ap.highway_mdp(initial=counts)
    mu_expert = time_average(states, base)
    se = batch_means_error(states, base)
    run = ap.projection if algorithm == "projection" else ap.max_margin
    result = run(
        mu_expert, ap.TabularInnerLoop(learner), eps=0.5, max_iterations=50, seed=0,
        expert_standard_error=se, stop_within_noise=1.96,
    )  # fmt: skip
    assert [event["iteration"] for event in events] == list(range(result.iterations + 1))
    assert [event["margin"] for event in events] == pytest.approx(result.margins, rel=1e-9)
    assert answer["stop_reason"] == result.stop_reason
    assert answer["stop_reason"] in ("within noise", "margin <= eps")
    last = events[-1]
    assert last["margin"] - 1.96 * last["margin_se"] <= 0.5 or last["margin"] <= 0.5
    assert answer["expert_row"] == pytest.approx(columns(mu_expert), abs=1e-12)
    mixture = result.mixture_feature_expectations
    assert answer["mixture_row"] == pytest.approx(columns(mixture), abs=1e-9)
    assert answer["mixture_weights"] == pytest.approx(result.mixture_weights.tolist(), abs=1e-9)
    assert len(last["weights"]) == highway.N_FEATURES
    tab.post("/api/highway/learn/step", status=409)  # the run is over


def test_mwal_steps_to_its_last_iteration(tab: Tab) -> None:
    tab.post("/api/highway/preset", {"style": "middle lane", "steps": 600})
    answer = tab.post("/api/highway/learn/start", {"algorithm": "mwal", "max_iterations": 6})
    assert [event["iteration"] for event in answer["events"]] == [0]
    answer = tab.post("/api/highway/learn/step")
    assert [event["iteration"] for event in answer["events"]] == [1]
    answer = tab.post("/api/highway/learn/step", {"to_end": True})
    assert [event["iteration"] for event in answer["events"]] == [2, 3, 4, 5, 6]
    assert answer["finished"] and answer["stop_reason"] == "completed"
    assert answer["iterations"] == 6 and answer["mixture_weights"][0] == 0.0
    assert answer["mixture_weights"][1:] == pytest.approx([1 / 6] * 6)
    assert tab.post("/api/highway/learn/start", {"algorithm": "mwal", "eps": 0}, status=400)


def test_the_learned_driver_starts_where_the_drive_did(tab: Tab) -> None:
    tab.post("/api/highway/learned", {"steps": 5}, status=409)
    tab.post("/api/highway/preset", {"style": "nice"})
    tab.post("/api/highway/learn/start", {})
    tab.post("/api/highway/learn/step", {"to_end": True})
    first = tab.post("/api/highway/replay")["frames"][0]["state"]
    episode = tab.post("/api/highway/learned", {"steps": 40})
    assert len(episode["frames"]) == 41 and episode["frames"][0]["state"] == first
    assert len(episode["row"]) == 7 and abs(sum(episode["row"][1:6]) - 1.0) < 1e-9
