"""Screenshots of the built site in headless Chromium (after `make docs`).

Usage: python docs/scripts/screenshots.py OUT_DIR [page.html ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

SITE = Path(__file__).resolve().parents[1] / "_build" / "html"
DEFAULT = ("index.html", "api/apprenticeship.html", "auto_examples/plot_01_worked_example.html")


def main() -> None:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    pages = sys.argv[2:] or DEFAULT
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path="/usr/bin/chromium",
            args=["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        for name in pages:
            page.goto((SITE / name).as_uri())
            page.wait_for_load_state("networkidle")
            target = out / (name.replace("/", "_").replace(".html", "") + ".png")
            page.screenshot(path=str(target), full_page=False)
            print(target)
        browser.close()


if __name__ == "__main__":
    main()
