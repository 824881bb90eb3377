"""Playground benchmark: one learning iteration on a 32 x 32 gridworld, through the app.

``python benchmarks/bench_playground.py [--iterations 10] [--size 32] [--http]``:
a session
configures a ``size x size`` paper gridworld (``size / 8`` macrocells: 64 features,
gamma 0.99), the optimal expert demonstrates 50 trajectories of 917 steps, and each algorithm
starts a run in step mode; each ``POST /api/run/step`` (which answers once the iteration's event
is published) is timed end to end: the request, the library's iteration (planning, exact ``mu``,
the outer step; the "library ms" column), the page's maps (the iteration's exact occupancy,
the mixture so far, the learned reward, the policy's arrows) and the JSON of the answer.
In process through Starlette's test client by default, or over real HTTP to a uvicorn server on
127.0.0.1 with ``--http``.
Target: under 100 ms per iteration for projection and max-margin at 32 x 32.
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time
import warnings
from typing import Any

from apprenticeship.playground import create_app

with warnings.catch_warnings():  # Starlette >= 1.x suggests httpx2 for its test client
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient

ALGORITHMS = ("projection", "max_margin", "mwal", "maxent")


def _client(http: bool) -> tuple[Any, Any]:
    """A client to an app (in process, or a uvicorn server) and a function that stops it."""
    if not http:
        client = TestClient(create_app())
        return client, client.close
    import socket

    import httpx
    import uvicorn

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = uvicorn.Server(
        uvicorn.Config(create_app(), host="127.0.0.1", port=port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60)

    def stop() -> None:
        client.close()
        server.should_exit = True
        thread.join(10)

    return client, stop


def bench(client: Any, algorithm: str, size: int, iterations: int) -> dict[str, float]:
    """Median and worst time of one iteration of ``algorithm`` through the app."""
    headers = {"X-Session": client.post("/api/session").json()["session"]}
    config = {"size": size, "macrocell": size // 8, "gamma": 0.99, "seed": 1}
    client.post("/api/grid/config", json=config, headers=headers).raise_for_status()
    expert = {"m": 50}  # the page's default length: truncation costs <= 0.01 (917 steps)
    client.post("/api/grid/demo/expert", json=expert, headers=headers).raise_for_status()
    body: dict[str, Any] = {"algorithm": algorithm, "max_iterations": iterations + 1}
    if algorithm in ("projection", "max_margin"):
        body["eps"] = 0.0  # never stop early
    client.post("/api/run/start", json=body, headers=headers).raise_for_status()
    while client.get("/api/run", headers=headers).json()["state"] != "waiting":  # iteration 0
        time.sleep(0.01)
    times, server, sizes = [], [], []
    for _ in range(iterations):
        if client.get("/api/run", headers=headers).json()["state"] == "done":
            break  # MaxEnt's L-BFGS may stop (converge or diverge) within the iterations
        start = time.perf_counter()
        answer = client.post("/api/run/step", json={}, headers=headers)
        times.append(time.perf_counter() - start)
        answer.raise_for_status()
        events = answer.json()["events"]
        server.extend(event["seconds"] for event in events if event["type"] == "iteration")
        sizes.append(len(answer.content))
    client.post("/api/run/cancel", json={}, headers=headers)
    return {
        "median_ms": 1000 * statistics.median(times),
        "max_ms": 1000 * max(times),
        "compute_ms": 1000 * statistics.median(server),
        "kib": statistics.median(sizes) / 1024,
    }


def main() -> None:
    """Parse the command line, run the measurement and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--size", type=int, default=32)
    parser.add_argument("--http", action="store_true", help="over HTTP to a uvicorn server")
    args = parser.parse_args()
    client, stop = _client(args.http)
    transport = "HTTP (uvicorn, 127.0.0.1)" if args.http else "in process (TestClient)"
    print(f"{args.size} x {args.size} gridworld, 64 features, gamma 0.99, {transport}")
    print(f"{args.iterations} iterations per algorithm after iteration 0; times per iteration\n")
    print("| algorithm | median ms | max ms | library ms | answer KiB |")
    print("|---|---|---|---|---|")
    try:
        for algorithm in ALGORITHMS:
            row = bench(client, algorithm, args.size, args.iterations)
            print(
                f"| {algorithm} | {row['median_ms']:.1f} | {row['max_ms']:.1f} | "
                f"{row['compute_ms']:.1f} | {row['kib']:.0f} |"
            )
    finally:
        stop()


if __name__ == "__main__":
    main()
