"""Hostile requests to the playground.

Zip bombs posted as demonstrations or results, JSON bodies nested thousands of levels deep, and
requests whose ``Host`` header is not this machine (DNS rebinding). Each is planted and must be
refused with a 4xx (never a 500) within a memory budget measured by tracemalloc (NumPy and zlib
report their allocations to it).
"""

from __future__ import annotations

import io
import json
import tracemalloc
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from playground_helpers import GRID, Tab, TestClient, grid_tab

import apprenticeship as ap
from apprenticeship.playground import create_app
from apprenticeship.playground.limits import MAX_DEMONSTRATION_BYTES, MAX_RESULT_ARRAY_BYTES

#: The bombs decompress to this many bytes of zeros (each compresses to about 100 kB).
BOMB_BYTES = 96 * 2**20
#: What refusing one may cost: a small multiple of the upload, far below the bomb.
MEMORY_BUDGET = 24 * 2**20


@pytest.fixture
def client() -> Iterator[TestClient]:
    with TestClient(create_app()) as test_client:
        yield test_client


@pytest.fixture
def tab(client: TestClient) -> Tab:
    return Tab(client)


def npz_with_bomb(arrays: dict[str, np.ndarray], bomb_name: str, dtype: str = "<i8") -> bytes:
    """An ``.npz`` holding ``arrays`` and, as ``bomb_name``, BOMB_BYTES of zeros.

    Streamed through deflate so that the test itself never holds them.
    """
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            if name != bomb_name:
                member = io.BytesIO()
                np.lib.format.write_array(member, np.asarray(array), allow_pickle=False)
                archive.writestr(f"{name}.npy", member.getvalue())
        count = BOMB_BYTES // np.dtype(dtype).itemsize
        header = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            header, {"descr": dtype, "fortran_order": False, "shape": (count,)}
        )
        with archive.open(f"{bomb_name}.npy", "w", force_zip64=True) as member:
            member.write(header.getvalue())
            chunk = bytes(2**20)
            for _ in range(BOMB_BYTES // len(chunk)):
                member.write(chunk)
    return buffer.getvalue()


def peak_memory(action: Callable[[], Any]) -> tuple[Any, int]:
    """``action()`` and the peak bytes it allocated (tracemalloc)."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        outcome = action()
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    return outcome, peak


def demonstration_arrays(tmp_path: Path) -> dict[str, np.ndarray]:
    demos = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1, 2], [1, 1])])
    path = tmp_path / "demos.npz"
    ap.save_demonstrations(demos, path)
    with np.load(path, allow_pickle=False) as stored:
        return {name: stored[name] for name in stored.files}


# ---------------------------------------------------------------------- zip bombs
def test_a_zip_bomb_posted_as_demonstrations_is_refused_within_the_memory_budget(
    tab: Tab, tmp_path: Path
) -> None:
    bomb = npz_with_bomb(demonstration_arrays(tmp_path), "observations")
    assert 100 * len(bomb) < BOMB_BYTES  # a small upload that expands 100-fold and more
    answer, peak = peak_memory(
        lambda: tab.client.post("/api/import/demonstrations", content=bomb, headers=tab.headers)
    )
    assert answer.status_code == 400, answer.text
    assert f"{MAX_DEMONSTRATION_BYTES:,}" in answer.json()["error"]
    assert peak < MEMORY_BUDGET, peak


def test_the_demonstrations_budget_admits_the_largest_set_a_session_may_hold(
    tab: Tab, tmp_path: Path
) -> None:
    # 1000 trajectories of 400 steps: the session caps (MAX_TRAJECTORIES, MAX_TRANSITIONS).
    states = np.random.default_rng(0).integers(0, 64, size=(1000, 401))
    demos = ap.Demonstrations.from_trajectories([ap.Trajectory(row, row[1:] % 4) for row in states])
    path = tmp_path / "largest.npz"
    ap.save_demonstrations(demos, path)
    grid_tab(tab, m=1, horizon=1)
    tab.post("/api/grid/demo/clear")
    answer = tab.client.post(
        "/api/import/demonstrations", content=path.read_bytes(), headers=tab.headers
    )
    assert answer.status_code == 200, answer.text
    assert answer.json()["n_trajectories"] == 1000


def saved_result_members(tab: Tab) -> dict[str, bytes]:
    grid_tab(tab, m=4, horizon=10)
    tab.post("/api/run/start", {"algorithm": "projection", "max_iterations": 2, "mode": "run"})
    tab.wait_done()
    exported = tab.client.get("/api/export/result", headers=tab.headers)
    assert exported.status_code == 200
    with zipfile.ZipFile(io.BytesIO(exported.content)) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def test_a_result_zip_whose_arrays_are_a_zip_bomb_is_refused_within_the_budget(
    tab: Tab,
) -> None:
    members = saved_result_members(tab)
    with np.load(io.BytesIO(members["arrays.npz"]), allow_pickle=False) as stored:
        arrays = {name: stored[name] for name in stored.files}
    nested = npz_with_bomb(arrays, "mu_expert", dtype="<f8")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("result.json", members["result.json"])
        archive.writestr("arrays.npz", nested)
    payload = buffer.getvalue()
    assert 100 * len(payload) < BOMB_BYTES
    answer, peak = peak_memory(
        lambda: tab.client.post("/api/import/result", content=payload, headers=tab.headers)
    )
    assert answer.status_code == 400, answer.text
    assert f"{MAX_RESULT_ARRAY_BYTES:,}" in answer.json()["error"]
    assert peak < MEMORY_BUDGET + 2 * len(nested), peak
    # The untouched result still loads: the budget refuses only what exceeds the page's caps.
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    answer = tab.client.post("/api/import/result", content=buffer.getvalue(), headers=tab.headers)
    assert answer.status_code == 200, answer.text


# ---------------------------------------------------------------------- deep JSON
def json_post_paths(client: TestClient) -> list[str]:
    """Every POST endpoint that reads a JSON body (uploads read bytes)."""
    paths = []
    for route in client.app.routes:  # type: ignore[attr-defined]
        methods = getattr(route, "methods", None) or set()
        if "POST" in methods and "/import/" not in route.path and route.path != "/api/session":
            paths.append(route.path)
    assert len(paths) >= 12
    return paths


@pytest.mark.parametrize("depth", [2000, 100_000, 17])
def test_deeply_nested_json_bodies_get_a_400_on_every_json_endpoint(tab: Tab, depth: int) -> None:
    grid_tab(tab, m=2, horizon=5)
    body = '{"size": ' + "[" * depth + "]" * depth + "}"
    for path in json_post_paths(tab.client):
        answer = tab.client.post(
            path,
            content=body.encode(),
            headers={**tab.headers, "content-type": "application/json"},
        )
        assert answer.status_code == 400, (path, answer.status_code, answer.text[:200])
        assert "nests deeper than" in answer.json()["error"], path


def test_the_page_s_own_bodies_are_shallow_enough(tab: Tab) -> None:
    # The worked example posts a list of points: three levels, well within the cap.
    points = {
        "mu_expert": [0.8, 0.6],
        "mu_0": [0.2, 0.2],
        "eps": 0.1,
        "responses": [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]],
    }
    answer = tab.client.post("/api/worked", content=json.dumps(points), headers=tab.headers)
    assert answer.status_code == 200, answer.text


# ---------------------------------------------------------------------- DNS rebinding
@pytest.mark.parametrize(
    ("host", "status"),
    [
        ("127.0.0.1:8765", 200),
        ("localhost:8765", 200),
        ("LOCALHOST:8765", 200),
        ("[::1]:8765", 200),
        ("evil.example:8765", 400),
        ("evil.example", 400),
        ("127.0.0.1:8766", 400),
        ("127.0.0.1", 400),
        ("127.0.0.1.evil.example:8765", 400),
        ("localhost.:8765", 400),
        ("[::1]", 400),
        ("[::1:8765", 400),
        ("127.0.0.1:8765:1", 400),
        ("", 400),
    ],
)
def test_only_the_loopback_names_on_the_bound_port_are_answered(host: str, status: int) -> None:
    with TestClient(create_app(port=8765), base_url="http://127.0.0.1:8765") as client:
        answer = client.get("/api/health", headers={"host": host})
        assert answer.status_code == status, (host, answer.text)
        session = client.post("/api/session", headers={"host": host})
        assert session.status_code == status
        if status == 400:
            assert "Host header" in answer.json()["error"]


def test_a_host_the_server_was_bound_to_is_answered_too() -> None:
    with TestClient(create_app(port=80, host="192.168.1.5")) as client:
        assert client.get("/api/health", headers={"host": "192.168.1.5"}).status_code == 200
        assert client.get("/api/health", headers={"host": "10.0.0.1"}).status_code == 400


def test_the_default_test_host_is_refused() -> None:
    # Starlette's own default Host, "testserver", is no loopback name.
    from starlette.testclient import TestClient as StarletteTestClient

    with StarletteTestClient(create_app()) as client:
        assert client.get("/api/health").status_code == 400
    assert GRID["size"] == 8  # the shared configuration is untouched by these tests
