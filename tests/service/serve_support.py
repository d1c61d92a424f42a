"""`regenlab serve` as a real process tree for tests: the supervisor, its HTTP workers, its cluster."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import psutil

from jobs_support import wait_for
from regenlab_api.config import Settings

REGENLAB = str(Path(sys.executable).with_name("regenlab"))  # the console script, as a user runs it
START_TIMEOUT_S = 90.0


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def listeners(supervisor: psutil.Process, port: int) -> list[psutil.Process]:
    """The supervisor's children that serve the port (children that end meanwhile are skipped)."""
    found = []
    for child in supervisor.children():
        try:
            if any(c.status == psutil.CONN_LISTEN and c.laddr.port == port for c in child.net_connections("tcp")):
                found.append(child)
        except psutil.NoSuchProcess:
            continue
    return found


def service_env(settings: Settings, **extra: str) -> dict[str, str]:
    """The environment of a service process for these settings."""
    return {**os.environ, "DATABASE_URL": settings.sqlalchemy_url,
            "REGENLAB_DATA_DIR": str(settings.regenlab_data_dir), **extra}


@dataclass
class RunningService:
    base_url: str
    port: int
    process: subprocess.Popen[bytes]
    supervisor: psutil.Process
    log_path: Path

    def workers(self) -> list[psutil.Process]:
        return listeners(self.supervisor, self.port)

    def client(self, **kwargs: object) -> httpx.Client:
        return httpx.Client(base_url=self.base_url, timeout=60, **kwargs)  # type: ignore[arg-type]


@contextmanager
def running_service(settings: Settings, log_dir: Path, *, workers: int = 2, env: dict[str, str] | None = None,
                    args: tuple[str, ...] = ()) -> Iterator[RunningService]:
    """`regenlab serve` on a free loopback port until the block ends (then SIGTERM, and the exit
    status must be 0); the block starts once every HTTP worker listens and /api/health answers."""
    port = free_port()
    log_path = log_dir / f"serve-{port}.log"
    command = [REGENLAB, "serve", "--host", "127.0.0.1", "--port", str(port), "--workers", str(workers), *args]
    with open(log_path, "ab") as log:
        process = subprocess.Popen(command, env=env or service_env(settings), stdout=log, stderr=log,
                                   start_new_session=True)
    service = RunningService(f"http://127.0.0.1:{port}", port, process, psutil.Process(process.pid), log_path)
    try:
        wait_for(lambda: process.poll() is not None or len(service.workers()) == workers, START_TIMEOUT_S,
                 "the HTTP workers to listen")
        assert process.poll() is None, log_path.read_text()
        with service.client() as http:
            wait_for(lambda: _healthy(http), START_TIMEOUT_S, "the API to serve")
        yield service
    finally:
        stop(process)
    assert process.returncode == 0, log_path.read_text()


def _healthy(http: httpx.Client) -> bool:
    try:
        return http.get("/api/health").status_code == 200
    except httpx.TransportError:
        return False


def stop(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM the process group, SIGKILL it if it has not ended within a minute."""
    if process.poll() is not None:
        return
    os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)
