"""The shared progress display: shown on a terminal only, inert otherwise, rich imported lazily."""

from __future__ import annotations

import io
import sys

import pytest

from apprenticeship.experiments.progress import progress_display


class Terminal(io.StringIO):
    """Standard error as a terminal."""

    def isatty(self) -> bool:
        return True


def on_terminal(monkeypatch: pytest.MonkeyPatch) -> Terminal:
    """Make standard error a terminal for the rest of the test.

    Not in a fixture: pytest's output capture sets ``sys.stderr`` again between a fixture's
    set-up and the test.
    """
    pytest.importorskip("rich")
    stream = Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    return stream


def test_a_spinner_on_a_terminal_shows_its_status(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = on_terminal(monkeypatch)
    with progress_display("planning") as display:
        assert display.shown
        display.status("iteration 1, margin 0.5")
        display.advance()
    assert terminal.getvalue()  # drawn, then cleared (the display is transient)


def test_a_bar_on_a_terminal_counts_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = on_terminal(monkeypatch)
    with progress_display("cells", total=4, completed=1) as display:
        assert display.shown
        for _ in range(3):
            display.advance()
    assert "cells" in terminal.getvalue() and "100%" in terminal.getvalue()  # the last frame


def test_nothing_is_shown_when_disabled(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = on_terminal(monkeypatch)
    with progress_display("planning", enabled=False) as display:
        assert not display.shown
        display.status("ignored")
        display.advance()
    assert terminal.getvalue() == ""


def test_nothing_is_shown_off_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with progress_display("cells", total=2) as display:
        assert not display.shown
        display.advance()


def test_nothing_is_shown_without_rich(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = on_terminal(monkeypatch)
    monkeypatch.setitem(sys.modules, "rich.progress", None)  # import rich.progress fails
    with progress_display("planning") as display:
        assert not display.shown
        display.status("ignored")
    assert terminal.getvalue() == ""


def test_off_a_terminal_lines_prints_one_line_per_status(monkeypatch: pytest.MonkeyPatch) -> None:
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    with progress_display("projection", lines=True) as display:
        assert display.shown
        display.status("iteration 1, margin 0.5")
        display.status("iteration 2, margin 0.25")
    assert stream.getvalue().splitlines() == [
        "projection: iteration 1, margin 0.5",
        "projection: iteration 2, margin 0.25",
    ]
    with progress_display("projection", lines=True, enabled=False) as display:
        display.status("not shown")
    assert "not shown" not in stream.getvalue()
