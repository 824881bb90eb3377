"""Screenshots of the built site in headless Chromium, offline (after `make docs`).

Every request that is not a local file is refused and listed, so a page that needs the network
shows it (the formulas stay raw TeX if MathJax cannot load). Pages with formulas are taken once
MathJax has typeset them.

Usage: python docs/scripts/screenshots.py OUT_DIR [page.html[#anchor] ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

from playwright.sync_api import Route, sync_playwright

SITE = Path(__file__).resolve().parents[1] / "_build" / "html"
DEFAULT = ("index.html", "api/apprenticeship.html", "auto_examples/plot_01_worked_example.html")
#: Resolves once MathJax has typeset the page (immediately on a page without it).
TYPESET = "() => window.MathJax?.startup?.promise ?? Promise.resolve()"


def main() -> None:
    """Take the screenshots named on the command line (or the default pages) into ``OUT_DIR``."""
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    pages = sys.argv[2:] or DEFAULT
    refused: list[str] = []

    def offline(route: Route) -> None:
        if route.request.url.startswith("file:"):
            route.continue_()
        else:
            refused.append(route.request.url)
            route.abort()

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path="/usr/bin/chromium",
            args=["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"],
        )
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.route("**/*", offline)
        for name in pages:
            path, _, anchor = name.partition("#")
            page.goto((SITE / path).as_uri() + (f"#{anchor}" if anchor else ""))
            page.wait_for_load_state("networkidle")
            page.evaluate(TYPESET)
            if anchor:  # jump there at once: the theme scrolls smoothly, mid-way at the shot
                page.wait_for_timeout(1500)
                page.evaluate("document.documentElement.style.scrollBehavior = 'auto'")
                page.evaluate(
                    f"window.scrollTo(0, document.getElementById({anchor!r})"
                    ".getBoundingClientRect().top + window.scrollY - 10)"
                )
                page.wait_for_timeout(300)
            target = out / (path.replace("/", "_").replace(".html", "") + ".png")
            page.screenshot(path=str(target), full_page=False)
            print(target)
        browser.close()
    if refused:
        raise SystemExit(f"pages asked for the network: {sorted(set(refused))}")


if __name__ == "__main__":
    main()
