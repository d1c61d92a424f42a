"""Shared types of the browser tests (imported by conftest and the tests)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class LiveServer:
    base_url: str
    data_dir: Path
    email: str
    password: str


def session_client(context, server: LiveServer) -> "httpx.Client":
    """An HTTP client with the browser context's session cookie and the CSRF header.  Keep-alive
    is off, so no request rides on an idle connection the server is closing at that moment."""
    import httpx

    cookies = {cookie["name"]: cookie["value"] for cookie in context.cookies()}
    return httpx.Client(base_url=server.base_url, cookies=cookies, headers={"X-Requested-With": "regenlab"},
                        timeout=120, limits=httpx.Limits(max_keepalive_connections=0))
