"""`regenlab serve`: HTTP worker processes that only serve, beside the machine's one dispatcher."""

from __future__ import annotations

import threading
from pathlib import Path


from jobs_support import at_barrier, bearer_for, generated_log, job_row, queue_trial, release, wait_for
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_api.jobs.wake import RemoteWake, WakeListener
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import JobState
from regenlab_api.serve import default_workers
from serve_support import running_service, service_env

JOB_TIMEOUT_S = 120.0
WORKERS = 2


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
    # A job that waits at a barrier shows which dispatcher claimed it (its lease owner) for as long as
    # the test needs; it is queued before the service starts, so only an upload's wake gets it claimed.
    barrier = tmp_path / "go"
    gated = queue_trial(settings, factory, barrier=barrier)
    # The dispatcher's own tick is far off: only the workers' wake datagrams get the jobs claimed in time.
    env = service_env(settings, REGENLAB_DISPATCH_INTERVAL_S="300")
    try:
        with running_service(settings, tmp_path, workers=WORKERS, env=env) as service, \
                service.client(headers=headers) as http:
            workers = service.workers()
            job_ids = [http.post("/api/trials", files={"file": (f"walk{i}.mcap", generated_log(seed=20 + i))})
                       .json()["job_id"] for i in range(3)]
            waiting = wait_for(lambda: at_barrier(factory, gated.job_id) and job_row(factory, gated.job_id),
                               JOB_TIMEOUT_S, "the queued job to be claimed after an upload's wake")
            release(barrier)

            def all_succeeded() -> bool:
                jobs = [job_row(factory, job_id) for job_id in [*job_ids, gated.job_id]]
                assert not any(job.state is JobState.failed for job in jobs), [job.error for job in jobs]
                return all(job.state is JobState.succeeded for job in jobs)

            wait_for(all_succeeded, JOB_TIMEOUT_S, "the jobs to succeed")
            claimed_by = waiting.lease_owner.split("/")[0].rsplit("-", 2)[1]
            assert claimed_by == str(service.process.pid)  # the supervisor's dispatcher
            assert all(not worker.children() for worker in workers)  # no worker runs a cluster of its own
    finally:
        engine.dispose()
