"""Security headers on every HTTP response, in one place (an ASGI middleware outermost in the app).

The UI's Content-Security-Policy allows only the app's own origin: its scripts and styles are
built files, it talks to its own API, and no page may frame it.  A route that needs more gets
its own policy in `ROUTE_POLICIES` (longest matching path prefix wins): the interactive API
documentation loads Swagger UI from its CDN, and the 3D viewer (viser's bundled client, served
under `/viewer/`) needs inline scripts (its bundle unpacks itself), WebAssembly (its zstd
decoder, fetched from a data: URL), blob workers and its websocket to this origin, and may be framed by the app's own
pages (the trial page embeds it), on its route only.  HSTS is sent in production, where
RegenLab is served over HTTPS.  The server banner is switched off where uvicorn is configured.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

APP_POLICY = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
              "font-src 'self'; connect-src 'self'; worker-src 'self'; object-src 'none'; base-uri 'none'; "
              "form-action 'self'; frame-ancestors 'none'")
_SWAGGER_CDN = "https://cdn.jsdelivr.net"
DOCS_POLICY = (f"default-src 'self'; script-src 'self' 'unsafe-inline' {_SWAGGER_CDN}; "
               f"style-src 'self' 'unsafe-inline' {_SWAGGER_CDN}; img-src 'self' data: https://fastapi.tiangolo.com; "
               "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'")
VIEWER_POLICY = ("default-src 'self'; script-src 'self' 'unsafe-inline' 'wasm-unsafe-eval'; "
                 "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
                 "connect-src 'self' data: blob:; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
                 "form-action 'none'; frame-ancestors 'self'")
ROUTE_POLICIES: dict[str, str] = {"/docs": DOCS_POLICY, "/redoc": DOCS_POLICY, "/viewer": VIEWER_POLICY}
#: X-Frame-Options of the routes the app's own pages frame (frame-ancestors 'self' above)
ROUTE_FRAME_OPTIONS: dict[str, str] = {"/viewer": "SAMEORIGIN"}

COMMON_HEADERS: dict[str, str] = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Permissions-Policy": "camera=(), microphone=(), geolocation=(), usb=(), payment=(), interest-cohort=()",
    "Cross-Origin-Opener-Policy": "same-origin",
    "Cross-Origin-Resource-Policy": "same-origin",
}
HSTS = "max-age=63072000; includeSubDomains"


def _route_value(table: dict[str, str], path: str, default: str) -> str:
    """The value of the longest prefix of `path` in `table`, else `default`."""
    matches = [prefix for prefix in table if path == prefix or path.startswith(prefix.rstrip("/") + "/")]
    return table[max(matches, key=len)] if matches else default


def content_security_policy(path: str) -> str:
    """The policy of the route at `path`."""
    return _route_value(ROUTE_POLICIES, path, APP_POLICY)


def frame_options(path: str) -> str:
    """X-Frame-Options of the route at `path`: DENY unless the app's own pages frame it."""
    return _route_value(ROUTE_FRAME_OPTIONS, path, COMMON_HEADERS["X-Frame-Options"])


class SecurityHeaders:
    """Adds the security headers to every response (errors and the pure-ASGI fast paths included),
    replacing any of the same name a route set."""

    def __init__(self, app: ASGIApp, *, production: bool) -> None:
        self.app = app
        common = {**COMMON_HEADERS, **({"Strict-Transport-Security": HSTS} if production else {})}
        self._common = [(name.lower().encode("latin-1"), value.encode("latin-1")) for name, value in common.items()
                        if name != "X-Frame-Options"]
        self._names = {name for name, _ in self._common} | {b"content-security-policy", b"x-frame-options"}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope["path"]
        added = [*self._common, (b"content-security-policy", content_security_policy(path).encode()),
                 (b"x-frame-options", frame_options(path).encode())]

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                kept = [(name, value) for name, value in message.get("headers", []) if name.lower() not in self._names]
                message = {**message, "headers": kept + added}
            await send(message)

        await self.app(scope, receive, send_with_headers)
