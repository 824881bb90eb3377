"""Sessions: one per browser tab, each with its own world, run, generator and rate limit.

A session id is a random token the page gets from ``POST /api/session`` and sends with every
request (the ``X-Session`` header, or ``?session=`` where a header cannot be set). Sessions share
nothing, so two tabs never see each other's demonstrations or runs.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import OrderedDict

from apprenticeship.playground.highway import HighwayWorld
from apprenticeship.playground.limits import (
    MAX_SESSIONS,
    RATE_BURST,
    RATE_PER_SECOND,
    SESSION_CREATION_BURST,
    SESSION_CREATION_PER_SECOND,
    STALE_SESSION_SECONDS,
    BadRequestError,
)
from apprenticeship.playground.runs import Run
from apprenticeship.playground.world import GridConfig, GridWorld

#: How many dropped session ids are remembered (to answer their tabs with a 410).
EVICTED_MEMORY = 1024
EVICTED_MESSAGE = (
    "this tab was idle and its session was closed to make room for newer tabs (at most {} at "
    "once): its demonstrations and runs are gone; reload the page to start again"
)


class Session:
    """One tab's state. ``lock`` serialises the requests that touch it."""

    def __init__(self, session_id: str) -> None:
        self.id = session_id
        self.lock = threading.RLock()
        self._world: GridWorld | None = None
        self._highway: HighwayWorld | None = None
        self.run: Run | None = None
        self.loaded_result: object | None = None
        self._tokens = float(RATE_BURST)
        self._refilled = time.monotonic()
        self.last_used = time.monotonic()

    @property
    def world(self) -> GridWorld:
        """The session's gridworld (a default 16 x 16 one until configured)."""
        if self._world is None:
            self._world = GridWorld(GridConfig())
        return self._world

    @world.setter
    def world(self, world: GridWorld) -> None:
        self._world = world

    @property
    def highway(self) -> HighwayWorld:
        """The session's highway (built on first use)."""
        if self._highway is None:
            self._highway = HighwayWorld()
        return self._highway

    def charge(self) -> None:
        """Take one request from the token bucket, or refuse with a 429."""
        now = time.monotonic()
        self._tokens = min(RATE_BURST, self._tokens + (now - self._refilled) * RATE_PER_SECOND)
        self._refilled = now
        self.last_used = now
        if self._tokens < 1.0:
            raise BadRequestError("too many requests: slow down", 429)
        self._tokens -= 1.0

    @property
    def busy(self) -> bool:
        """Whether a run is in progress."""
        return self.run is not None and not self.run.finished

    @property
    def evictable(self) -> bool:
        """Idle, or untouched for :data:`STALE_SESSION_SECONDS` (a tab closed mid-run)."""
        return not self.busy or time.monotonic() - self.last_used > STALE_SESSION_SECONDS

    def require_idle(self) -> None:
        """Refuse (409) while a run is in progress."""
        if self.busy:
            raise BadRequestError("a run is in progress: cancel it first", 409)

    def close(self) -> None:
        """Cancel any run (when the session is dropped)."""
        if self.run is not None:
            self.run.cancel()


class SessionStore:
    """The live sessions, at most :data:`MAX_SESSIONS` (the least recently used idle one goes)."""

    def __init__(self, capacity: int = MAX_SESSIONS) -> None:
        self.capacity = capacity
        self._sessions: OrderedDict[str, Session] = OrderedDict()
        #: Ids of the sessions dropped to make room (the most recent ones), to tell their tabs.
        self._evicted: OrderedDict[str, None] = OrderedDict()
        self._lock = threading.Lock()
        self._tokens = float(SESSION_CREATION_BURST)
        self._refilled = time.monotonic()

    def create(self) -> Session:
        """A new session with a fresh random id (creation is rate-limited, 429)."""
        with self._lock:
            now = time.monotonic()
            self._tokens = min(
                SESSION_CREATION_BURST,
                self._tokens + (now - self._refilled) * SESSION_CREATION_PER_SECOND,
            )
            self._refilled = now
            if self._tokens < 1.0:
                raise BadRequestError("too many new sessions: try again in a moment", 429)
            self._tokens -= 1.0
            if len(self._sessions) >= self.capacity:
                idle = [key for key, session in self._sessions.items() if session.evictable]
                if not idle:
                    raise BadRequestError("too many sessions with runs in progress; try later", 503)
                self._sessions.pop(idle[0]).close()
                self._evicted[idle[0]] = None
                while len(self._evicted) > EVICTED_MEMORY:
                    self._evicted.popitem(last=False)
            session = Session(secrets.token_urlsafe(16))
            self._sessions[session.id] = session
            return session

    def get(self, session_id: str | None) -> Session:
        """The session of ``session_id``; a 400 without one, a 404 for an unknown one."""
        if not session_id:
            raise BadRequestError("no session: send the X-Session header from POST /api/session")
        with self._lock:
            session = self._sessions.get(session_id)
            if session is None and session_id in self._evicted:
                raise BadRequestError(EVICTED_MESSAGE.format(self.capacity), 410)
            if session is None:
                raise BadRequestError("unknown or expired session: reload the page", 404)
            self._sessions.move_to_end(session_id)
        return session

    def close_all(self, timeout: float = 5.0) -> None:
        """Cancel every run and wait for its thread (the server is shutting down)."""
        with self._lock:
            sessions = list(self._sessions.values())
            self._sessions.clear()
        for session in sessions:
            session.close()
        for session in sessions:
            if session.run is not None:
                session.run.join(timeout)

    def __len__(self) -> int:
        return len(self._sessions)
