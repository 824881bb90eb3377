"""The apprenticeship playground: demonstrate in the browser, watch the apprentice learn.

A small local web app (the ``playground`` extra: Starlette and uvicorn) over the library's public
API: the tutorial's worked example in 2-D; a gridworld where a person demonstrates with the
keyboard and watches projection, max-margin, MWAL or MaxEnt learn, iteration by iteration; and
the paper's highway, driven by a person (or by one of its five styles) and learned from that
one drive.
Start it with ``apprenticeship playground``; :func:`create_app` builds the ASGI app.
Nothing here is imported by ``import apprenticeship``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from starlette.applications import Starlette


def create_app(
    max_sessions: int | None = None, *, port: int | None = None, host: str | None = None
) -> Starlette:
    """The playground's ASGI app (imports Starlette: needs the ``playground`` extra).

    It answers only requests addressed to ``127.0.0.1``, ``localhost``, ``[::1]`` or ``host``,
    on ``port`` (any port when None).
    """
    from apprenticeship.playground.app import create_app as build

    return build(max_sessions, port=port, host=host)


__all__ = ["create_app"]
