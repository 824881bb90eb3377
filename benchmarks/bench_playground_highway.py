"""Playground benchmark: learning a two-minute highway drive, through the app.

``python benchmarks/bench_playground_highway.py [--algorithm projection] [--seeds 3]``: for
each of the paper's five styles, the planned expert drives 1,200 steps (two minutes at the
page's default 10 steps per second) in a fresh session, and ``POST /api/highway/learn/start``
then ``POST /api/highway/learn/step {"to_end": true}`` learn it on the exact 6,655-state model
(eps 0.5, stopping inside the noise floor of ``mu_E``). The table gives the iterations, the stop
reason, the wall time of the two requests (planning, exact ``mu``, the outer loop, JSON) and the
largest gap between the drive's and the learned mixture's Table 1 columns.
Target: under 5 s per drive (projection to eps on 6,655 states).
"""

from __future__ import annotations

import argparse
import time
import warnings

from apprenticeship.experiments.reproductions.highway import STYLES
from apprenticeship.playground import create_app

with warnings.catch_warnings():  # Starlette >= 1.x suggests httpx2 for its test client
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient


def main() -> None:
    """Parse the command line, run the measurement and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--algorithm", default="projection", choices=["projection", "max_margin", "mwal"]
    )
    parser.add_argument(
        "--seeds", type=int, default=1, help="sessions per style (each its own drive)"
    )
    args = parser.parse_args()
    print("| style | iterations | stop | learn s | largest column gap |")
    print("|---|---|---|---|---|")
    worst = 0.0
    with TestClient(create_app()) as client:
        for style in STYLES:
            for _ in range(args.seeds):
                session = client.post("/api/session").json()["session"]
                headers = {"X-Session": session}
                client.post("/api/highway/preset", json={"style": style}, headers=headers)
                start = time.perf_counter()
                body = {"algorithm": args.algorithm, "eps": 0.5, "max_iterations": 50}
                client.post("/api/highway/learn/start", json=body, headers=headers)
                answer = client.post(
                    "/api/highway/learn/step", json={"to_end": True}, headers=headers
                ).json()
                seconds = time.perf_counter() - start
                worst = max(worst, seconds)
                gap = max(
                    abs(a - b)
                    for a, b in zip(answer["mixture_row"], answer["expert_row"], strict=True)
                )
                print(f"| {style} | {answer['iterations']} | {answer['stop_reason']} | "
                      f"{seconds:.2f} | {gap:.4f} |")  # fmt: skip
    print(f"\nslowest: {worst:.2f} s (target < 5 s)")


if __name__ == "__main__":
    main()
