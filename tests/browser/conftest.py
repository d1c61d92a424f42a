"""Browser-test fixtures: the built UI, a real API server process, headless Chromium."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from browser_support import LiveServer
from regenlab_api import crud
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_api.migrate import upgrade_to_head

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--disable-quic",
]
SERVER_START_TIMEOUT_S = 90.0
USER_EMAIL = "clinician@browser.test"
USER_PASSWORD = "correct horse battery staple"


@pytest.fixture(scope="session")
def frontend_dist() -> Path:
    """frontend/dist, built (or found up to date) by the project's own build script."""
    subprocess.run([str(ROOT / "scripts" / "build-frontend")], check=True, capture_output=True, timeout=600)
    dist = ROOT / "frontend" / "dist"
    assert (dist / "index.html").is_file()
    return dist


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _create_user(data_dir: Path) -> None:
    settings = Settings(regenlab_data_dir=data_dir, database_url="")
    engine = make_engine(settings)
    try:
        upgrade_to_head(engine)
        with make_session_factory(engine)() as session:
            clinic = crud.create_clinic(session, name="Browser Test Clinic")
            crud.create_user(session, clinic=clinic, email=USER_EMAIL, password=USER_PASSWORD, role="clinician")
            session.commit()
    finally:
        engine.dispose()


def _wait_healthy(base_url: str, process: subprocess.Popen[bytes], log: Path) -> None:
    deadline = time.monotonic() + SERVER_START_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"the server exited with {process.returncode}:\n{log.read_text(errors='replace')[-4000:]}")
        try:
            if httpx.get(f"{base_url}/api/health", timeout=2.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.1)  # poll interval of the deadline loop, not a synchronisation
    pytest.fail(f"the server was not healthy within {SERVER_START_TIMEOUT_S} s:\n{log.read_text(errors='replace')[-4000:]}")


@pytest.fixture
def live_server(tmp_path: Path, frontend_dist: Path) -> Iterator[LiveServer]:
    """The real API (with its embedded worker pool and the built UI) as a uvicorn subprocess."""
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    _create_user(data_dir)
    port = _free_port()
    env = {**os.environ, "REGENLAB_DATA_DIR": str(data_dir), "DATABASE_URL": "", "REGENLAB_LOCAL_WORKERS": "1"}
    log = tmp_path / "server.log"
    with log.open("wb") as sink:
        process = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "regenlab_api.app:create_app",
             "--host", "127.0.0.1", "--port", str(port), "--no-server-header"],
            cwd=ROOT, env=env, stdout=sink, stderr=subprocess.STDOUT,
        )
    base_url = f"http://127.0.0.1:{port}"
    try:
        _wait_healthy(base_url, process, log)
        yield LiveServer(base_url=base_url, data_dir=data_dir, email=USER_EMAIL, password=USER_PASSWORD)
    finally:
        process.terminate()
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


class _CheckedBrowser:
    """Chromium whose contexts record every Content-Security-Policy violation their pages report."""

    def __init__(self, chromium: object) -> None:
        self._chromium = chromium
        self.csp_violations: list[str] = []

    def new_context(self, **options: object) -> object:
        context = self._chromium.new_context(**options)  # type: ignore[attr-defined]
        context.on("console", self._console)
        return context

    def _console(self, message: object) -> None:
        text = message.text  # type: ignore[attr-defined]
        if "Content Security Policy" in text:
            self.csp_violations.append(text)

    def __getattr__(self, name: str) -> object:
        return getattr(self._chromium, name)


@pytest.fixture(scope="session")
def _chromium() -> Iterator[_CheckedBrowser]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            yield _CheckedBrowser(chromium)
        finally:
            chromium.close()


@pytest.fixture
def browser(_chromium: _CheckedBrowser) -> Iterator[_CheckedBrowser]:
    """Chromium; the test fails if a page it opened reported a Content-Security-Policy violation."""
    _chromium.csp_violations.clear()
    yield _chromium
    assert _chromium.csp_violations == [], "the app's pages break its own Content-Security-Policy"
