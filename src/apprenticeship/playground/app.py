"""The playground's ASGI app (Starlette): static page, JSON API, server-sent events.

Every endpoint but the page and ``POST /api/session`` needs a session id (``X-Session`` header
or ``?session=``). Bodies are size-capped JSON objects (uploads: raw bytes); every value is
validated, and a refused request gets a 4xx JSON ``{"error": message}``, never a 500.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

import apprenticeship as ap
from apprenticeship.playground import handlers, highway_handlers
from apprenticeship.playground.limits import (
    LOOPBACK_HOSTS,
    MAX_JSON_BYTES,
    MAX_JSON_DEPTH,
    MAX_UPLOAD_BYTES,
    BadRequestError,
    check_json_depth,
    host_allowed,
)
from apprenticeship.playground.sessions import Session, SessionStore
from apprenticeship.playground.worked import SEED_EXAMPLE, worked_example

Handler = Callable[[Session, handlers.Body], Any]
Endpoint = Callable[[Request], Awaitable[Response]]

#: Seconds between polls of a run's events by an open event stream.
STREAM_POLL_SECONDS = 0.02
#: Seconds between keep-alive comments on an idle event stream.
STREAM_KEEPALIVE_SECONDS = 10.0


def static_folder() -> str:
    """The folder of the page's HTML, JavaScript and CSS (package data)."""
    return str(resources.files("apprenticeship.playground") / "static")


def error_response(error: BadRequestError) -> JSONResponse:
    """A refused request: its status and message."""
    return JSONResponse({"error": error.message}, status_code=error.status)


async def read_body(request: Request, limit: int) -> bytes:
    """The request body, refused (413) beyond ``limit`` bytes without reading it all."""
    declared = request.headers.get("content-length")
    if declared is not None and (not declared.isdigit() or int(declared) > limit):
        raise BadRequestError(f"the request body is limited to {limit} bytes", 413)
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise BadRequestError(f"the request body is limited to {limit} bytes", 413)
        chunks.append(chunk)
    return b"".join(chunks)


async def read_json(request: Request) -> dict[str, Any]:
    """The JSON object of the body (``{}`` when empty)."""
    payload = await read_body(request, MAX_JSON_BYTES)
    if not payload.strip():
        return {}
    try:
        body = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as error:
        raise BadRequestError(f"the body is not valid JSON: {error}") from error
    except RecursionError as error:  # nested beyond the parser's own limit
        raise BadRequestError(f"the JSON body nests deeper than {MAX_JSON_DEPTH} levels") from error
    check_json_depth(body)
    if not isinstance(body, dict):
        raise BadRequestError("the request body must be a JSON object")
    return body


def session_id(request: Request) -> str | None:
    """The session id of a request (header first, then the query)."""
    return request.headers.get("x-session") or request.query_params.get("session")


def guarded(function: Callable[[Session, Request], Awaitable[Response]]) -> Endpoint:
    """An endpoint on a session: rate-limited, with refusals and library errors as 4xx."""

    async def endpoint(request: Request) -> Response:
        try:
            session = request.app.state.sessions.get(session_id(request))
            session.charge()
            return await function(session, request)
        except BadRequestError as error:
            return error_response(error)
        except ValueError as error:  # the library's validation (messages name the fix)
            return JSONResponse({"error": str(error)}, status_code=400)

    return endpoint


def json_endpoint(handler: Handler) -> Endpoint:
    """A JSON-in, JSON-out endpoint running ``handler`` in a thread under the session lock."""

    async def call(session: Session, request: Request) -> Response:
        body = await read_json(request) if request.method == "POST" else {}

        def locked() -> Any:
            if handler in handlers.UNLOCKED:
                return handler(session, body)
            with session.lock:
                return handler(session, body)

        return JSONResponse(await run_in_threadpool(locked))

    return guarded(call)


def upload_endpoint(handler: Callable[[Session, bytes], Any]) -> Endpoint:
    """A raw-bytes upload endpoint."""

    async def call(session: Session, request: Request) -> Response:
        payload = await read_body(request, MAX_UPLOAD_BYTES)

        def locked() -> Any:
            with session.lock:
                return handler(session, payload)

        return JSONResponse(await run_in_threadpool(locked))

    return guarded(call)


def download_endpoint(
    handler: Callable[[Session], bytes], filename: str, media_type: str
) -> Endpoint:
    """A file download built in memory."""

    async def call(session: Session, request: Request) -> Response:
        def locked() -> bytes:
            with session.lock:
                return handler(session)

        content = await run_in_threadpool(locked)
        disposition = f'attachment; filename="{filename}"'
        return Response(
            content, media_type=media_type, headers={"content-disposition": disposition}
        )

    return guarded(call)


async def index(request: Request) -> Response:
    """The page."""
    return FileResponse(f"{static_folder()}/index.html", media_type="text/html")


async def health(request: Request) -> Response:
    """Liveness and the library's version."""
    return JSONResponse({"ok": True, "version": ap.__version__})


async def new_session(request: Request) -> Response:
    """A new session id (one per tab)."""
    try:
        session = request.app.state.sessions.create()
    except BadRequestError as error:
        return error_response(error)
    return JSONResponse({"session": session.id})


async def seed_example(request: Request) -> Response:
    """The tutorial's worked example (the page's defaults)."""
    return JSONResponse(SEED_EXAMPLE)


def _since(request: Request) -> int:
    value = request.query_params.get("since", "0")
    if not value.isdigit() or len(value) > 9:
        raise BadRequestError("since must be a non-negative integer")
    return int(value)


async def run_events(session: Session, request: Request) -> Response:
    """The run's events from ``since`` on, as JSON."""
    since = _since(request)
    return JSONResponse(handlers.run_events(session, since))


async def event_stream(session: Session, request: Request) -> Response:
    """Server-sent events of the run: one ``data:`` line per event, closed after the last."""
    run = session.run
    if run is None:
        raise BadRequestError("no run: start one first", 409)
    index = _since(request)

    async def stream() -> AsyncIterator[str]:
        nonlocal index
        idle = 0.0
        while True:
            pending = run.events[index:]
            for event in pending:
                yield f"id: {event['index']}\ndata: {json.dumps(event)}\n\n"
            index += len(pending)
            if run.finished and index >= len(run.events):
                return
            if pending:
                idle = 0.0
            elif idle >= STREAM_KEEPALIVE_SECONDS:
                idle = 0.0
                yield ": keep-alive\n\n"
            await asyncio.sleep(STREAM_POLL_SECONDS)
            idle += STREAM_POLL_SECONDS

    headers = {"cache-control": "no-cache", "x-accel-buffering": "no"}
    return StreamingResponse(stream(), media_type="text/event-stream", headers=headers)


async def worked(session: Session, request: Request) -> Response:
    """The worked example for the posted points."""
    body = await read_json(request)
    return JSONResponse(await run_in_threadpool(worked_example, body))


def routes() -> list[Route | Mount]:
    """Every route of the playground."""
    h = handlers
    return [
        Route("/", index),
        Route("/api/health", health),
        Route("/api/session", new_session, methods=["POST"]),
        Route("/api/worked/seed", seed_example),
        Route("/api/worked", guarded(worked), methods=["POST"]),
        Route("/api/grid", json_endpoint(h.grid_summary)),
        Route("/api/grid/config", json_endpoint(h.configure), methods=["POST"]),
        Route("/api/grid/reward", json_endpoint(h.set_reward), methods=["POST"]),
        Route("/api/grid/demo/start", json_endpoint(h.demo_start), methods=["POST"]),
        Route("/api/grid/demo/step", json_endpoint(h.demo_step), methods=["POST"]),
        Route("/api/grid/demo/finish", json_endpoint(h.demo_finish), methods=["POST"]),
        Route("/api/grid/demo/discard", json_endpoint(h.demo_discard), methods=["POST"]),
        Route("/api/grid/demo/expert", json_endpoint(h.demo_expert), methods=["POST"]),
        Route("/api/grid/demo/clear", json_endpoint(h.demo_clear), methods=["POST"]),
        Route("/api/run/start", json_endpoint(h.run_start), methods=["POST"]),
        Route("/api/run/step", json_endpoint(h.run_step), methods=["POST"]),
        Route("/api/run/resume", json_endpoint(h.run_resume), methods=["POST"]),
        Route("/api/run/cancel", json_endpoint(h.run_cancel), methods=["POST"]),
        Route("/api/run", guarded(run_events)),
        Route("/api/run/events", guarded(event_stream)),
        Route("/api/run/rollout", json_endpoint(h.rollout), methods=["POST"]),
        Route(
            "/api/export/demonstrations",
            download_endpoint(
                h.export_demonstrations, "demonstrations.npz", "application/octet-stream"
            ),
        ),
        Route(
            "/api/export/result",
            download_endpoint(h.export_result, "result.zip", "application/zip"),
        ),
        Route(
            "/api/import/demonstrations",
            upload_endpoint(h.import_demonstrations),
            methods=["POST"],
        ),
        Route("/api/import/result", upload_endpoint(h.import_result), methods=["POST"]),
        *highway_handlers.routes(json_endpoint),
        Mount("/static", StaticFiles(directory=static_folder()), name="static"),
    ]


class HostAllowlist:
    """ASGI middleware: answer only requests addressed to this machine, on its port.

    The ``Host`` header must name this machine's loopback addresses (or the host it was bound
    to). A web page elsewhere can point its own domain at 127.0.0.1 (DNS rebinding); its
    requests then carry that domain and get a 400 before reaching any endpoint.
    """

    def __init__(self, app: Any, names: Sequence[str], port: int | None) -> None:
        self.app = app
        self.names = tuple(name.lower() for name in names)
        self.port = port

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        """Answer a request for another host with a 400; pass every other request to the app."""
        if scope["type"] in ("http", "websocket"):
            host = dict(scope["headers"]).get(b"host", b"").decode("latin-1")
            if not host_allowed(host, self.names, self.port):
                shown = host if len(host) <= 80 else host[:77] + "..."
                response = JSONResponse(
                    {"error": f"the Host header {shown!r} is not this playground's address; "
                     f"open it at {self.names[0]}" + (f":{self.port}" if self.port else "")},
                    status_code=400,
                )  # fmt: skip
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


def create_app(
    max_sessions: int | None = None, *, port: int | None = None, host: str | None = None
) -> Starlette:
    """The playground app; each app has its own sessions (runs are cancelled at shutdown).

    Requests are answered only when their ``Host`` header is ``127.0.0.1``, ``localhost`` or
    ``[::1]`` (or ``host``, the address the server was bound to) with ``port`` (any port when
    ``port`` is None).
    """
    store = SessionStore() if max_sessions is None else SessionStore(max_sessions)

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        yield
        await run_in_threadpool(store.close_all)

    names = list(LOOPBACK_HOSTS)
    if host is not None and host not in ("0.0.0.0", "::", ""):
        names.append(f"[{host}]" if ":" in host else host)
    app = Starlette(
        routes=routes(),
        lifespan=lifespan,
        middleware=[Middleware(HostAllowlist, names=names, port=port)],
    )
    app.state.sessions = store

    async def not_found(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": f"no such endpoint: {request.url.path}"}, status_code=404)

    async def not_allowed(request: Request, exc: Exception) -> Response:
        return JSONResponse({"error": f"{request.method} is not allowed here"}, status_code=405)

    app.add_exception_handler(404, not_found)
    app.add_exception_handler(405, not_allowed)
    return app
