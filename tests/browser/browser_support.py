"""Shared types of the browser tests (imported by conftest and the tests)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

LOGIN_TIMEOUT_MS = 120_000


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


def log_in(page, server: LiveServer, email: str | None = None) -> None:
    """Log in on the login page as `email` (the server's account by default) and land on /trials."""
    page.goto(f"{server.base_url}/login")
    page.get_by_test_id("login-email").fill(email or server.email)
    page.get_by_test_id("login-password").fill(server.password)
    page.get_by_test_id("login-submit").click()
    page.wait_for_url(re.compile(r"/trials$"), timeout=LOGIN_TIMEOUT_MS)
