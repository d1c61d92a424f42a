"""Helpers for the job tests: real generated logs in the blob store, trial and job rows, polling."""

from __future__ import annotations

import hashlib
import io
import logging
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TypeVar

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from regenlab_api.config import Settings
from regenlab_api.db import session_scope
from regenlab_worker.storage import blob_path
from regenlab_api.models import Blob, Clinic, Job, JobState, Stride, Trial
from regenlab_core.analysis import analyze
from regenlab_core.logio import read_trial, write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema.jobs import ANALYZE_TRIAL, GATED_ANALYSIS

T = TypeVar("T")
STRIDES_PER_LOG = 6


@lru_cache(maxsize=4)
def generated_log(seed: int = 11, strides: int = STRIDES_PER_LOG) -> bytes:
    """A real MCAP trial log (zstd chunks) of `strides` full strides at 1.0 m/s."""
    trial = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=strides, switch_every=3, seed=seed))
    buffer = io.BytesIO()
    write_mcap(buffer, trial.samples)
    return buffer.getvalue()


@lru_cache(maxsize=4)
def expected_strides(seed: int = 11, strides: int = STRIDES_PER_LOG) -> list[dict[str, object]]:
    """What the core's analysis makes of that log, for comparison with stored rows."""
    return analyze(read_trial(io.BytesIO(generated_log(seed, strides)))).to_dict()["strides"]


def store_blob(settings: Settings, session: Session, data: bytes) -> str:
    sha256 = hashlib.sha256(data).hexdigest()
    path = blob_path(settings.blob_dir, sha256)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    if session.get(Blob, sha256) is None:
        session.add(Blob(sha256=sha256, size_bytes=len(data)))
    return sha256


@dataclass(frozen=True)
class QueuedTrial:
    clinic_id: str
    trial_id: str
    job_id: str


def ensure_clinic(session: Session, name: str = "North") -> str:
    clinic = session.execute(select(Clinic).where(Clinic.name == name)).scalar_one_or_none()
    if clinic is None:
        clinic = Clinic(name=name)
        session.add(clinic)
        session.flush()
    return clinic.id


def queue_trial(settings: Settings, factory: sessionmaker[Session], data: bytes | None = None,
                *, clinic: str = "North", max_attempts: int = 3, barrier: Path | None = None) -> QueuedTrial:
    """What an upload leaves behind: a blob, a queued trial and its queued analyze job; with a
    `barrier`, a `gated_analysis` job instead, whose attempts wait until that file exists."""
    data = generated_log() if data is None else data
    with session_scope(factory) as session:
        clinic_id = ensure_clinic(session, clinic)
        sha256 = store_blob(settings, session, data)
        trial = Trial(clinic_id=clinic_id, blob_sha256=sha256, filename="walk.mcap")
        session.add(trial)
        session.flush()
        kind, params = (ANALYZE_TRIAL, None) if barrier is None else (GATED_ANALYSIS, {"barrier_path": str(barrier)})
        job = Job(clinic_id=clinic_id, kind=kind, params=params, trial_id=trial.id, max_attempts=max_attempts)
        session.add(job)
        session.flush()
        return QueuedTrial(clinic_id, trial.id, job.id)


def release(barrier: Path) -> None:
    """Let the attempts waiting at this barrier go on."""
    barrier.write_bytes(b"")


def at_barrier(factory: sessionmaker[Session], job_id: str) -> bool:
    """The job's attempt is running and waits at its barrier (it said so)."""
    job = job_row(factory, job_id)
    return job.state is JobState.running and job.message == "waiting at the barrier"


def wait_for(condition: Callable[[], T], timeout_s: float, what: str, interval_s: float = 0.05) -> T:
    """Poll `condition` until it returns something truthy; fail with `what` at the deadline."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(interval_s)


def job_row(factory: sessionmaker[Session], job_id: str) -> Job:
    with factory() as session:
        return session.execute(select(Job).where(Job.id == job_id)).scalar_one()


def trial_row(factory: sessionmaker[Session], trial_id: str) -> Trial:
    with factory() as session:
        return session.execute(select(Trial).where(Trial.id == trial_id)).scalar_one()


def job_in(factory: sessionmaker[Session], job_id: str, *states: JobState) -> Job | None:
    job = job_row(factory, job_id)
    return job if job.state in states else None


def stored_indexes(factory: sessionmaker[Session], trial_id: str) -> list[int]:
    with factory() as session:
        return list(session.execute(select(Stride.index).where(Stride.trial_id == trial_id)
                                    .order_by(Stride.index)).scalars())


def stride_count(factory: sessionmaker[Session]) -> int:
    with factory() as session:
        return int(session.execute(select(func.count()).select_from(Stride)).scalar_one())


def assert_completed_once(factory: sessionmaker[Session], queued: QueuedTrial) -> Job:
    """The job succeeded and the trial holds each of the core's strides exactly once."""
    job = job_row(factory, queued.job_id)
    assert job.state is JobState.succeeded, (job.state, job.error, job.message)
    assert job.progress == 100.0 and job.lease_owner is None and job.finished_at is not None
    trial = trial_row(factory, queued.trial_id)
    expected = expected_strides()
    indexes = stored_indexes(factory, queued.trial_id)
    assert trial.status.value == "analyzed" and trial.n_strides == len(expected) == STRIDES_PER_LOG
    assert indexes == sorted({record["index"] for record in expected})  # type: ignore[type-var]
    with factory() as session:
        records = session.execute(select(Stride.record).where(Stride.trial_id == queued.trial_id)
                                  .order_by(Stride.index)).scalars().all()
    assert [r["electrical_j"] for r in records] == [r["electrical_j"] for r in expected]
    return job


def data_dir_of(settings: Settings) -> Path:
    return settings.regenlab_data_dir.resolve()


# --- the API over real HTTP -------------------------------------------------------------


def bearer_for(factory: sessionmaker[Session], clinic: str, email: str) -> dict[str, str]:
    """An account in `clinic` and the Authorization header of a fresh token for it."""
    from regenlab_api import crud
    from regenlab_api.models import Clinic as ClinicRow

    with session_scope(factory) as session:
        clinic_id = ensure_clinic(session, clinic)
        user = crud.create_user(session, clinic=session.get(ClinicRow, clinic_id), email=email,
                                password="correct horse battery", role="clinician")
        token = crud.issue_token(session, user=user, ttl_s=3600)
    return {"Authorization": f"Bearer {token}"}


@contextmanager
def live_server(app: object) -> Iterator[str]:
    """Serve `app` with uvicorn on a free loopback port (lifespan included); yields the base URL."""
    import uvicorn

    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="on",  # type: ignore[arg-type]
                            timeout_graceful_shutdown=10)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
    thread.start()
    wait_for(lambda: server.started or not thread.is_alive(), 60, "uvicorn to start")
    assert server.started, "uvicorn did not start"
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=90)


def sse_events(lines: Iterator[str], timeout_s: float = 120.0) -> Iterator[tuple[str, str]]:
    """(event, data) pairs of a text/event-stream; fails once `timeout_s` have passed (keep-alive
    comments would otherwise let a stalled stream run forever)."""
    deadline = time.monotonic() + timeout_s
    event, data = "message", []
    for line in lines:
        if time.monotonic() > deadline:
            raise AssertionError(f"the event stream was still open after {timeout_s} s")
        if line == "":
            if data:
                yield event, "\n".join(data)
            event, data = "message", []
        elif line.startswith("event:"):
            event = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].lstrip())


# --- Dask --------------------------------------------------------------------------------


@pytest.fixture
def external_scheduler(settings: Settings, tmp_path: Path) -> Iterator[str]:
    """A real cluster (a scheduler and one worker process with two threads) reading this test's
    data directory, used by the dispatchers under test as their external scheduler."""
    from distributed import LocalCluster

    from regenlab_worker.pool import StoragePlugin

    local_dir = tmp_path / "dask"
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None, host="127.0.0.1",
                      local_directory=str(local_dir), silence_logs=logging.ERROR,
                      plugins=(StoragePlugin(settings.regenlab_data_dir.resolve()),)) as cluster:
        yield cluster.scheduler_address


def tls_files(directory: Path) -> dict[str, str]:
    """One self-signed certificate and its key as files (the CA, and every party's own pair), as
    the REGENLAB_DASK_TLS_* variables that name them."""
    from distributed.security import Security

    temporary = Security.temporary()
    cert, key = directory / "cluster.pem", directory / "cluster.key"
    cert.write_text(str(temporary.tls_ca_file))
    key.write_text(str(temporary.tls_client_key))
    return {"REGENLAB_DASK_TLS_CA_FILE": str(cert), "REGENLAB_DASK_TLS_CERT_FILE": str(cert),
            "REGENLAB_DASK_TLS_KEY_FILE": str(key)}


def dispatch_settings(settings: Settings, **values: object) -> Settings:
    """Test settings with a fast dispatcher tick; `values` override further settings."""
    return settings.model_copy(update={"regenlab_dispatch_interval_s": 0.1, **values})
