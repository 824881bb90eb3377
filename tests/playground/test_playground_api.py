"""The playground's HTTP API, through Starlette's test client, against the library itself."""

from __future__ import annotations

import io
import itertools
import json
import time
import warnings
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("httpx")

from playground_helpers import (
    GRID,
    SEED,
    Tab,
    TestClient,
    expert_error,
    exported_demonstrations,
    grid_tab,
    learner_model,
    library_world,
)

import apprenticeship as ap
from apprenticeship.playground import create_app, sessions


@pytest.fixture
def client() -> Iterator[TestClient]:
    with TestClient(create_app()) as test_client:
        yield test_client


@pytest.fixture
def tab(client: TestClient) -> Tab:
    return Tab(client)


# ---------------------------------------------------------------------- page and sessions
def test_page_static_files_and_health(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "apprenticeship playground" in page.text
    for name in ("main.js", "api.js", "worked.js", "grid.js", "maps.js", "charts.js", "style.css"):
        assert client.get(f"/static/{name}").status_code == 200, name
    assert "http" not in client.get("/").text.split("<body>")[0].replace("http-equiv", "")
    assert client.get("/api/health").json() == {"ok": True, "version": ap.__version__}
    assert client.get("/api/worked/seed").json()["responses"] == SEED["responses"]


def test_sessions_are_required_and_checked(client: TestClient) -> None:
    assert client.get("/api/grid").status_code == 400
    answer = client.get("/api/grid", headers={"X-Session": "not-a-session"})
    assert answer.status_code == 404 and "reload" in answer.json()["error"]
    assert client.get("/api/nowhere").status_code == 404
    assert client.get("/api/grid/config").status_code == 405


def test_least_recently_used_idle_session_is_dropped() -> None:
    with TestClient(create_app(max_sessions=2)) as client:
        first, second = Tab(client), Tab(client)
        second.get("/api/grid")
        Tab(client)
        closed = first.get("/api/grid", status=410)["error"]
        assert "closed to make room" in closed and "at most 2" in closed and "reload" in closed
        second.get("/api/grid")


def test_session_creation_is_rate_limited(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sessions, "SESSION_CREATION_PER_SECOND", 0.0)
    with TestClient(create_app()) as client:
        client.app.state.sessions._tokens = 2.0  # type: ignore[attr-defined]
        assert client.post("/api/session").status_code == 200
        assert client.post("/api/session").status_code == 200
        assert client.post("/api/session").status_code == 429


def test_stale_busy_sessions_can_be_dropped(monkeypatch: pytest.MonkeyPatch) -> None:
    with TestClient(create_app(max_sessions=1)) as client:
        tab = grid_tab(Tab(client))
        tab.post("/api/run/start", {"algorithm": "projection", "max_iterations": 3})
        assert client.post("/api/session").status_code == 503
        monkeypatch.setattr(sessions, "STALE_SESSION_SECONDS", 0.0)
        assert client.post("/api/session").status_code == 200
        assert "closed to make room" in tab.get("/api/grid", status=410)["error"]


def test_rate_limit_answers_429(tab: Tab, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sessions, "RATE_PER_SECOND", 0.0)
    store = tab.client.app.state.sessions  # type: ignore[attr-defined]
    store.get(tab.headers["X-Session"])._tokens = 2.0
    tab.get("/api/grid")
    tab.get("/api/grid")
    assert "slow down" in tab.get("/api/grid", status=429)["error"]


# ---------------------------------------------------------------------- worked example
@pytest.mark.parametrize("algorithm", ["projection", "max_margin"])
def test_worked_example_is_the_library_run(tab: Tab, algorithm: str) -> None:
    answer = tab.post("/api/worked", {**SEED, "algorithm": algorithm})
    inner = ap.ReplayInnerLoop(SEED["mu_0"], SEED["responses"])
    run = ap.projection if algorithm == "projection" else ap.max_margin
    result = run(SEED["mu_expert"], inner, eps=0.1, max_iterations=3)
    assert answer["margins"] == result.margins
    assert [round(t, 4) for t in answer["margins"]] == [0.7211, 0.3536, 0.0943]
    assert answer["mixture_weights"] == result.mixture_weights.tolist()
    assert answer["guarantee"] == result.guarantee
    mus = np.array([SEED["mu_0"], *SEED["responses"]])
    for entry in answer["iterations"]:
        hull = ap.nearest_point_in_hull(SEED["mu_expert"], mus[: entry["iteration"] + 1])
        assert entry["hull_point"] == hull.point.tolist()
        assert entry["hull_weights"] == hull.weights.tolist()
    if algorithm == "projection":
        step = ap.projection_step(SEED["mu_expert"], SEED["mu_0"], SEED["responses"][0])
        first = answer["iterations"][1]
        assert first["mu_bar"] == step.mu_bar.tolist() and first["step_margin"] == step.margin
        assert first["beta"] == 1.0 and abs(first["beta_unclipped"] - 0.27 / 0.145) < 1e-12
    else:
        step = ap.max_margin_step(SEED["mu_expert"], mus[:1])
        assert answer["iterations"][0]["next_weights"] == step.weights.tolist()


@pytest.mark.parametrize(
    "change",
    [
        {"mu_expert": [0.8]},
        {"mu_expert": "0.8, 0.6"},
        {"mu_0": [0.2, True]},
        {"responses": []},
        {"responses": [[0.5, 0.5]] * 21},
        {"responses": [[0.5, 0.5, 0.5]]},
        {"responses": [[0.5, 1e9]]},
        {"eps": -1},
        {"eps": "small"},
        {"algorithm": "simplex"},
    ],
)
def test_worked_example_refuses_bad_input(tab: Tab, change: dict[str, Any]) -> None:
    assert "error" in tab.post("/api/worked", {**SEED, **change}, status=400)


def test_malformed_bodies_are_4xx(tab: Tab) -> None:
    for payload in (b"{not json", b"[1, 2]", b'{"eps": NaN, "mu_expert": [0.8, 0.6]}', b"\xff\xfe"):
        answer = tab.client.post("/api/worked", content=payload, headers=tab.headers)
        assert answer.status_code == 400, payload
    huge = b'{"a": "' + b"x" * 300_000 + b'"}'
    assert tab.client.post("/api/worked", content=huge, headers=tab.headers).status_code == 413


# ---------------------------------------------------------------------- gridworld
@pytest.mark.parametrize(
    "change",
    [
        {"size": 65},
        {"size": 1},
        {"size": "16"},
        {"size": 16, "macrocell": 3},
        {"size": 64, "macrocell": 1},
        {"gamma": 1.0},
        {"slip": 1.5},
        {"seed": -1},
    ],
)
def test_grid_config_is_validated(tab: Tab, change: dict[str, Any]) -> None:
    assert "error" in tab.post("/api/grid/config", {**GRID, **change}, status=400)


def test_grid_config_and_reward_are_the_library_s(tab: Tab) -> None:
    world = tab.post("/api/grid/config", GRID)
    _, rng, weights = library_world(GRID)
    assert world["true_weights"] == weights.tolist()
    assert world["true_rewards"] == weights[ap.macrocell_of_states(8, 2)].tolist()
    assert world["n_features"] == 16 and world["n_trajectories"] == 0
    random = tab.post("/api/grid/reward", {"mode": "random"})
    assert random["true_weights"] == ap.sample_sparse_weights(16, rng).tolist()
    one = tab.post("/api/grid/reward", {"mode": "cell", "cell": 5, "value": -0.5})
    assert one["true_weights"][5] == -0.5
    every = tab.post("/api/grid/reward", {"mode": "weights", "weights": [0.1] * 16})
    assert every["true_weights"] == [0.1] * 16
    for bad in ({"mode": "cell", "cell": 16, "value": 1}, {"mode": "cell", "cell": 0, "value": 2},
                {"mode": "weights", "weights": [0.1] * 15}, {"mode": "paint"}):  # fmt: skip
        tab.post("/api/grid/reward", bad, status=400)
    assert tab.post("/api/grid/config", {"size": 64, "macrocell": 8})["n_features"] == 64


def test_demonstrated_steps_follow_the_noisy_dynamics(tab: Tab) -> None:
    tab.post("/api/grid/config", GRID)
    tab.post("/api/grid/demo/step", {"action": 1}, status=409)
    mdp, rng, _ = library_world(GRID)
    state = tab.post("/api/grid/demo/start", {"state": 9})["state"]
    actions = [1, 1, 2, "south", 3, 0, 0, "east"] * 3
    for action in actions:
        index = ap.playground.world.ACTIONS.index(action) if isinstance(action, str) else action
        expected = int(mdp.sample_next_states(np.array([state]), np.array([index]), rng)[0])
        answer = tab.post("/api/grid/demo/step", {"action": action})
        assert answer["state"] == expected
        state = expected
    for bad in ({"action": 4}, {"action": "up"}, {"action": 1.5}, {}):
        tab.post("/api/grid/demo/step", bad, status=400)
    world = tab.post("/api/grid/demo/finish")
    assert world["n_trajectories"] == 1 and world["n_transitions"] == len(actions)
    tab.post("/api/grid/demo/start", {"state": 64}, status=400)
    tab.post("/api/grid/demo/start", {})
    assert tab.post("/api/grid/demo/discard")["n_trajectories"] == 1
    assert tab.post("/api/grid/demo/clear")["n_trajectories"] == 0


def test_expert_demonstrations_and_their_caps(tab: Tab, tmp_path: Path) -> None:
    tab.post("/api/grid/config", GRID)
    tab.get("/api/export/demonstrations", status=409)
    tab.post("/api/grid/demo/expert", {"m": 7, "horizon": 30})
    mdp, rng, weights = library_world(GRID)
    expert = ap.policy_iteration(mdp, ap.FeatureWeights(weights)).policy
    expected = ap.rollout(mdp, expert, 7, 30, rng)
    demos = exported_demonstrations(tab, tmp_path)
    assert np.array_equal(demos.observations, expected.observations)
    assert np.array_equal(demos.actions, expected.actions)
    automatic = tab.post("/api/grid/demo/expert", {"m": 2})
    assert automatic["n_transitions"] == 7 * 30 + 2 * ap.truncation_horizon(0.9, 0.01)
    for bad in ({"m": 0}, {"m": 501}, {"horizon": 2001}, {"m": 500, "horizon": 1000}, {"m": "x"}):
        tab.post("/api/grid/demo/expert", bad, status=400)


# ---------------------------------------------------------------------- runs
def test_projection_steps_equal_the_library_run(tab: Tab, tmp_path: Path) -> None:
    grid_tab(tab)
    tab.post("/api/run/step", status=409)
    body = {"algorithm": "projection", "eps": 0.05, "max_iterations": 20}
    tab.post("/api/run/start", {**body, "stop_within_noise": False})
    events = []
    for _ in range(5):
        events += tab.post("/api/run/step")["events"]
    run = tab.get("/api/run")
    iterations = [event for event in run["events"] if event["type"] == "iteration"]
    assert [event["iteration"] for event in iterations] == list(range(6))
    grid, _, weights = library_world(GRID)
    demos = exported_demonstrations(tab, tmp_path)
    mdp = learner_model(grid, demos)
    mu_expert = ap.empirical_feature_expectations(demos, mdp, mdp.gamma)
    assert run["events"][0]["mu_expert"] == mu_expert.tolist()
    se = expert_error(mdp, demos)
    result = ap.projection(
        mu_expert, ap.TabularInnerLoop(mdp), eps=0.05, max_iterations=5, seed=0,
        expert_standard_error=se,
    )  # fmt: skip
    assert [event["margin_se"] for event in iterations] == result.margin_standard_errors
    assert [event["margin"] for event in iterations] == result.margins
    assert [event["mu"] for event in iterations] == result.feature_expectations.tolist()
    assert [event["weights"] for event in iterations[1:]] == [w.tolist() for w in result.weights]
    margins = result.margins
    assert all(later < earlier for earlier, later in itertools.pairwise(margins))
    last = iterations[-1]
    assert last["mixture_weights"] == result.mixture_weights.tolist()
    true = ap.FeatureWeights(weights)
    expected = ap.expected_return(mdp, result.mixture_policy(), true)
    assert last["mixture_value"] == pytest.approx(expected, rel=1e-12)
    tab.post("/api/run/cancel")
    assert tab.get("/api/run")["state"] == "cancelled"


@pytest.mark.parametrize("algorithm", ["projection", "max_margin", "mwal"])
def test_runs_to_the_end_equal_the_library(tab: Tab, tmp_path: Path, algorithm: str) -> None:
    grid_tab(tab)
    body = {"algorithm": algorithm, "eps": 0.5, "max_iterations": 8, "mode": "run"}
    tab.post("/api/run/start", body)
    run = tab.wait_done()
    assert run["state"] == "done"
    done = run["events"][-1]
    grid, _, weights = library_world(GRID)
    demos = exported_demonstrations(tab, tmp_path)
    mdp = learner_model(grid, demos)
    mu_expert = ap.empirical_feature_expectations(demos, mdp, 0.9)
    inner = ap.TabularInnerLoop(mdp)
    if algorithm == "mwal":
        result = ap.mwal(mu_expert, inner, eps=0.5, n_iterations=8, seed=0)
    else:
        run_library = ap.projection if algorithm == "projection" else ap.max_margin
        noise = {"expert_standard_error": expert_error(mdp, demos), "stop_within_noise": 1.96}
        result = run_library(mu_expert, inner, eps=0.5, max_iterations=8, seed=0, **noise)
    assert done["margins"] == result.margins
    assert done["stop_reason"] == result.stop_reason
    assert done["mixture_weights"] == result.mixture_weights.tolist()
    true = ap.FeatureWeights(weights)
    assert done["mixture_value"] == ap.expected_return(mdp, result.mixture_policy(), true)
    expert = ap.policy_iteration(mdp, true).policy
    assert done["expert_value"] == ap.expected_return(mdp, expert, true)
    answer = tab.client.get("/api/export/result", headers=tab.headers)
    assert answer.status_code == 200
    folder = tmp_path / "result"
    zipfile.ZipFile(io.BytesIO(answer.content)).extractall(folder)
    assert ap.ApprenticeshipResult.load(folder).margins == result.margins
    loaded = tab.client.post("/api/import/result", content=answer.content, headers=tab.headers)
    assert loaded.status_code == 200 and loaded.json()["margins"] == result.margins
    episode = tab.post("/api/run/rollout", {"steps": 25})
    assert len(episode["states"]) == 26 and episode["expert_value"] == done["expert_value"]


def test_maxent_steps_are_the_library_s(tab: Tab, tmp_path: Path) -> None:
    grid_tab(tab)
    tab.post("/api/run/start", {"algorithm": "maxent", "max_iterations": 20})
    tab.post("/api/run/step")
    tab.post("/api/run/step")
    stepped = [event for event in tab.get("/api/run")["events"] if event["type"] == "iteration"]
    assert [event["iteration"] for event in stepped] == [0, 1, 2]
    tab.post("/api/run/resume")
    run = tab.wait_done()
    assert run["state"] == "done"
    iterations = [event for event in run["events"] if event["type"] == "iteration"]
    # One plain maxent_irl call, L-BFGS never restarted: the page shows its every iterate.
    grid, _, weights = library_world(GRID)
    demos = exported_demonstrations(tab, tmp_path)
    mdp = learner_model(grid, demos)
    iterates: list[ap.MaxEntIterate] = []
    with warnings.catch_warnings():
        # Expected: the exported episodes are finite (a shift) and the expert deterministic.
        warnings.simplefilter("ignore", ap.MaxEntDivergenceWarning)
        warnings.simplefilter("ignore", ap.MaxEntShiftWarning)
        fitted = ap.maxent_irl(mdp, demos, max_iterations=20, callback=iterates.append)
    assert len(iterates) == fitted.iterations > 3
    assert [event["iteration"] for event in iterations] == list(range(fitted.iterations + 1))
    assert [event["weights"] for event in iterations[1:]] == [
        it.weights.tolist() for it in iterates
    ]
    assert iterations[-1]["weights"] == fitted.weights.tolist()
    assert iterations[1]["margin"] == pytest.approx(
        float(
            np.linalg.norm(demos_mu(mdp, demos) - ap.feature_expectations(mdp, iterates[0].policy))
        ),
        rel=1e-9,
    )
    done = run["events"][-1]
    assert done["iterations"] == fitted.iterations and done["converged"] == fitted.converged
    true = ap.FeatureWeights(weights)
    assert done["mixture_value"] == pytest.approx(ap.expected_return(mdp, fitted.policy, true))
    tab.get("/api/export/result", status=409)


def demos_mu(mdp: ap.TabularMDP, demos: ap.Demonstrations) -> np.ndarray:
    return ap.empirical_feature_expectations(demos, mdp, mdp.gamma)


def test_cancel_stops_maxent_between_iterates(tab: Tab) -> None:
    grid_tab(tab)
    tab.post("/api/run/start", {"algorithm": "maxent", "max_iterations": 20})
    tab.wait_for(("waiting",))
    assert tab.post("/api/run/cancel")["state"] == "cancelled"
    events = tab.get("/api/run")["events"]
    assert [event["type"] for event in events] == ["start", "iteration", "cancelled"]


def test_cancel_stops_a_long_run(tab: Tab) -> None:
    grid_tab(tab, size=32, macrocell=4)
    long = {"algorithm": "projection", "eps": 0.0, "max_iterations": 300}
    tab.post("/api/run/start", {**long, "stop_within_noise": False})
    tab.post("/api/grid/config", GRID, status=409)
    tab.post("/api/run/start", {"algorithm": "projection"}, status=409)
    tab.post("/api/grid/demo/expert", {"m": 1}, status=409)
    tab.post("/api/run/resume")
    time.sleep(0.3)
    state = tab.post("/api/run/cancel")
    assert state["state"] == "cancelled"
    events = tab.get("/api/run")["events"]
    assert events[-1]["type"] == "cancelled" and len(events) < 300
    tab.post("/api/run/step", status=409)
    tab.get("/api/export/result", status=409)
    tab.post("/api/run/start", {"algorithm": "max_margin", "max_iterations": 2, "mode": "run"})
    assert tab.wait_done()["state"] == "done"


def test_server_sent_events_carry_every_event(tab: Tab) -> None:
    grid_tab(tab)
    tab.get("/api/run/events", status=409)
    tab.post("/api/run/start", {"algorithm": "projection", "max_iterations": 4, "mode": "run"})
    tab.wait_done()
    session = tab.headers["X-Session"]
    answer = tab.client.get(f"/api/run/events?session={session}")
    assert answer.headers["content-type"].startswith("text/event-stream")
    streamed = [
        json.loads(line[len("data: ") :])
        for line in answer.text.splitlines()
        if line.startswith("data: ")
    ]
    assert streamed == tab.get("/api/run")["events"]
    assert streamed[0]["type"] == "start" and streamed[-1]["type"] == "done"
    later = tab.client.get(f"/api/run/events?session={session}&since=2").text
    assert later.count("data: ") == len(streamed) - 2
    tab.get("/api/run/events?since=x", status=400)


def test_two_tabs_do_not_share_anything(client: TestClient) -> None:
    first, second = Tab(client), Tab(client)
    first.post("/api/grid/config", GRID)
    second.post("/api/grid/config", {**GRID, "size": 16, "macrocell": 4})
    first.post("/api/grid/demo/expert", {"m": 10, "horizon": 40})
    assert second.get("/api/grid")["n_trajectories"] == 0
    mdp, rng, _ = library_world({**GRID, "size": 16, "macrocell": 4})
    state = second.post("/api/grid/demo/start", {"state": 0})["state"]
    five = {"algorithm": "projection", "max_iterations": 5, "stop_within_noise": False}
    first.post("/api/run/start", five)
    for _ in range(3):
        first.post("/api/run/step")
        following = int(mdp.sample_next_states(np.array([state]), np.array([2]), rng)[0])
        assert second.post("/api/grid/demo/step", {"action": 2})["state"] == following
        state = following
    second.get("/api/run", status=409)
    second.post("/api/grid/demo/finish")
    second.post("/api/grid/demo/expert", {"m": 10, "horizon": 40})
    second.post("/api/run/start", {"algorithm": "max_margin", "max_iterations": 3, "mode": "run"})
    assert second.wait_done()["events"][0]["algorithm"] == "max_margin"
    assert first.get("/api/run")["algorithm"] == "projection"
    assert first.get("/api/grid")["size"] == 8 and second.get("/api/grid")["size"] == 16
