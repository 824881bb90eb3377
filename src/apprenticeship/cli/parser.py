"""The parser assembly and the entry point: each command group adds its own sub-parsers."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import NoReturn

from apprenticeship._extras import missing_extra
from apprenticeship.cli import evaluate, experiments, learn, record, tabular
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
    learn.add_commands(commands)
    tabular.add_theory_commands(commands)
    experiments.add_commands(commands)
    record.add_commands(commands)
    evaluate.add_commands(commands)
    playground.add_parser(commands).set_defaults(handler=playground.run)
    return parser


def _version() -> str:
    """The installed package's version (``apprenticeship.__version__``)."""
    from apprenticeship import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; a user error ends in one line on stderr and exit status 2.

    A user error is a ``ValueError`` from the library (its message), a missing optional extra
    (which one to install: :mod:`apprenticeship._extras`), or a file that cannot be read or
    written.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except ValueError as error:
        fail(parser, str(error))
    except ImportError as error:
        message = missing_extra(error)
        if message is None:
            raise  # not a missing extra: a broken installation or a bug, keep the traceback
        fail(parser, message)
    except OSError as error:
        fail(parser, os_error_message(error))


def fail(parser: argparse.ArgumentParser, message: str) -> NoReturn:
    """Exit with status 2 and ``message`` as one line (argparse's error format)."""
    parser.exit(2, f"{parser.prog}: error: {' '.join(message.split())}\n")


def os_error_message(error: OSError) -> str:
    """A failed read or write, naming the path and what to check."""
    path = f" {error.filename}" if error.filename is not None else ""
    reason = error.strerror or str(error)
    return f"cannot access{path}: {reason}; check that the path exists and is writable/readable"
