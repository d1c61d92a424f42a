"""A pure-ASGI fast path for `GET /api/trials/{id}/strides`, the dashboard's hottest read.

It answers only the common case, whose answer is already known to be cheap: a bearer token or
session cookie that the token cache or one query vouches for, and a stride body already in the
response cache, or a 304 for the client's current ETag.  The token and version lookups share
one connection in one threadpool call; nothing blocks the event loop.  Everything else (no or
bad credentials, unknown or foreign trial, a body not built yet, other query parameters) goes
on to the FastAPI route, which remains the one definition of the endpoint, of its errors and
of its OpenAPI description.  Both build their headers with the same helpers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.types import ASGIApp, Receive, Scope, Send

from .. import crud, security
from ..auth_cache import AuthenticatedUser
from ..services import Services
from .deps import look_up_caller, request_token
from .routes.strides import (
    STRIDES_MEDIA_TYPES,
    etag_matches,
    not_modified_headers,
    strides_cache_key,
    strides_headers,
    strides_variant,
)

_STRIDES_PATH = re.compile(r"^/api/trials/([^/]+)/strides$")
_FORMATS = {b"": "json", b"format=json": "json", b"format=csv": "csv"}


@dataclass(frozen=True)
class _Known:
    user: AuthenticatedUser
    version: int


class StridesFastPath:
    """ASGI middleware: serves cached stride bodies (and 304s) without routing, dependency
    injection or a request session; passes every other request to `app` untouched."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if not await self._answered(scope, send):
            await self.app(scope, receive, send)

    async def _answered(self, scope: Scope, send: Send) -> bool:
        if scope["type"] != "http" or scope["method"] != "GET" or scope.get("root_path"):
            return False
        match = _STRIDES_PATH.match(scope["path"])
        output_format = _FORMATS.get(scope.get("query_string", b""))
        if match is None or output_format is None:
            return False
        request = Request(scope)
        found = request_token(request)
        if found is None:
            return False
        services: Services = scope["app"].state.services
        trial_id, digest = match.group(1), security.token_digest(found[0])
        known = await run_in_threadpool(_look_up, services, digest, services.token_cache.get(digest), trial_id)
        if known is None:
            return False
        variant = strides_variant(output_format, request.headers.get("accept-encoding", ""))
        headers = strides_headers(trial_id, known.version, output_format, variant)
        if etag_matches(request.headers.get("if-none-match"), headers["ETag"]):
            await _send(send, 304, not_modified_headers(headers), b"", None)
            return True
        body = services.response_cache.get(strides_cache_key(trial_id, known.version, variant))
        if body is None:
            return False  # the route builds and caches it
        await _send(send, 200, headers, body, STRIDES_MEDIA_TYPES[variant])
        return True


def _look_up(services: Services, digest: str, cached: AuthenticatedUser | None, trial_id: str) -> _Known | None:
    """The caller (unless the token cache already knew) and the trial's results version, on one
    pooled connection; None when either is missing."""
    with services.engine.connect() as connection:
        user = cached if cached is not None else look_up_caller(services, connection, digest)
        if user is None:
            return None
        version = crud.trial_results_version(connection, trial_id=trial_id, clinic_id=user.clinic_id)
    return _Known(user, version) if version is not None else None


async def _send(send: Send, status: int, headers: dict[str, str], body: bytes, media_type: str | None) -> None:
    raw = [(name.lower().encode("latin-1"), value.encode("latin-1")) for name, value in headers.items()]
    if media_type is not None:
        raw += [(b"content-length", str(len(body)).encode()), (b"content-type", media_type.encode())]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": body})
