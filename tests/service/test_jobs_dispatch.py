"""Dispatch on a real Dask cluster, the jobs routes over real HTTP, live progress, cancellation,
and a worker started by `run_worker` for an external scheduler."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from jobs_support import (
    STRIDES_PER_LOG,
    assert_completed_once,
    at_barrier,
    bearer_for,
    dispatch_settings,
    job_in,
    job_row,
    live_server,
    queue_trial,
    release,
    external_scheduler,  # noqa: F401 - a fixture
    sse_events,
    tls_files,
    stored_indexes,
    trial_row,
    wait_for,
)
from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.models import JobState, TrialStatus

JOB_TIMEOUT_S = 90.0


def test_progress_streams_live_until_the_job_succeeds(
    settings: Settings, external_scheduler: str, tmp_path: Path  # noqa: F811
) -> None:
    app = create_app(dispatch_settings(settings, regenlab_scheduler_address=external_scheduler))
    factory = app.state.services.session_factory
    headers = bearer_for(factory, "North", "clinician@north.example")
    barrier = tmp_path / "go"
    queued = queue_trial(app.state.services.settings, factory, barrier=barrier)
    received: list[dict[str, object]] = []
    with live_server(app) as url, httpx.Client(base_url=url, headers=headers, timeout=JOB_TIMEOUT_S) as http:
        app.state.services.job_runner.notify()
        with http.stream("GET", f"/api/jobs/{queued.job_id}/events") as response:
            assert response.status_code == 200
            assert response.headers["content-type"].startswith("text/event-stream")
            for event, data in sse_events(response.iter_lines()):
                assert event == "job"
                received.append(json.loads(data))
                if received[-1]["message"] == "waiting at the barrier":
                    assert not barrier.exists()  # this event arrived while the attempt was still running
                    release(barrier)
        final = http.get(f"/api/jobs/{queued.job_id}").json()
    assert barrier.exists(), "the stream never reported the attempt waiting at its barrier"
    assert received[-1] == final and final["state"] == "succeeded" and final["progress"] == 100.0
    assert final["attempts"] == 1 and final["error"] is None and final["finished_at"] is not None
    assert final["kind"] == "gated_analysis" and final["result"] == {"n_strides": STRIDES_PER_LOG}
    progress = [float(job["progress"]) for job in received if job["state"] == "running"]
    assert progress == sorted(progress) and progress[0] < 5  # from the barrier (1 %) on, never backwards
    assert_completed_once(factory, queued)


def test_jobs_are_scoped_to_the_clinic_and_need_a_login(settings: Settings) -> None:
    app = create_app(settings, run_jobs=False)
    factory = app.state.services.session_factory
    north = bearer_for(factory, "North", "n@north.example")
    south = bearer_for(factory, "South", "s@south.example")
    queued = queue_trial(settings, factory, clinic="North")
    with live_server(app) as url, httpx.Client(base_url=url, timeout=30) as http:
        for method, path in (("GET", ""), ("DELETE", ""), ("GET", "/events")):
            foreign = http.request(method, f"/api/jobs/{queued.job_id}{path}", headers=south)
            assert foreign.status_code == 404, (method, path)
            assert foreign.headers["content-type"] == "application/problem+json"
            assert foreign.json()["code"] == "not_found"
            assert http.request(method, f"/api/jobs/{queued.job_id}{path}").status_code == 401
        assert http.get(f"/api/jobs/{queued.job_id}", headers=north).json()["state"] == "queued"
        assert job_row(factory, queued.job_id).state is JobState.queued  # the foreign DELETE changed nothing


def test_cancelling_a_queued_job_is_immediate_and_a_second_cancel_conflicts(settings: Settings) -> None:
    app = create_app(settings, run_jobs=False)
    factory = app.state.services.session_factory
    headers = bearer_for(factory, "North", "n@north.example")
    queued = queue_trial(settings, factory)
    with live_server(app) as url, httpx.Client(base_url=url, headers=headers, timeout=30) as http:
        response = http.delete(f"/api/jobs/{queued.job_id}")
        assert response.status_code == 202 and response.json()["state"] == "cancelled"
        again = http.delete(f"/api/jobs/{queued.job_id}")
        assert again.status_code == 409 and again.json()["code"] == "job_finished"
        assert "already cancelled" in again.json()["detail"]
        with http.stream("GET", f"/api/jobs/{queued.job_id}/events") as stream:
            events = list(sse_events(stream.iter_lines()))
    assert [json.loads(data)["state"] for _, data in events] == ["cancelled"]  # a finished job: one event, then end
    trial = trial_row(factory, queued.trial_id)
    assert trial.status is TrialStatus.failed and trial.error["code"] == "cancelled"


def test_cancelling_a_running_job_stops_it_at_its_next_check(
    settings: Settings, external_scheduler: str, tmp_path: Path  # noqa: F811
) -> None:
    app = create_app(dispatch_settings(settings, regenlab_scheduler_address=external_scheduler))
    factory = app.state.services.session_factory
    headers = bearer_for(factory, "North", "n@north.example")
    queued = queue_trial(app.state.services.settings, factory, barrier=tmp_path / "never")
    with live_server(app) as url, httpx.Client(base_url=url, headers=headers, timeout=30) as http:
        app.state.services.job_runner.notify()
        wait_for(lambda: at_barrier(factory, queued.job_id), JOB_TIMEOUT_S, "the job's attempt to wait at its barrier")
        response = http.delete(f"/api/jobs/{queued.job_id}")
        assert response.status_code == 202 and response.json()["state"] == "running"
        assert response.json()["message"] == "cancelling"
        wait_for(lambda: job_in(factory, queued.job_id, JobState.cancelled), 30, "the attempt to stop at its check")
        assert http.delete(f"/api/jobs/{queued.job_id}").status_code == 409
    trial = trial_row(factory, queued.trial_id)
    assert trial.status is TrialStatus.failed and trial.error == {"code": "cancelled", "detail": "the analysis was cancelled"}
    assert stored_indexes(factory, queued.trial_id) == []


@pytest.mark.parametrize("transport", ["tcp", "tls"])
def test_a_worker_started_by_run_worker_serves_an_external_scheduler(
    settings: Settings, tmp_path: Path, transport: str
) -> None:
    from distributed import LocalCluster

    from regenlab_api.db import make_engine, make_session_factory
    from regenlab_worker.pool import tls_security
    from regenlab_api.jobs.dispatcher import Dispatcher
    from regenlab_api.migrate import upgrade_to_head
    from regenlab_api.services import Services

    tls = tls_files(tmp_path) if transport == "tls" else {}
    tls_settings = {name.lower(): value for name, value in tls.items()}
    security = tls_security(*tls.values()) if tls else None
    with LocalCluster(n_workers=0, processes=True, dashboard_address=None, host="127.0.0.1",
                      security=security) as scheduler_only:
        address = scheduler_only.scheduler_address
        assert address.startswith(f"{transport}://")
        env = {**os.environ, "REGENLAB_SCHEDULER_ADDRESS": address, "REGENLAB_DATA_DIR": str(settings.regenlab_data_dir),
               **tls}
        worker = subprocess.Popen([sys.executable, "-c", "from regenlab_api.serve import run_worker; run_worker()"],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            wait_for(lambda: len(scheduler_only.scheduler.workers) == 1, 60, "the worker to join")
            own = dispatch_settings(settings, regenlab_scheduler_address=address, **tls_settings)
            engine = make_engine(own)
            upgrade_to_head(engine)
            services = Services(settings=own, engine=engine, session_factory=make_session_factory(engine))
            queued = queue_trial(own, services.session_factory)
            dispatcher = Dispatcher(services)
            dispatcher.start()
            try:
                wait_for(lambda: job_in(services.session_factory, queued.job_id, JobState.succeeded), JOB_TIMEOUT_S,
                         "the job to succeed on the external worker")
            finally:
                dispatcher.stop()
            assert_completed_once(services.session_factory, queued)
            engine.dispose()
            worker.send_signal(signal.SIGTERM)
            assert worker.wait(timeout=60) == 0, worker.stderr.read().decode() if worker.stderr else ""
        finally:
            if worker.poll() is None:
                worker.kill()
                worker.wait()


#: One intruder's attempt, in a process of its own: a Dask client that hangs while it starts
#: (seen once: its loop thread never signalled) must not hang the test run; it ran no task either.
_INTRUDER = """
import os, sys
from distributed import Client
from distributed.security import Security
target, credentials = sys.argv[1], sys.argv[2]
security = Security.temporary() if credentials == "foreign" else None
with Client(target, timeout=5, security=security, set_as_default=False) as intruder:
    print("RAN", intruder.submit(os.getpid).result(timeout=5))
"""
INTRUDER_TIMEOUT_S = 60.0


def _an_intruder_ran_a_task(target: str, credentials: str) -> bool:
    """Whether a client at `target` with no credentials ("none") or another cluster's ("foreign")
    ran a task: refused, torn down, timed out or hung, it did not."""
    try:
        done = subprocess.run([sys.executable, "-c", _INTRUDER, target, credentials], capture_output=True, text=True,
                              timeout=INTRUDER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return False
    return done.returncode == 0 and "RAN" in done.stdout


def test_the_embedded_cluster_takes_work_only_from_its_own_dispatcher(settings: Settings) -> None:
    from regenlab_api.jobs.dispatcher import Dispatcher

    app = create_app(dispatch_settings(settings), run_jobs=False)
    services = app.state.services
    dispatcher = Dispatcher(services)
    dispatcher.start()
    try:
        assert dispatcher.wait_ready(120)
        address = dispatcher.scheduler_address
        assert address is not None and address.startswith("tls://127.0.0.1:")
        worker_addresses = list(dispatcher._client.scheduler_info()["workers"])  # type: ignore[union-attr]
        assert worker_addresses and all(w.startswith("tls://127.0.0.1:") for w in worker_addresses)
        for target in (address, *worker_addresses):
            for credentials in ("none", "foreign"):  # no credentials; credentials of another cluster
                assert not _an_intruder_ran_a_task(target, credentials), (target, credentials)
            assert not _an_intruder_ran_a_task(target.replace("tls://", "tcp://"), "none"), target
        queued = queue_trial(services.settings, services.session_factory)
        dispatcher.notify()
        wait_for(lambda: job_in(services.session_factory, queued.job_id, JobState.succeeded), JOB_TIMEOUT_S,
                 "the job to succeed on the TLS cluster")
    finally:
        dispatcher.stop()
    assert_completed_once(services.session_factory, queued)


def test_the_event_stream_ends_when_the_client_disconnects(settings: Settings) -> None:
    from regenlab_api.api.routes.jobs import open_event_streams

    app = create_app(settings, run_jobs=False)  # the job stays queued: the stream would never end by itself
    factory = app.state.services.session_factory
    headers = bearer_for(factory, "North", "n@north.example")
    queued = queue_trial(settings, factory)
    with live_server(app) as url:
        with httpx.Client(base_url=url, headers=headers, timeout=30) as http:
            with http.stream("GET", f"/api/jobs/{queued.job_id}/events") as response:
                events = sse_events(response.iter_lines())  # held: dropping it would close the connection
                event, data = next(events)
                assert (event, json.loads(data)["state"]) == ("job", "queued")
                assert open_event_streams() == 1
        wait_for(lambda: open_event_streams() == 0, 10, "the server to end the stream of a departed client")
