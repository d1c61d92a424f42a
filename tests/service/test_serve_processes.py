"""`regenlab serve`: HTTP worker processes that only serve, beside the machine's one dispatcher."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import psutil

from jobs_support import bearer_for, generated_log, job_row, listeners, wait_for
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_api.jobs.dispatcher import TEST_DELAY_ENV
from regenlab_api.jobs.wake import RemoteWake, WakeListener
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import JobState
from regenlab_api.serve import default_workers

JOB_TIMEOUT_S = 120.0
WORKERS = 2


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_a_wake_datagram_reaches_the_listener() -> None:
    woken = threading.Event()
    listener = WakeListener(woken.set)
    listener.start()
    sender = RemoteWake(listener.address)
    try:
        sender.notify()
        assert woken.wait(10), "the wake datagram did not arrive"
    finally:
        sender.stop()
        listener.stop()


def test_the_default_is_at_least_two_workers_and_at_most_four() -> None:
    assert 2 <= default_workers() <= 4


def test_serve_runs_one_dispatcher_beside_http_workers_that_wake_it(settings: Settings, tmp_path: Path) -> None:
    engine = make_engine(settings)
    upgrade_to_head(engine)
    factory = make_session_factory(engine)
    headers = bearer_for(factory, "North", "n@north.example")
    port = _free_port()
    # The dispatcher's own tick is far off: only the workers' wake datagrams get the jobs claimed in time.
    env = {**os.environ, "DATABASE_URL": settings.sqlalchemy_url, "REGENLAB_DATA_DIR": str(settings.regenlab_data_dir),
           "REGENLAB_DISPATCH_INTERVAL_S": "300", TEST_DELAY_ENV: "0.5"}
    code = f"from regenlab_api.serve import serve; serve('127.0.0.1', {port}, workers={WORKERS})"
    log_path = tmp_path / "serve.log"
    with open(log_path, "ab") as log:
        process = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=log, stderr=log,
                                   start_new_session=True)
    try:
        supervisor = psutil.Process(process.pid)
        wait_for(lambda: len(listeners(supervisor, port)) == WORKERS, 90, "the HTTP workers to listen")
        workers = listeners(supervisor, port)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", headers=headers, timeout=60) as http:
            wait_for(lambda: http.get("/api/health").status_code == 200, 60, "the API to serve")
            job_ids = [http.post("/api/trials", files={"file": (f"walk{i}.mcap", generated_log(seed=20 + i))})
                       .json()["job_id"] for i in range(3)]
            owners: set[str] = set()

            def all_succeeded() -> bool:
                jobs = [job_row(factory, job_id) for job_id in job_ids]
                owners.update(job.lease_owner for job in jobs if job.lease_owner)
                assert not any(job.state is JobState.failed for job in jobs), [job.error for job in jobs]
                return all(job.state is JobState.succeeded for job in jobs)

            wait_for(all_succeeded, JOB_TIMEOUT_S, "the uploaded jobs to succeed", interval_s=0.02)
        assert owners, "no running job was observed"
        claimed_by = {owner.split("/")[0].rsplit("-", 2)[1] for owner in owners}
        assert claimed_by == {str(process.pid)}  # the supervisor's dispatcher, and only it
        assert all(not worker.children() for worker in workers)  # no worker runs a cluster of its own
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=60)
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
        engine.dispose()
    assert process.returncode == 0, log_path.read_text()
