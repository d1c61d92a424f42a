"""Faults with real processes: a worker SIGKILLed mid-job, the API stopped or killed mid-job,
two dispatchers on one database.  Every job must end succeeded with each stride stored once.

The interrupted jobs are `gated_analysis` jobs: an analysis whose attempt waits at a barrier
file, so the fault is injected while an attempt provably runs, and the test lets it go on."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
from distributed import Client

from serve_support import free_port
from jobs_support import (
    assert_completed_once,
    at_barrier,
    dispatch_settings,
    job_in,
    job_row,
    live_server,
    queue_trial,
    release,
    external_scheduler,  # noqa: F401 - a fixture
    stored_indexes,
    wait_for,
)
from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_api.jobs.dispatcher import Dispatcher
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import JobState
from regenlab_api.services import Services

JOB_TIMEOUT_S = 120.0


def _at_barrier_in_attempt(factory, job_id: str, attempt: int) -> bool:  # type: ignore[no-untyped-def]
    return at_barrier(factory, job_id) and job_row(factory, job_id).attempts == attempt


def test_a_sigkilled_worker_is_replaced_and_the_job_completes_once(settings: Settings, tmp_path: Path) -> None:
    app = create_app(dispatch_settings(settings))  # embedded LocalCluster
    services = app.state.services
    barrier = tmp_path / "go"
    queued = queue_trial(services.settings, services.session_factory, barrier=barrier)
    with live_server(app):
        dispatcher = services.job_runner
        assert dispatcher.wait_ready(60)
        dispatcher.notify()
        wait_for(lambda: at_barrier(services.session_factory, queued.job_id), JOB_TIMEOUT_S,
                 "the job's attempt to wait at its barrier")
        with Client(dispatcher.scheduler_address, security=dispatcher.security, set_as_default=False) as client:
            pids = client.run(os.getpid)
            [busy] = [worker for worker, keys in client.processing().items() if any(queued.job_id in str(k) for k in keys)]
            os.kill(pids[busy], signal.SIGKILL)
            wait_for(lambda: _at_barrier_in_attempt(services.session_factory, queued.job_id, 2), JOB_TIMEOUT_S,
                     "a second attempt on a fresh worker")
            release(barrier)
            job = wait_for(lambda: job_in(services.session_factory, queued.job_id, JobState.succeeded), JOB_TIMEOUT_S,
                           "the job to succeed after the worker was killed")
            new_pids = set(client.run(os.getpid).values())
    assert pids[busy] not in new_pids and len(new_pids) == 1  # the nanny started a fresh worker process
    assert job.attempts == 2
    assert_completed_once(services.session_factory, queued)


def test_stopping_the_api_mid_job_hands_the_job_to_the_next_start(settings: Settings, tmp_path: Path) -> None:
    first = create_app(dispatch_settings(settings))
    factory = first.state.services.session_factory
    barrier = tmp_path / "go"
    queued = queue_trial(first.state.services.settings, factory, barrier=barrier)
    with live_server(first):
        first.state.services.job_runner.notify()
        wait_for(lambda: at_barrier(factory, queued.job_id), JOB_TIMEOUT_S, "the job's attempt to wait at its barrier")
    stopped = job_row(factory, queued.job_id)
    assert (stopped.state, stopped.lease_owner, stopped.attempts) == (JobState.queued, None, 0)
    assert stored_indexes(factory, queued.trial_id) == []

    second = create_app(dispatch_settings(settings))
    with live_server(second):
        wait_for(lambda: _at_barrier_in_attempt(factory, queued.job_id, 1), JOB_TIMEOUT_S,
                 "the restarted API to attempt the job again")
        release(barrier)
        job = wait_for(lambda: job_in(second.state.services.session_factory, queued.job_id, JobState.succeeded),
                       JOB_TIMEOUT_S, "the restarted API to finish the job")
    assert job.attempts == 1  # the interrupted attempt was handed back, not used up
    assert_completed_once(second.state.services.session_factory, queued)


@contextmanager
def _api_process(settings: Settings, log_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    """`serve()` in its own process group (the API, its dispatcher and its cluster's workers)."""
    port = free_port()
    env = {**os.environ, "DATABASE_URL": settings.sqlalchemy_url, "REGENLAB_DATA_DIR": str(settings.regenlab_data_dir),
           "REGENLAB_JOB_LEASE_S": "2", "REGENLAB_DISPATCH_INTERVAL_S": "0.1"}
    code = f"from regenlab_api.serve import serve; serve('127.0.0.1', {port})"
    with open(log_path, "ab") as log:
        process = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=log, stderr=log, start_new_session=True)
    try:
        def healthy() -> bool:
            assert process.poll() is None, log_path.read_text()
            try:
                return httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200
            except httpx.TransportError:
                return False

        wait_for(healthy, 60, "the API process to serve", interval_s=0.1)
        yield process
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)


def test_killing_the_api_process_group_mid_job_still_completes_once(settings: Settings, tmp_path: Path) -> None:
    engine = make_engine(settings)
    upgrade_to_head(engine)
    factory = make_session_factory(engine)
    barrier = tmp_path / "go"
    queued = queue_trial(settings, factory, barrier=barrier)
    with _api_process(settings, tmp_path / "api.log") as first:
        wait_for(lambda: at_barrier(factory, queued.job_id), JOB_TIMEOUT_S, "the job's attempt to wait at its barrier")
        os.killpg(first.pid, signal.SIGKILL)  # the API, its dispatcher and its workers, with no clean-up
        first.wait(timeout=30)
    crashed = job_row(factory, queued.job_id)
    assert crashed.state is JobState.running and crashed.attempts == 1  # nobody released the lease
    with _api_process(settings, tmp_path / "api.log"):
        wait_for(lambda: _at_barrier_in_attempt(factory, queued.job_id, 2), JOB_TIMEOUT_S,
                 "the next API to take the job over once its lease expired")
        release(barrier)
        job = wait_for(lambda: job_in(factory, queued.job_id, JobState.succeeded), JOB_TIMEOUT_S,
                       "the next API to finish the job")
    assert job.attempts == 2
    assert_completed_once(factory, queued)
    engine.dispose()


def test_two_dispatchers_on_one_database_never_run_a_job_twice(
    settings: Settings, external_scheduler: str  # noqa: F811
) -> None:
    own = dispatch_settings(settings, regenlab_scheduler_address=external_scheduler)
    engines = [make_engine(own) for _ in range(2)]
    upgrade_to_head(engines[0])
    services = [Services(settings=own, engine=engine, session_factory=make_session_factory(engine)) for engine in engines]
    factory = services[0].session_factory
    trials = [queue_trial(own, factory) for _ in range(6)]
    dispatchers = [Dispatcher(s) for s in services]
    for dispatcher in dispatchers:
        dispatcher.start()
    try:
        for queued in trials:
            wait_for(lambda: job_in(factory, queued.job_id, JobState.succeeded), JOB_TIMEOUT_S, "every job to succeed")
    finally:
        for dispatcher in dispatchers:
            dispatcher.stop()
    for queued in trials:
        assert assert_completed_once(factory, queued).attempts == 1  # claimed once: never run twice
    for engine in engines:
        engine.dispose()
