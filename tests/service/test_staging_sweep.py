"""Staged uploads of processes that died are swept when an API process starts; uploads in flight
in living processes are never touched."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from jobs_support import generated_log, wait_for
from regenlab_api.blobs import CREATING_PREFIX, CREATING_STALE_S, BlobStore
from regenlab_worker.column_cache import BUILDING_STALE_S, ColumnCache
from regenlab_api.config import Settings
from serve_support import running_service
from service_support import Account, make_account

_STAGE_AND_WAIT = """
import sys
from pathlib import Path
from regenlab_api.blobs import BlobStore
staged = BlobStore(Path(sys.argv[1])).stage(max_bytes=1 << 20)
staged.write(b"half an upload")
print(staged.path, flush=True)
sys.stdin.read()
"""


def _staged_by_a_process_killed_mid_upload(blob_dir: Path) -> Path:
    """A staged file whose writer was SIGKILLed while it held it."""
    writer = subprocess.Popen([sys.executable, "-c", _STAGE_AND_WAIT, str(blob_dir)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    assert writer.stdout is not None
    path = Path(writer.stdout.readline().strip())
    writer.send_signal(signal.SIGKILL)
    writer.wait(timeout=30)
    assert path.is_file()
    return path


def test_the_sweep_removes_what_dead_processes_left_and_keeps_uploads_in_flight(tmp_path: Path) -> None:
    store = BlobStore(tmp_path / "blobs")
    in_flight = store.stage(max_bytes=1 << 20)
    in_flight.write(b"still arriving")
    orphan = _staged_by_a_process_killed_mid_upload(store.root)
    old_leftover = store.staging_dir / f"{CREATING_PREFIX}old"
    fresh_leftover = store.staging_dir / f"{CREATING_PREFIX}fresh"
    for leftover in (old_leftover, fresh_leftover):
        leftover.write_bytes(b"")
    long_ago = time.time() - CREATING_STALE_S - 60
    os.utime(old_leftover, (long_ago, long_ago))

    assert store.sweep_staging() == sorted([old_leftover, orphan])
    assert in_flight.path.is_file() and fresh_leftover.is_file()
    in_flight.close()
    assert store.sweep_staging() == []  # closed but not yet published: still held
    store.publish(in_flight)
    assert store.exists(in_flight.sha256) and store.sweep_staging() == []
    assert sorted(path.name for path in store.staging_dir.iterdir()) == [fresh_leftover.name]


def test_column_cache_builds_of_dead_processes_are_swept(tmp_path: Path) -> None:
    cache = ColumnCache(tmp_path / "columns")
    (cache.root / ".building-dead").mkdir(parents=True)
    (cache.root / ".building-dead" / "t_s.npy").write_bytes(b"")
    (cache.root / ".building-live").mkdir()
    long_ago = time.time() - BUILDING_STALE_S - 60
    os.utime(cache.root / ".building-dead", (long_ago, long_ago))
    assert cache.sweep_unfinished() == [cache.root / ".building-dead"]
    assert [path.name for path in cache.root.iterdir()] == [".building-live"]


class _StalledBody:
    """A multipart upload body that sends its first part, then waits until released."""

    def __init__(self, payload: bytes) -> None:
        self.boundary = "regenlab-test-boundary"
        self.payload, self.release = payload, threading.Event()

    def __iter__(self) -> Iterator[bytes]:
        yield (f"--{self.boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"walk.mcap\"\r\n"
               "Content-Type: application/octet-stream\r\n\r\n").encode()
        yield self.payload[: len(self.payload) // 2]
        self.release.wait(timeout=120)
        yield self.payload[len(self.payload) // 2:]
        yield f"\r\n--{self.boundary}--\r\n".encode()


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_an_upload_killed_with_its_http_worker_leaves_no_staging_file(settings: Settings, tmp_path: Path,
                                                                      services: object) -> None:
    account: Account = make_account(services, clinic="North", email="n@north.example")  # type: ignore[arg-type]
    staging = BlobStore(settings.blob_dir).staging_dir
    with running_service(settings, tmp_path, workers=1) as service:
        (worker,) = service.workers()
        body = _StalledBody(generated_log())
        outcome: list[object] = []

        def send() -> None:
            try:
                with service.client() as http:
                    outcome.append(http.post("/api/trials", content=iter(body), headers={
                        **account.headers, "Content-Type": f"multipart/form-data; boundary={body.boundary}"}))
            except httpx.TransportError as error:
                outcome.append(error)

        sender = threading.Thread(target=send)
        sender.start()
        try:
            wait_for(lambda: staging.is_dir() and any(staging.iterdir()), 60, "the upload to be staged")
            worker.send_signal(signal.SIGKILL)
            wait_for(lambda: [w for w in service.workers() if w.pid != worker.pid], 90, "a new HTTP worker")
            wait_for(lambda: not any(staging.iterdir()), 30, "the restarted worker to sweep the staging area")
        finally:
            body.release.set()
            sender.join(timeout=120)
        assert isinstance(outcome[0], httpx.TransportError), outcome
        with service.client() as http:
            trials = http.get("/api/trials", headers=account.headers).json()
        assert trials == []
    assert list(settings.blob_dir.glob("??/*")) == []
