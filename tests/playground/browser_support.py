"""What the browser tests share: Debian's Chromium, the skip-or-fail rule, a live server.

Playwright drives ``/usr/bin/chromium`` (``PLAYGROUND_CHROMIUM`` overrides it; Playwright's own
browser download is never used). Without it, or without Playwright and uvicorn, a browser test
module is skipped locally and fails on CI (``CI=true``), where ``.ci/run`` installs both.
Screenshots go to pytest's temporary folder, or to docs/figures with
``PLAYGROUND_UPDATE_FIGURES=1``.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = Path(os.environ.get("PLAYGROUND_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: The laptop screen every figure must fit (no sideways scroll, results above the fold).
LAPTOP = {"width": 1280, "height": 800}
DOC_FIGURES = Path(__file__).resolve().parents[2] / "docs" / "figures"
UPDATE_FIGURES = os.environ.get("PLAYGROUND_UPDATE_FIGURES") == "1"
ON_CI = os.environ.get("CI", "").lower() == "true"


def figures(tmp_path: Path) -> Path:
    """Where screenshots go (docs/figures only on request, so a test run changes nothing)."""
    folder = DOC_FIGURES if UPDATE_FIGURES else tmp_path
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def require_browser() -> None:
    """Skip the calling test module (fail on CI) without Chromium, Playwright or uvicorn."""
    reason = None
    try:
        import playwright.sync_api  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError as error:  # pragma: no cover - depends on the environment
        reason = f"the browser test needs playwright and uvicorn ({error})"
    if reason is None and not CHROMIUM.exists():  # pragma: no cover - depends on the environment
        reason = f"no Chromium at {CHROMIUM} (apt-get install chromium)"
    if reason is None:
        return
    if ON_CI:
        pytest.fail(f"CI=true but {reason}; .ci/run must install it", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextmanager
def serve(app: Any) -> Iterator[str]:
    """Run ``app`` under uvicorn on a free local port; yields its base URL."""
    import uvicorn

    port = _free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
    instance = uvicorn.Server(config)
    thread = threading.Thread(target=instance.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not instance.started:
        if time.monotonic() > deadline:
            raise RuntimeError("the playground server did not start")
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}/"
    finally:
        instance.should_exit = True
        thread.join(timeout=10)


@contextmanager
def open_page(url: str, viewport: dict[str, int] | None = None) -> Iterator[Any]:
    """A Chromium tab on ``url``, ready (``window.playground.ready``); page errors fail."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        context = browser.new_context(viewport=viewport or LAPTOP)
        tab = context.new_page()
        errors: list[str] = []
        tab.on("pageerror", lambda error: errors.append(str(error)))
        tab.goto(url)
        tab.wait_for_function("window.playground && window.playground.ready", timeout=20_000)
        yield tab
        assert not errors, errors
        browser.close()


def fits_the_screen(page: Any, *selectors: str) -> None:
    """No sideways scroll, and every selector's element inside the first screen."""
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= page.viewport_size["width"], f"the page scrolls sideways ({width} px)"
    page.evaluate("window.scrollTo(0, 0)")
    for selector in selectors:
        box = page.locator(selector).bounding_box()
        assert box is not None, selector
        assert box["x"] >= 0 and box["x"] + box["width"] <= page.viewport_size["width"], selector
        assert box["y"] + box["height"] <= page.viewport_size["height"], (selector, box)
