"""Shared helpers of the playground's API tests: a browser tab as a client, the library's world."""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

with warnings.catch_warnings():  # Starlette >= 1.x suggests httpx2 for its test client
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient as StarletteTestClient

import apprenticeship as ap

__all__ = [
    "GRID",
    "SEED",
    "Tab",
    "TestClient",
    "exported_demonstrations",
    "grid_tab",
    "learner_model",
    "library_world",
]

SEED = {
    "mu_expert": [0.8, 0.6],
    "mu_0": [0.2, 0.2],
    "responses": [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]],
    "eps": 0.1,
}
GRID = {"size": 8, "macrocell": 2, "gamma": 0.9, "slip": 0.3, "seed": 3}


class TestClient(StarletteTestClient):
    """Starlette's test client addressed as a browser addresses the playground.

    Its ``Host`` header (``127.0.0.1``) passes the app's allowlist, which refuses
    ``testserver``.
    """

    __test__ = False  # not a test class for pytest

    def __init__(self, app: Any, base_url: str = "http://127.0.0.1", **options: Any) -> None:
        super().__init__(app, base_url=base_url, **options)


class Tab:
    """One browser tab: a client with its own session header."""

    def __init__(self, client: TestClient) -> None:
        self.client = client
        answer = client.post("/api/session")
        assert answer.status_code == 200
        self.headers = {"X-Session": answer.json()["session"]}

    def post(self, path: str, body: Any = None, status: int = 200) -> Any:
        answer = self.client.post(path, json=body if body is not None else {}, headers=self.headers)
        assert answer.status_code == status, answer.text
        return answer.json()

    def get(self, path: str, status: int = 200) -> Any:
        answer = self.client.get(path, headers=self.headers)
        assert answer.status_code == status, answer.text
        return answer.json()

    def wait_done(self, timeout: float = 60.0) -> dict[str, Any]:
        return self.wait_for(("done", "cancelled", "error"), timeout)

    def wait_for(self, states: tuple[str, ...], timeout: float = 60.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            state = self.get("/api/run")
            if state["state"] in states:
                return state
            time.sleep(0.02)
        raise AssertionError(f"the run did not reach {states}")


def grid_tab(tab: Tab, m: int = 10, horizon: int = 40, **config: Any) -> Tab:
    tab.post("/api/grid/config", {**GRID, **config})
    tab.post("/api/grid/demo/expert", {"m": m, "horizon": horizon})
    return tab


def library_world(config: dict[str, Any]) -> tuple[ap.TabularMDP, np.random.Generator, np.ndarray]:
    """The model, generator and true weights a session builds for ``config``."""
    mdp = ap.gridworld(
        config["size"], config["macrocell"], slip=config["slip"], gamma=config["gamma"]
    )
    rng = np.random.default_rng(config["seed"])
    weights = ap.sample_sparse_weights(mdp.n_features, rng)
    return mdp, rng, weights


def exported_demonstrations(tab: Tab, tmp_path: Path) -> ap.Demonstrations:
    answer = tab.client.get("/api/export/demonstrations", headers=tab.headers)
    assert answer.status_code == 200
    path = tmp_path / "demos.npz"
    path.write_bytes(answer.content)
    return ap.load_demonstrations(path)


def learner_model(mdp: ap.TabularMDP, demos: ap.Demonstrations) -> ap.TabularMDP:
    """The grid a run scores its apprentice on.

    ``mdp`` started from the demonstrations' first states (their empirical start distribution),
    built here independently of the app.
    """
    starts = np.zeros(mdp.n_states)
    for trajectory in demos:
        starts[int(trajectory.observations[0])] += 1.0 / len(demos)
    return ap.TabularMDP(mdp.transitions, mdp.features, starts, mdp.gamma)


def expert_error(mdp: ap.TabularMDP, demos: ap.Demonstrations) -> np.ndarray:
    """The standard error of ``mu_E`` per feature: per-trajectory sums' sd over ``sqrt(m)``."""
    sums = ap.discounted_feature_sums(demos, mdp, mdp.gamma)
    return np.asarray(sums.std(axis=0, ddof=1) / np.sqrt(len(demos)))
