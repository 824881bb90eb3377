"""The parser assembly and the entry point: each command group adds its own sub-parsers."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from apprenticeship.cli import experiments, tabular
from apprenticeship.playground import command as playground


def build_parser() -> argparse.ArgumentParser:
    """The ``apprenticeship`` parser with every command (each sets its ``handler``)."""
    parser = argparse.ArgumentParser(
        prog="apprenticeship",
        description="Apprenticeship learning via inverse RL (Abbeel & Ng 2004).",
    )
    parser.add_argument(
        "--version", action="version", version=f"%(prog)s {_version()}",
        help="print the installed version and exit",
    )  # fmt: skip
    commands = parser.add_subparsers(dest="command", required=True)
    tabular.add_commands(commands)
    experiments.add_commands(commands)
    playground.add_parser(commands).set_defaults(handler=playground.run)
    return parser


def _version() -> str:
    """The installed package's version (``apprenticeship.__version__``)."""
    from apprenticeship import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; a ``ValueError`` from the library exits with status 2 and its message."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except ValueError as error:
        parser.exit(2, f"apprenticeship: error: {error}\n")
