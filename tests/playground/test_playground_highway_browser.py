"""The highway mode and a first visit's path, in a real browser on a 1,280 x 800 screen.

A scripted driver presses the arrow keys at the page's pace, reading the road the page draws
(``window.playground.highway.state``): a *careful* one keeps to the right lane and moves over
when a car comes close ahead, a *colliding* one keeps left and steers into the nearest car
ahead. Each drive is learned with projection (exact planning) and the learned mixture's Table 1
row must match the drive within the noise floor the run stops in, while the two mixtures differ
in collisions and lanes. Skipped without Chromium locally, failed on CI (``browser_support``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from browser_support import LAPTOP, figures, fits_the_screen, open_page, require_browser, serve

require_browser()

from playwright.sync_api import Page  # noqa: E402

from apprenticeship.playground import create_app  # noqa: E402

pytestmark = pytest.mark.slow

#: The test drives at 20 steps per second for 30 seconds (600 steps), not the paper's 2 minutes.
PACE, SECONDS = 20, 30
COLUMNS = ("collision", "off L", "left", "middle", "right", "off R", "tailgating")
Driver = Callable[[dict[str, Any]], int]


def careful(state: dict[str, Any]) -> int:
    """Right lane; the middle lane while a car is within three cells ahead in the right lane."""
    close = state["cars"][2] is not None and -3 <= state["cars"][2] <= 0
    return 2 if close else 3


def colliding(state: dict[str, Any]) -> int:
    """Into the lane of the nearest car ahead (up to four cells); the left lane otherwise."""
    ahead = [(-rel, lane) for lane, rel in enumerate(state["cars"]) if rel is not None and rel < 0]
    near = [pair for pair in ahead if pair[0] <= 4]
    return min(near)[1] + 1 if near else 1


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    with serve(create_app()) as url:
        yield url


@pytest.fixture(scope="module")
def page(server: str) -> Iterator[Page]:
    with open_page(f"{server}?tab=highway") as tab:
        yield tab


def drive(page: Page, driver: Driver) -> float:
    """Drive one demonstration by key presses; the seconds from the first key press."""
    page.select_option("#hw-pace", str(PACE))
    page.select_option("#hw-length", str(SECONDS))
    page.focus("#hw-road")
    started = time.monotonic()
    last, steps = -1, PACE * SECONDS
    # No drive is on the road, so no state is drawn (a kept drive's last state is cleared).
    assert page.evaluate("window.playground.highway.state") is None
    page.keyboard.press("Space")
    page.wait_for_function(f"(window.playground.highway.state || {{t: {steps}}}).t < {steps}")
    while True:
        state = page.evaluate("window.playground.highway.state")
        if state["t"] >= steps:
            break
        if state["t"] == last:
            time.sleep(0.01)
            continue
        last = state["t"]
        target = driver(state)
        for _ in range(abs(target - state["target"])):
            page.keyboard.press("ArrowRight" if target > state["target"] else "ArrowLeft")
    page.wait_for_function("window.playground.highway.driveFps !== undefined", timeout=60_000)
    fps = page.evaluate("window.playground.highway.driveFps")  # averaged over the drive
    print(f"drive: {fps:.1f} frames per second")
    assert fps >= 30  # the display's rate is 60
    page.click("#hw-keep")
    return time.monotonic() - started


def learn(page: Page, index: int) -> dict[str, Any]:
    page.check(f"input[name=hw-drive][value='{index}']")
    page.select_option("#hw-algorithm", "projection")
    runs = page.evaluate("window.playground.highway.runs")
    page.click("#hw-learn")
    page.wait_for_function(f"window.playground.highway.runs > {runs}")
    page.click("#hw-end")
    page.wait_for_function("window.playground.highway.learn.finished")
    learned: dict[str, Any] = page.evaluate("window.playground.highway.learn")
    seconds = page.evaluate("window.playground.highway.learnSeconds")
    print(f"learning {learned['drive']}: {learned['iterations']} iterations in {seconds:.2f} s")
    return learned


def check_match(learned: dict[str, Any], gamma: float = 0.99) -> None:
    """The mixture's row equals the drive's within the noise floor the run stopped in."""
    assert learned["stop_reason"] in ("within noise", "margin <= eps"), learned["stop_reason"]
    margins = learned["margins"]
    # The mixture is the hull's nearest point to mu_E: no farther than the last margin t,
    # which the stop rule holds within eps + 1.96 se(t); a column moves by (1 - gamma) sqrt 2.
    floor = (1.0 - gamma) * math.sqrt(2.0) * max(margins[-1], learned["eps"])
    for name, ours, theirs, se in zip(
        COLUMNS,
        learned["mixture_row"],
        learned["expert_row"],
        learned["expert_row_se"],
        strict=True,
    ):
        assert abs(ours - theirs) <= floor + 1e-9, (name, ours, theirs, floor)
        assert abs(ours - theirs) <= 3.0 * se + 0.01, (name, ours, theirs, se)


def test_drive_learn_and_compare(page: Page, tmp_path: Path) -> None:
    assert page.is_visible("#try-highway")
    seconds = drive(page, careful)
    first = learn(page, 0)
    print(f"first key press to the learned mixture: {seconds:.1f} s at {PACE} steps/s")
    drive(page, colliding)
    second = learn(page, 1)
    check_match(first)
    check_match(second)
    careful_row, colliding_row = first["mixture_row"], second["mixture_row"]
    print("careful learned:", [round(v, 3) for v in careful_row])
    print("colliding learned:", [round(v, 3) for v in colliding_row])
    assert colliding_row[0] > careful_row[0] + 0.05  # collisions
    assert careful_row[4] > colliding_row[4] + 0.3  # the right lane
    assert colliding_row[2] > careful_row[2] + 0.2  # the left lane

    page.fill("#hw-compare", "20")
    page.click("#hw-play")
    page.wait_for_function("window.playground.highway.episode")
    time.sleep(2.0)
    episode = page.evaluate("window.playground.highway.episode")
    assert len(episode["frames"]) == 20 * PACE + 1
    assert page.locator("#hw-table tr.learned").count() == 1
    fits_the_screen(page, "#hw-play", "#hw-table", "#hw-margin", "#hw-weights", "#hw-learned")
    assert page.locator("#hw-margin .noise-band").count() == 1
    page.screenshot(path=str(figures(tmp_path) / "playground_highway.png"))


def test_preset_styles_and_mwal_caption(page: Page, tmp_path: Path) -> None:
    page.click("[data-style='right lane nice']")
    page.wait_for_function(
        "window.playground.highway.drives.at(-1).name === 'right lane nice (scripted)'"
    )
    row = page.evaluate("window.playground.highway.drives.at(-1).row")
    assert row[4] + row[5] > 0.9 and row[0] < 0.02  # right lane and off-road right, no crash
    index = page.evaluate("window.playground.highway.drives.length - 1")
    page.check(f"input[name=hw-drive][value='{index}']")
    page.select_option("#hw-algorithm", "mwal")
    page.fill("#hw-max", "40")
    runs = page.evaluate("window.playground.highway.runs")
    page.click("#hw-learn")
    page.wait_for_function(f"window.playground.highway.runs > {runs}")
    page.click("#hw-end")
    page.wait_for_function("window.playground.highway.learn.finished")
    learned = page.evaluate("window.playground.highway.learn")
    assert learned["stop_reason"] == "completed" and learned["iterations"] == 40
    caption = page.inner_text("#hw-margin-caption")
    assert "MWAL" in caption and "runs all" in caption
    weights = page.locator("#hw-weights rect").count()
    assert weights == 15
    page.screenshot(path=str(figures(tmp_path) / "playground_highway_mwal.png"))


def test_gridworld_first_visit(page: Page, tmp_path: Path) -> None:
    page.click("#tab-grid")
    assert page.is_visible("#try-grid")
    assert "e-9" not in page.text_content("#chart-margin")
    assert "no run yet" in page.text_content("#chart-margin")
    # Three hand demonstrations from corners, long enough to hold 99% of the discounted time
    # (90 steps at gamma 0.95): the apprentice is scored from those starts.
    canvas: Any = page.locator("#map-world").bounding_box()
    cell = canvas["width"] / 16
    corners = ((0, 0, "ArrowRight", "ArrowDown"), (15, 0, "ArrowLeft", "ArrowDown"),
               (0, 15, "ArrowRight", "ArrowUp"))  # fmt: skip
    for column, row, across, down in corners:
        position = {"x": (column + 0.5) * cell, "y": (row + 0.5) * cell}
        page.locator("#map-world").click(position=position)
        for key in [across, down] * 3 + [
            across,
            "ArrowLeft" if across == "ArrowRight" else "ArrowRight",
        ] * 42:
            page.keyboard.press(key)
        page.keyboard.press("Enter")
    page.wait_for_function(
        "document.getElementById('demo-count').textContent.startsWith('3 trajectories')"
    )
    page.uncheck("#run-noise")  # three very different demonstrations: a wide noise floor
    page.click("#run-start")
    page.wait_for_function("document.querySelectorAll('#iter-table tbody tr').length === 1")
    assert "(3 cells)" in page.inner_text("#margin-note")
    page.click("#run-resume")
    page.wait_for_function("document.getElementById('run-state').textContent.includes('done')")
    margins = [float(text) for text in page.locator("#iter-table td.margin").all_inner_texts()]
    assert min(margins) < 0.1 * max(margins)  # scored from their starts, they can be matched
    # The defaults with the optimal expert's 20 demonstrations stop inside the noise floor.
    page.click("#demo-clear")
    page.fill("#expert-m", "20")
    page.fill("#expert-h", "")
    page.click("#demo-expert")
    page.wait_for_function(
        "document.getElementById('demo-count').textContent.startsWith('20 trajectories')"
    )
    page.check("#run-noise")
    page.fill("#run-eps", "0.2")
    page.click("#run-start")
    page.wait_for_function("document.querySelectorAll('#iter-table tbody tr').length === 1")
    page.click("#run-resume")
    page.wait_for_function("document.getElementById('run-state').textContent.includes('done')")
    state = page.inner_text("#run-state")
    assert "within noise" in state or "margin <= eps" in state, state
    assert page.locator("#chart-margin .noise-band").count() == 1
    assert "noise floor" in page.inner_text("#margin-caption")
    page.click("#play")
    page.wait_for_function("document.getElementById('episode').textContent.length > 0")
    # A new run clears the last run's episode text; MaxEnt's chart has no eps line.
    page.select_option("#run-algorithm", "maxent")
    page.click("#run-start")
    page.wait_for_function("document.querySelectorAll('#iter-table tbody tr').length === 1")
    assert page.inner_text("#episode") == ""
    assert "ignores" in page.inner_text("#margin-caption")
    assert "\u03b5 =" not in page.text_content("#chart-margin")
    page.click("#run-cancel")
    page.select_option("#run-algorithm", "mwal")
    page.click("#run-start")
    page.wait_for_function("document.querySelectorAll('#iter-table tbody tr').length === 1")
    # the caption follows the run's state, which may arrive after its first table row
    page.wait_for_function(
        "document.querySelector('#margin-caption').innerText.includes('another quantity')",
        timeout=10_000,
    )
    assert "another quantity" in page.inner_text("#margin-caption")
    page.click("#run-cancel")
    fits_the_screen(page, "#play", "#chart-margin", "#perf-table", "#run-start")
    page.click("#tab-worked")
    assert page.is_visible("#try-worked")
    fits_the_screen(page, "#worked-svg", "#worked-table")


def test_an_evicted_tab_is_told(page: Page) -> None:
    browser = page.context.browser
    assert browser is not None
    with serve(create_app(max_sessions=2)) as url:
        context = browser.new_context(viewport=LAPTOP)
        tab = context.new_page()
        tab.goto(url)
        tab.wait_for_function("window.playground && window.playground.ready")
        for _ in range(2):  # two newer tabs: the idle first one is dropped
            assert tab.request.post(f"{url}api/session").ok
        tab.click("#demo-expert")
        tab.wait_for_selector("#closed-banner", timeout=5_000)
        text = tab.inner_text("#closed-banner")
        assert "closed to make room" in text and "reload" in text
        context.close()
