"""Uploads: streamed into the content-addressed store, one transaction for Trial + Job."""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from regenlab_api.config import Settings
from regenlab_api.db import session_scope
from regenlab_api.models import Blob, Job, Trial
from regenlab_api.services import Services

from serve_support import free_port
from service_support import Account, TrialLog, files_under, make_account, upload


def _count(services: Services, model: type) -> int:
    with session_scope(services.session_factory) as session:
        return session.scalar(select(func.count()).select_from(model))


def test_upload_stores_blob_trial_and_queued_job(client: TestClient, services: Services, alice: Account,
                                                 trial_log: TrialLog) -> None:
    response = upload(client, alice, trial_log.content, filename="../../etc/walk 1.mcap")
    assert response.status_code == 202, response.text
    body = response.json()
    sha256 = hashlib.sha256(trial_log.content).hexdigest()
    assert body["blob_sha256"] == sha256 and body["duplicate"] is False
    blob_dir = services.settings.blob_dir
    path = blob_dir / sha256[:2] / sha256[2:]
    assert files_under(blob_dir) == [path]
    assert path.read_bytes() == trial_log.content
    assert not os.stat(path).st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH)
    with session_scope(services.session_factory) as session:
        blob = session.get(Blob, sha256)
        trial = session.get(Trial, body["trial_id"])
        job = session.get(Job, body["job_id"])
        assert blob.size_bytes == len(trial_log.content)
        assert (trial.clinic_id, trial.uploaded_by, trial.filename, trial.status.value) == \
            (alice.clinic_id, alice.user_id, "walk 1.mcap", "queued")
        assert (job.kind, job.trial_id, job.state.value, job.attempts, job.clinic_id) == \
            ("analyze_trial", trial.id, "queued", 0, alice.clinic_id)


def test_identical_upload_reuses_the_blob_but_makes_a_new_trial(
        client: TestClient, services: Services, alice: Account, bob: Account, trial_log: TrialLog) -> None:
    first = upload(client, alice, trial_log.content).json()
    second = upload(client, alice, trial_log.content, filename="again.mcap").json()
    assert second["duplicate"] is True and second["blob_sha256"] == first["blob_sha256"]
    assert second["trial_id"] != first["trial_id"] and second["job_id"] != first["job_id"]
    # Another clinic is not told that someone else has the same file; storage is still shared.
    third = upload(client, bob, trial_log.content).json()
    assert third["duplicate"] is False and third["blob_sha256"] == first["blob_sha256"]
    assert len(files_under(services.settings.blob_dir)) == 1
    assert (_count(services, Blob), _count(services, Trial), _count(services, Job)) == (1, 3, 3)


def test_upload_links_patient_and_device(client: TestClient, alice: Account, trial_log: TrialLog) -> None:
    patient = client.post("/api/patients", json={"code": "P1", "body_mass_kg": 85, "side": "left"},
                          headers=alice.headers).json()
    device = client.post("/api/devices", json={"name": "knee"}, headers=alice.headers).json()
    body = upload(client, alice, trial_log.content, patient_id=patient["id"], device_id=device["id"]).json()
    trial = client.get(f"/api/trials/{body['trial_id']}", headers=alice.headers).json()
    assert (trial["patient_id"], trial["device_id"]) == (patient["id"], device["id"])


class _RecordingRunner:
    def __init__(self) -> None:
        self.notified = 0

    def start(self) -> None: ...
    def stop(self) -> None: ...

    def notify(self) -> None:
        self.notified += 1


def test_upload_wakes_the_job_runner(client: TestClient, services: Services, alice: Account,
                                     trial_log: TrialLog) -> None:
    runner = _RecordingRunner()
    services.job_runner = runner
    upload(client, alice, trial_log.content)
    assert runner.notified == 1
    upload(client, alice, b"")  # refused: nothing queued, nobody woken
    assert runner.notified == 1


# --- a real server, a real chunked upload -------------------------------------------------


@pytest.fixture
def server(settings: Settings) -> Iterator[tuple[str, Settings]]:
    """uvicorn in its own process, upload limit 2 MB."""
    port = free_port()
    env = {**os.environ, "DATABASE_URL": settings.database_url, "REGENLAB_DATA_DIR": str(settings.regenlab_data_dir),
           "REGENLAB_MAX_UPLOAD_BYTES": str(2_000_000)}
    code = ("import uvicorn; from regenlab_api.app import create_app; "
            f"uvicorn.run(create_app(run_jobs=False), host='127.0.0.1', port={port}, log_level='warning')")
    process = subprocess.Popen([sys.executable, "-c", code], env=env)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    try:
        while True:
            try:
                if httpx.get(f"{url}/api/health").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert process.poll() is None, "the server exited"
            assert time.monotonic() < deadline, "the server did not come up"
            time.sleep(0.05)
        yield url, Settings(regenlab_data_dir=settings.regenlab_data_dir, database_url=settings.database_url)
    finally:
        process.terminate()
        process.wait(timeout=10)


def _chunked_multipart(content: bytes, chunk_bytes: int = 64 * 1024) -> Iterator[bytes]:
    yield (b"--b0undary\r\nContent-Disposition: form-data; name=\"file\"; filename=\"walk.mcap\"\r\n"
           b"Content-Type: application/octet-stream\r\n\r\n")
    for start in range(0, len(content), chunk_bytes):
        yield content[start:start + chunk_bytes]
    yield b"\r\n--b0undary--\r\n"


def test_chunked_upload_without_length_is_streamed_and_size_limited(
        server: tuple[str, Settings], trial_log: TrialLog) -> None:
    url, settings = server
    from regenlab_api.app import create_app  # same database: make an account the server will see

    app = create_app(settings, run_jobs=False)
    account = make_account(app.state.services, clinic="North Clinic", email="alice@north.example")
    app.state.services.engine.dispose()
    headers = {**account.headers, "Content-Type": "multipart/form-data; boundary=b0undary"}
    assert len(trial_log.content) < 2_000_000
    accepted = httpx.post(f"{url}/api/trials", content=_chunked_multipart(trial_log.content), headers=headers)
    assert accepted.status_code == 202, accepted.text
    assert accepted.json()["blob_sha256"] == hashlib.sha256(trial_log.content).hexdigest()
    oversized = trial_log.content * 3  # 2.3 MB, sent without Content-Length
    refused = httpx.post(f"{url}/api/trials", content=_chunked_multipart(oversized), headers=headers)
    assert refused.status_code == 413
    assert refused.json()["code"] == "upload_too_large" and "2000000 bytes" in refused.json()["detail"]
    assert files_under(Path(settings.blob_dir)) == [Path(settings.blob_dir) / accepted.json()["blob_sha256"][:2]
                                                    / accepted.json()["blob_sha256"][2:]]
    assert httpx.get(f"{url}/api/trials", headers=account.headers).status_code == 200


@pytest.fixture(scope="session")
def demo_logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from regenlab_api.admin import write_demo_logs

    directory = tmp_path_factory.mktemp("demo")
    write_demo_logs(directory)
    return directory


def test_seed_demo_uploads_through_the_same_path_once(settings: Settings, demo_logs: Path) -> None:
    import shutil

    from regenlab_api.admin import DEMO_EMAIL, DEMO_PASSWORD, seed_demo
    from regenlab_api.app import create_app

    shutil.copytree(demo_logs, settings.regenlab_data_dir / "demo")
    seeded = seed_demo(settings)
    assert seed_demo(settings).trial_ids == seeded.trial_ids  # a second run adds nothing
    with TestClient(create_app(settings, run_jobs=False)) as client:
        token = client.post("/api/auth/token", data={"username": DEMO_EMAIL, "password": DEMO_PASSWORD}).json()
        headers = {"Authorization": f"Bearer {token['access_token']}"}
        trials = client.get("/api/trials", headers=headers).json()
        assert sorted(t["id"] for t in trials) == sorted(seeded.trial_ids)
        assert {t["status"] for t in trials} == {"queued"} and sorted(t["job_id"] for t in trials) == \
            sorted(seeded.job_ids)
        for path, trial_id in zip(seeded.log_paths, seeded.trial_ids):
            detail = client.get(f"/api/trials/{trial_id}", headers=headers).json()
            assert detail["blob_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
            assert detail["filename"] == path.name and detail["size_bytes"] == path.stat().st_size
        assert len(files_under(settings.blob_dir)) == 2
