"""The highway mode's endpoints (``/api/highway/...``): drive, keep, presets, learn, replay.

Each handler takes the session and the validated JSON body, like :mod:`.handlers`; learning
is synchronous (one step plans a 6,655-state model exactly, in tens of milliseconds).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from starlette.routing import Route

from apprenticeship.playground.highway import MAX_DRIVE_STEPS, HighwayWorld
from apprenticeship.playground.limits import BadRequestError, get_int
from apprenticeship.playground.sessions import Session

Body = Mapping[str, Any]


def _world(session: Session) -> HighwayWorld:
    return session.highway


def summary(session: Session, body: Body) -> dict[str, Any]:
    """The kept drives (Table 1's rows) and whether a drive is in progress."""
    return _world(session).summary()


def drive_start(session: Session, body: Body) -> dict[str, Any]:
    """A new drive where the model starts (middle lane, stationary traffic)."""
    return _world(session).start()


def drive_step(session: Session, body: Body) -> dict[str, Any]:
    """One step with ``action`` (0..4); the next state drawn from the model."""
    return _world(session).step(body)


def drive_keep(session: Session, body: Body) -> dict[str, Any]:
    """Keep the drive in progress."""
    _world(session).keep()
    return summary(session, body)


def drive_discard(session: Session, body: Body) -> dict[str, Any]:
    """Drop the drive in progress."""
    _world(session).discard()
    return summary(session, body)


def preset(session: Session, body: Body) -> dict[str, Any]:
    """One of the paper's styles, demonstrated by its planned expert."""
    _world(session).preset(body)
    return summary(session, body)


def replay(session: Session, body: Body) -> dict[str, Any]:
    """A kept drive's frames (``drive``: its index, default the latest)."""
    world = _world(session)
    count = len(world.drives)
    index = get_int(body, "drive", count - 1, -max(count, 1), max(count - 1, 0)) if count else None
    return world.replay(index)


def learn_start(session: Session, body: Body) -> dict[str, Any]:
    """Start learning a kept drive and compute iteration 0."""
    learning = _world(session).learn(body)
    events = learning.advance(to_end=False)
    return {**learning.status(), "events": events}


def learn_step(session: Session, body: Body) -> dict[str, Any]:
    """One more iteration, or (``to_end``) every remaining one."""
    learning = _world(session).learning
    if learning is None:
        raise BadRequestError("no run: start learning first", 409)
    events = learning.advance(to_end=body.get("to_end") is True)
    return {**learning.status(), "events": events}


def learned_drive(session: Session, body: Body) -> dict[str, Any]:
    """The learned mixture driving from the drive's first state."""
    steps = get_int(body, "steps", 300, 1, MAX_DRIVE_STEPS)
    return _world(session).learned_drive(steps)


def routes(endpoint: Callable[[Callable[[Session, Body], Any]], Any]) -> list[Route]:
    """The highway routes, each wrapped by the app's JSON ``endpoint``."""
    post = ["POST"]
    return [
        Route("/api/highway", endpoint(summary)),
        Route("/api/highway/drive/start", endpoint(drive_start), methods=post),
        Route("/api/highway/drive/step", endpoint(drive_step), methods=post),
        Route("/api/highway/drive/keep", endpoint(drive_keep), methods=post),
        Route("/api/highway/drive/discard", endpoint(drive_discard), methods=post),
        Route("/api/highway/preset", endpoint(preset), methods=post),
        Route("/api/highway/replay", endpoint(replay), methods=post),
        Route("/api/highway/learn/start", endpoint(learn_start), methods=post),
        Route("/api/highway/learn/step", endpoint(learn_step), methods=post),
        Route("/api/highway/learned", endpoint(learned_drive), methods=post),
    ]
