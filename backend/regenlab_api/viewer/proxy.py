"""The browser's only way to a viewer session: `/viewer/{session_id}/` and what is under it.

The backend serves viser's bundled client itself (from the installed package, the same version
as the servers), and proxies the session's websocket, forwarding viser's `viser-v<version>`
subprotocol.  Every request and every connection is checked: the login cookie (a browser
cannot put a bearer header on a websocket; the page's own API calls use the same cookie), the
`Origin` of a websocket (this site's own), and the session's owner.  Anyone else gets 404
(HTTP) or a close with 1008 (websocket), the same whether the session exists or not.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path

import viser
import websockets
from fastapi import FastAPI, Request, WebSocket
from fastapi.responses import FileResponse, Response
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect, WebSocketState

from .. import security
from ..api.deps import SESSION_COOKIE, look_up_caller
from ..auth_cache import AuthenticatedUser
from ..problems import Problem
from ..services import Services
from .hub import SessionInfo

log = logging.getLogger("regenlab.viewer")
CLIENT_DIR = Path(viser.__file__).resolve().parent / "client" / "build"
SUBPROTOCOL = f"viser-v{viser.__version__}"
POLICY_VIOLATION = 1008
_MAX_MESSAGE_BYTES = 50 * 1024 * 1024  # viser's own limit


async def _caller(services: Services, cookie: str | None) -> AuthenticatedUser | None:
    if not cookie:
        return None
    digest = security.token_digest(cookie)
    user = services.token_cache.get(digest)
    if user is None:
        def look_up() -> AuthenticatedUser | None:
            with services.engine.connect() as connection:
                return look_up_caller(services, connection, digest)
        user = await run_in_threadpool(look_up)
    return user


async def owned_session(services: Services, cookie: str | None, session_id: str) -> SessionInfo | None:
    """The session if the cookie's user opened it; None for anyone else (or no such session)."""
    user = await _caller(services, cookie)
    if user is None or services.viewer is None:
        return None
    info = await run_in_threadpool(services.viewer.lookup, session_id)
    if info is None or info.user_id != user.id or info.clinic_id != user.clinic_id:
        return None
    return info


def same_origin(origin: str | None, host: str | None) -> bool:
    """Whether a websocket's Origin is this site (scheme http or https, the Host it asked for)."""
    return bool(origin and host) and origin in (f"http://{host}", f"https://{host}")


def _client_file(rest: str) -> Path | None:
    relative = rest or "index.html"
    candidate = (CLIENT_DIR / relative).resolve()
    return candidate if candidate.is_relative_to(CLIENT_DIR) and candidate.is_file() else None


def mount_viewer(app: FastAPI) -> None:
    """Add the viewer's page and websocket routes (before the UI's catch-all route)."""

    @app.get("/viewer/{session_id}/{rest:path}", include_in_schema=False)
    async def viewer_page(session_id: str, rest: str, request: Request) -> Response:
        services: Services = request.app.state.services
        if await owned_session(services, request.cookies.get(SESSION_COOKIE), session_id) is None:
            raise Problem(404, "Not found", f"no viewer session {session_id!r} of yours; open one from a trial page",
                          code="not_found")
        found = _client_file(rest)
        if found is None:
            raise Problem(404, "Not found", f"no viewer file /{rest}", code="not_found")
        return FileResponse(found, headers={"Cache-Control": "no-store"})

    async def viewer_socket(websocket: WebSocket, session_id: str) -> None:
        services: Services = websocket.app.state.services
        if not same_origin(websocket.headers.get("origin"), websocket.headers.get("host")):
            await _refuse(websocket, "foreign or missing Origin")
            return
        info = await owned_session(services, websocket.cookies.get(SESSION_COOKIE), session_id)
        if info is None:
            await _refuse(websocket, "not your viewer session: log in and open it from a trial page")
            return
        offered = [p.strip() for p in websocket.headers.get("sec-websocket-protocol", "").split(",") if p.strip()]
        if SUBPROTOCOL not in offered:
            await _refuse(websocket, f"the viewer speaks {SUBPROTOCOL}")
            return
        await _relay(websocket, info.port)

    app.add_api_websocket_route("/viewer/{session_id}", viewer_socket)
    app.add_api_websocket_route("/viewer/{session_id}/", viewer_socket)


async def _refuse(websocket: WebSocket, reason: str) -> None:
    await websocket.accept()
    await websocket.close(code=POLICY_VIOLATION, reason=reason)


async def _relay(websocket: WebSocket, port: int) -> None:
    """Both directions between the browser and the session's server until either ends."""
    try:
        upstream = await websockets.connect(f"ws://127.0.0.1:{port}/", subprotocols=[SUBPROTOCOL],
                                            max_size=_MAX_MESSAGE_BYTES, compression=None, open_timeout=10)
    except (OSError, websockets.WebSocketException, asyncio.TimeoutError):
        await _refuse(websocket, "the viewer session has ended; open a new one")
        return
    await websocket.accept(subprotocol=SUBPROTOCOL)

    async def downstream() -> None:
        async for message in upstream:
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)

    async def upstream_pump() -> None:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            if message.get("bytes") is not None:
                await upstream.send(message["bytes"])
            elif message.get("text") is not None:
                await upstream.send(message["text"])

    tasks = [asyncio.create_task(downstream()), asyncio.create_task(upstream_pump())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, websockets.WebSocketException,
                                     RuntimeError, OSError):
                await task
        await upstream.close()
        if websocket.client_state is WebSocketState.CONNECTED:
            with contextlib.suppress(RuntimeError, OSError):
                await websocket.close()
