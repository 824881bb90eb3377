"""End to end in a real browser: Playwright driving Debian's Chromium against a live server.

The test demonstrates a trajectory by key presses, runs five projection iterations, checks the
page's margins against the library's (to the four decimals shown) and that they decrease,
measures the animation's frame rate and takes the screenshots the README shows
(``PLAYGROUND_UPDATE_FIGURES=1`` writes them to docs/figures), all on a 1,280 x 800 screen.
Without ``/usr/bin/chromium`` or Playwright it is skipped locally and fails on CI
(``CI=true``), where ``.ci/run`` installs both (see ``browser_support``).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from browser_support import figures as _figures
from browser_support import fits_the_screen, open_page, require_browser, serve
from playground_helpers import learner_model

import apprenticeship as ap

require_browser()

from playwright.sync_api import Page  # noqa: E402

from apprenticeship.playground import create_app  # noqa: E402


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    with serve(create_app()) as url:
        yield url


@pytest.fixture(scope="module")
def page(server: str) -> Iterator[Page]:
    with open_page(server) as tab:
        yield tab


def _table_margins(page: Page) -> list[str]:
    rows = page.locator("#iter-table tbody tr")
    pairs = [
        (int(rows.nth(k).get_attribute("data-iteration") or -1), rows.nth(k).locator("td.margin"))
        for k in range(rows.count())
    ]
    return [cell.inner_text() for _, cell in sorted(pairs, key=lambda pair: pair[0])]


def _demonstrations(page: Page, server: str, tmp_path: Path) -> ap.Demonstrations:
    session = page.evaluate("window.playground.session")
    answer = page.request.get(f"{server}api/export/demonstrations", headers={"X-Session": session})
    assert answer.ok
    path = tmp_path / "demos.npz"
    path.write_bytes(answer.body())
    return ap.load_demonstrations(path)


def test_demonstrate_learn_and_animate(page: Page, server: str, tmp_path: Path) -> None:
    page.click("#tab-grid")
    canvas = page.locator("#map-world")
    box: Any = canvas.bounding_box()
    cell = box["width"] / 16
    canvas.click(position={"x": 2.5 * cell, "y": 2.5 * cell})
    keys = ["ArrowRight"] * 6 + ["ArrowDown"] * 5 + ["d", "d", "s", "s", "ArrowRight", "s"]
    for key in keys:
        page.keyboard.press(key)
    page.keyboard.press("Enter")
    page.wait_for_function(
        "document.getElementById('demo-count').textContent.startsWith('1 trajectories')"
    )
    demos = _demonstrations(page, server, tmp_path)
    assert len(demos) == 1 and demos.n_transitions == len(keys)
    assert demos.observations[0] == 2 * 16 + 2

    page.fill("#expert-m", "20")
    page.fill("#expert-h", "100")
    page.click("#demo-expert")
    page.wait_for_function(
        "document.getElementById('demo-count').textContent.startsWith('21 trajectories')"
    )
    page.select_option("#run-algorithm", "projection")
    page.fill("#run-eps", "0.05")
    page.fill("#run-max", "30")
    page.uncheck("#run-noise")  # five full steps, not a stop inside the noise floor
    page.click("#run-start")
    page.wait_for_function("document.querySelectorAll('#iter-table tbody tr').length === 1")
    for k in range(5):
        page.click("#run-step")
        page.wait_for_function(
            f"document.querySelectorAll('#iter-table tbody tr').length === {k + 2}"
        )

    demos = _demonstrations(page, server, tmp_path)
    mdp = learner_model(ap.gridworld(16, 4, slip=0.3, gamma=0.95), demos)
    mu_expert = ap.empirical_feature_expectations(demos, mdp, mdp.gamma)
    result = ap.projection(mu_expert, ap.TabularInnerLoop(mdp), eps=0.05, max_iterations=5, seed=0)
    shown = _table_margins(page)
    assert shown == [f"{margin:.4f}" for margin in result.margins]
    values = [float(text) for text in shown]
    assert all(later < earlier for earlier, later in itertools.pairwise(values))
    ratio = float(page.inner_text("#perf-ratio"))
    assert 0 < ratio <= 1.0 + 1e-9

    page.click("#play")
    page.wait_for_function("window.playground.animation && window.playground.animation.frames > 60")
    time.sleep(1.0)
    stats = page.evaluate("window.playground.animation")
    print(f"animation: {stats['fps']:.1f} frames per second over {stats['frames']} frames")
    assert stats["fps"] >= 20
    fits_the_screen(page, "#play", "#chart-margin", "#perf-table", "#try-grid")
    page.screenshot(path=str(_figures(tmp_path) / "playground.png"))


def test_worked_example_shows_the_seed_margins(page: Page, tmp_path: Path) -> None:
    page.click("#tab-worked")
    page.wait_for_function("document.querySelectorAll('#worked-table tbody tr').length === 3")
    margins = page.locator("#worked-table td.margin").all_inner_texts()
    assert margins == ["0.7211", "0.3536", "0.0943"]
    inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
    expected = ap.projection([0.8, 0.6], inner, eps=0.1).margins
    assert margins == [f"{margin:.4f}" for margin in expected]
    page.click("#worked-next")
    assert "0.3536" in page.inner_text("#worked-explain")
    page.select_option("#worked-algorithm", "max_margin")
    page.wait_for_function(
        "document.getElementById('legend-mubar').textContent.includes('separating')"
    )
    assert page.locator("#worked-table td.margin").all_inner_texts() == margins
    page.select_option("#worked-algorithm", "projection")
    page.wait_for_function(
        "document.getElementById('legend-mubar').textContent.includes('running point')"
    )
    # Iteration 1 shows the segment, the orthogonal projection, w and the margin.
    assert page.inner_text("#worked-iter") == "iteration 1 of 2"
    page.screenshot(path=str(_figures(tmp_path) / "playground_worked.png"))
    assert np.isclose(float(margins[-1]), 0.0943)

    # Drag mu_E from (0.8, 0.6) to about (0.6, 0.75): the server recomputes with the library.
    box: Any = page.locator("#worked-svg").bounding_box()

    def screen(x: float, y: float) -> tuple[float, float]:
        scale = box["width"] / 560
        return box["x"] + (50 + 460 * x) * scale, box["y"] + (510 - 460 * y) * scale

    page.mouse.move(*screen(0.8, 0.6))
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(*screen(0.8 - 0.02 * k, 0.6 + 0.015 * k))
    page.mouse.up()
    page.wait_for_function(
        "Math.abs(window.playground.worked.points.mu_expert[0] - 0.6) < 0.01"
        " && Math.abs(window.playground.worked.points.mu_expert[1] - 0.75) < 0.01"
    )
    page.wait_for_timeout(300)
    sent = page.evaluate("window.playground.worked")
    points = sent["points"]
    inner = ap.ReplayInnerLoop(points["mu_0"], points["responses"])
    expected = ap.projection(points["mu_expert"], inner, eps=0.1, max_iterations=3).margins
    assert sent["margins"] == expected
    shown = page.locator("#worked-table td.margin").all_inner_texts()
    assert shown == [f"{margin:.4f}" for margin in expected] and shown != margins
