"""The playground's files (the library's formats), episodes and refusals of garbage."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("starlette")
pytest.importorskip("httpx")

from playground_helpers import GRID, Tab, TestClient, grid_tab

import apprenticeship as ap
from apprenticeship.playground import create_app


@pytest.fixture
def client() -> Iterator[TestClient]:
    with TestClient(create_app()) as test_client:
        yield test_client


@pytest.fixture
def tab(client: TestClient) -> Tab:
    return Tab(client)


# ---------------------------------------------------------------------- files
def test_demonstrations_round_trip_and_bad_uploads(tab: Tab, tmp_path: Path) -> None:
    grid_tab(tab, m=4, horizon=10)
    content = tab.client.get("/api/export/demonstrations", headers=tab.headers).content
    upload = tab.client.post("/api/import/demonstrations", content=content, headers=tab.headers)
    assert upload.status_code == 200 and upload.json()["n_trajectories"] == 8
    for payload in (b"", b"not a zip", content[: len(content) // 2]):
        answer = tab.client.post("/api/import/demonstrations", content=payload, headers=tab.headers)
        assert answer.status_code == 400
        assert str(tmp_path) not in answer.text and "/tmp" not in answer.text
    far = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1000], [1])])
    ap.save_demonstrations(far, tmp_path / "far.npz")
    payload = (tmp_path / "far.npz").read_bytes()
    answer = tab.client.post("/api/import/demonstrations", content=payload, headers=tab.headers)
    assert answer.status_code == 400 and "states" in answer.json()["error"]
    big = b"0" * (33 * 2**20)
    answer = tab.client.post("/api/import/demonstrations", content=big, headers=tab.headers)
    assert answer.status_code == 413


def _zip(members: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def test_bad_result_uploads_are_refused(tab: Tab) -> None:
    grid_tab(tab)
    tab.post("/api/run/start", {"algorithm": "projection", "max_iterations": 3, "mode": "run"})
    tab.wait_done()
    good = tab.client.get("/api/export/result", headers=tab.headers).content
    members = {n: zipfile.ZipFile(io.BytesIO(good)).read(n) for n in ("result.json", "arrays.npz")}
    bad_uploads = [
        b"not a zip",
        _zip({"result.json": members["result.json"]}),
        _zip({**members, "extra.txt": b"x"}),
        _zip({"../result.json": members["result.json"], "arrays.npz": members["arrays.npz"]}),
        _zip({"result.json": b"{}", "arrays.npz": members["arrays.npz"]}),
        _zip({"result.json": b"[1]", "arrays.npz": members["arrays.npz"]}),
        _zip({"result.json": members["result.json"], "arrays.npz": b"garbage"}),
    ]
    for payload in bad_uploads:
        answer = tab.client.post("/api/import/result", content=payload, headers=tab.headers)
        assert answer.status_code == 400, answer.text
    nested = _zip({f"run/{name}": data for name, data in members.items()})
    assert tab.client.post("/api/import/result", content=nested, headers=tab.headers).is_success
    for config, word in (
        ({"size": 16, "macrocell": 8}, "features"),
        ({"size": 16, "macrocell": 4}, "size"),
    ):
        tab.post("/api/grid/config", {**GRID, **config})
        answer = tab.client.post("/api/import/result", content=good, headers=tab.headers)
        assert answer.status_code == 400 and word in answer.json()["error"]


def test_rollout_needs_a_policy_and_caps_steps(tab: Tab) -> None:
    grid_tab(tab)
    tab.post("/api/run/rollout", {"steps": 10}, status=409)
    tab.post("/api/run/start", {"algorithm": "projection", "max_iterations": 5})
    tab.wait_for(("waiting",))
    episode = tab.post("/api/run/rollout", {"steps": 10})
    assert len(episode["states"]) == 11 and episode["component"] == 0
    tab.post("/api/run/rollout", {"steps": 2001}, status=400)
    tab.post("/api/run/cancel")


@pytest.mark.parametrize(
    "path",
    [
        "/api/grid/config",
        "/api/grid/reward",
        "/api/grid/demo/start",
        "/api/grid/demo/step",
        "/api/grid/demo/expert",
        "/api/run/start",
        "/api/run/rollout",
        "/api/worked",
    ],
)
def test_garbage_never_gives_a_500(tab: Tab, path: str) -> None:
    grid_tab(tab, m=2, horizon=5)
    bodies: list[Any] = [
        {"size": None, "state": None, "m": None, "steps": None},
        {"size": [8], "mode": 3, "action": {"x": 1}, "m": 1e300, "algorithm": None},
        {"size": -5, "state": -1, "cell": -1, "steps": -1, "eps": -1, "max_iterations": 0},
        {"size": 1e12, "state": 1e12, "horizon": 1e12, "max_iterations": 10**12},
        {"algorithm": "mwal", "eps": 0},
        {"mode": "weights", "weights": None},
    ]
    for body in bodies:
        answer = tab.client.post(path, json=body, headers=tab.headers)
        assert answer.status_code < 500, (path, body, answer.text)
        state = tab.client.get("/api/run", headers=tab.headers)
        if state.status_code == 200 and state.json()["state"] not in ("done", "cancelled", "error"):
            tab.post("/api/run/cancel")
