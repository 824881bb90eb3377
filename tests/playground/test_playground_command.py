"""``apprenticeship playground``'s parser and runner (without serving for real)."""

from __future__ import annotations

import argparse

import pytest

from apprenticeship.playground import command


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="apprenticeship")
    command.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_defaults_bind_this_machine_only() -> None:
    args = parse(["playground"])
    assert (args.host, args.port, args.no_browser) == ("127.0.0.1", 8765, False)
    args = parse(["playground", "--port", "9000", "--host", "::1", "--no-browser"])
    assert (args.host, args.port, args.no_browser) == ("::1", 9000, True)
    assert command.address("::1", 9000) == "http://[::1]:9000/"


def test_bad_port_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert command.run(parse(["playground", "--port", "0", "--no-browser"])) == 2
    assert "--port" in capsys.readouterr().err


def test_run_prints_the_address_and_serves(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    uvicorn = pytest.importorskip("uvicorn")
    served: list[tuple[str, int]] = []
    monkeypatch.setattr(
        uvicorn.Server, "run", lambda self: served.append((self.config.host, self.config.port))
    )
    assert command.run(parse(["playground", "--port", "8799", "--no-browser"])) == 0
    assert served == [("127.0.0.1", 8799)]
    assert "http://127.0.0.1:8799/" in capsys.readouterr().out
    assert command.run(parse(["playground", "--host", "0.0.0.0", "--no-browser"])) == 0
    assert "warning" in capsys.readouterr().out
