"""What a first visit to the gridworld used to trip over, checked through the API.

Hand demonstrations started anywhere are scored from their own starts; the default run stops
inside the noise floor of ``mu_E``; short demonstrations are flagged.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from playground_helpers import Tab, TestClient, expert_error, learner_model

import apprenticeship as ap
from apprenticeship.playground import create_app

CONFIG = {"size": 16, "macrocell": 4, "gamma": 0.95, "slip": 0.3, "seed": 0}


@pytest.fixture
def tab() -> Iterator[Tab]:
    with TestClient(create_app()) as client:
        tab = Tab(client)
        tab.post("/api/grid/config", CONFIG)
        yield tab


def corner_demonstrations(tab: Tab, steps: int) -> None:
    """Three demonstrations of ``steps`` moves from three corners (east, west, north)."""
    for state, action in ((0, 1), (15, 3), (240, 0)):
        tab.post("/api/grid/demo/start", {"state": state})
        for _ in range(steps):
            tab.post("/api/grid/demo/step", {"action": action})
        tab.post("/api/grid/demo/finish")


def test_hand_demonstrations_are_scored_from_their_own_starts(tab: Tab) -> None:
    corner_demonstrations(tab, 100)
    body = {"algorithm": "projection", "eps": 0.2, "max_iterations": 30, "mode": "run"}
    tab.post("/api/run/start", {**body, "stop_within_noise": False})
    run = tab.wait_done()
    header, done = run["events"][0], run["events"][-1]
    assert header["start_cells"] == 3 and header["mu_expert_fraction"] > 0.99
    margins = done["margins"]
    # The same demonstrations scored from the grid's uniform D: the trap the page fell into.
    mdp = ap.gridworld(16, 4, slip=0.3, gamma=0.95)
    session = tab.client.app.state.sessions.get(tab.headers["X-Session"])  # type: ignore[attr-defined]
    demos = session.world.demonstrations()
    mu_expert = ap.empirical_feature_expectations(demos, mdp, 0.95)
    uniform = ap.projection(mu_expert, ap.TabularInnerLoop(mdp), eps=0.2, max_iterations=30, seed=0)
    ours = ap.projection(
        mu_expert, ap.TabularInnerLoop(learner_model(mdp, demos)), eps=0.2, max_iterations=30,
        seed=0, expert_standard_error=expert_error(mdp, demos),
    )  # fmt: skip
    assert margins == ours.margins
    assert margins[-1] < 0.5 * uniform.margins[-1]


def test_the_default_run_stops_inside_the_noise_floor(tab: Tab) -> None:
    tab.post("/api/grid/demo/expert", {"m": 20})
    tab.post("/api/run/start", {"mode": "run"})  # the page's defaults but eps
    run = tab.wait_done()
    done = run["events"][-1]
    iterations = [event for event in run["events"] if event["type"] == "iteration"]
    assert done["stop_reason"] in ("within noise", "margin <= eps")
    assert run["noise_z"] == 1.96 and run["stop_within_noise"] is True
    last = iterations[-1]
    assert last["margin"] - 1.96 * last["margin_se"] <= run["eps"] or last["margin"] <= run["eps"]
    assert all(event["margin_se"] > 0 for event in iterations)


def test_short_demonstrations_are_flagged(tab: Tab) -> None:
    corner_demonstrations(tab, 6)
    tab.post("/api/run/start", {"algorithm": "projection"})
    header = tab.get("/api/run")["events"][0]
    assert header["mu_expert_fraction"] == pytest.approx(1 - 0.95**7, rel=1e-9)
    assert header["steps_for_95"] == int(np.ceil(np.log(0.05) / np.log(0.95)))
    tab.post("/api/run/cancel")
