"""``apprenticeship playground``: start the local web app and print its address.

The lead wires this into the command line with ``add_parser(subparsers)`` and dispatches to
``run(args)``. Starlette and uvicorn are imported only when the command runs.
"""

from __future__ import annotations

import argparse
import sys
import threading
import webbrowser
from typing import Any

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``playground`` subcommand to an ``argparse`` subparsers object."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "playground",
        help="demonstrate in the browser and watch the apprentice learn (local web app)",
        description=(
            "Start the playground, a local web app: the tutorial's worked example in 2-D, and a "
            "gridworld to demonstrate in and watch projection, max-margin, MWAL or MaxEnt "
            "learn. Needs the 'playground' extra (pip install 'apprenticeship[playground]')."
        ),
    )
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (default 8765)")
    parser.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help="address to bind (default 127.0.0.1: this machine only)",
    )
    parser.add_argument("--no-browser", action="store_true", help="do not open a browser tab")
    parser.set_defaults(command="playground")
    return parser


def address(host: str, port: int) -> str:
    """The page's URL."""
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


def run(args: argparse.Namespace) -> int:
    """Serve until interrupted; returns the exit status."""
    if not 0 < args.port < 65536:
        print(f"error: --port must be 1 .. 65535, got {args.port}", file=sys.stderr)
        return 2
    try:
        import uvicorn

        from apprenticeship.playground.app import create_app
    except ImportError as error:
        print(
            f"error: the playground needs the 'playground' extra ({error}); install it with "
            "pip install 'apprenticeship[playground]'",
            file=sys.stderr,
        )
        return 1
    url = address(args.host, args.port)
    if args.host not in (DEFAULT_HOST, "localhost", "::1"):
        print(f"warning: binding {args.host} exposes the playground beyond this machine")
    print(f"apprenticeship playground at {url} (Ctrl+C to stop)", flush=True)
    if not args.no_browser:
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    app = create_app(port=args.port, host=args.host)  # answers only this address
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning")
    try:
        uvicorn.Server(config).run()
    except (OSError, SystemExit) as error:
        print(f"error: cannot serve on {url}: {error}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command alone (``python -m apprenticeship.playground.command``)."""
    parser = argparse.ArgumentParser(prog="apprenticeship")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
