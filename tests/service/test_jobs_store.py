"""Job rows: claims, leases, retries, cancellation and the idempotent result, on SQLite and PostgreSQL.

The attempts run in this process here (no Dask), through the worker's code and the service's
storing of their outcomes: what is tested is the SQL and its guards.
"""

from __future__ import annotations

import datetime as dt
import threading

import pytest
from sqlalchemy import update
from sqlalchemy.orm import Session, sessionmaker

from jobs_support import assert_completed_once, job_row, queue_trial, stored_indexes, trial_row
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory, session_scope
from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.jobs.kinds import ANALYSIS_CANCELLED
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import Job, JobState, TrialStatus, utc_now

LEASE_S = 30.0


@pytest.fixture
def factory(settings: Settings) -> sessionmaker[Session]:
    engine = make_engine(settings)
    upgrade_to_head(engine)
    yield make_session_factory(engine)
    engine.dispose()


def _expire_lease(factory: sessionmaker[Session], job_id: str) -> None:
    with session_scope(factory) as session:
        session.execute(update(Job).where(Job.id == job_id).values(lease_expires_at=utc_now() - dt.timedelta(seconds=1)))


def _run(settings: Settings, factory: sessionmaker[Session], job: store.ClaimedJob) -> str:
    """One attempt through the worker's code and the service's storing, in this process."""
    return run_in_process(factory, job, settings)


def test_claim_takes_a_queued_job_once_and_marks_the_trial(settings: Settings, factory: sessionmaker[Session]) -> None:
    queued = queue_trial(settings, factory)
    [job] = store.claim_next(factory, "d1", LEASE_S, limit=5)
    assert (job.id, job.kind, job.attempt) == (queued.job_id, "analyze_trial", 1)
    assert store.claim_next(factory, "d2", LEASE_S, limit=5) == []
    row = job_row(factory, job.id)
    assert row.state is JobState.running and row.lease_owner == job.lease_owner and row.lease_owner.startswith("d1/")
    assert trial_row(factory, queued.trial_id).status is TrialStatus.analyzing


def test_an_expired_lease_is_claimed_again_and_the_old_attempt_is_discarded(
    settings: Settings, factory: sessionmaker[Session]
) -> None:
    queued = queue_trial(settings, factory)
    [first] = store.claim_next(factory, "d1", LEASE_S)
    _expire_lease(factory, queued.job_id)
    [second] = store.claim_next(factory, "d2", LEASE_S)
    assert second.attempt == 2 and second.lease_owner != first.lease_owner
    assert not store.heartbeat(factory, queued.job_id, first.lease_owner, LEASE_S, progress=50)
    assert _run(settings, factory, first) == "discarded"
    assert stored_indexes(factory, queued.trial_id) == []
    assert _run(settings, factory, second) == "succeeded"
    assert_completed_once(factory, queued)
    assert _run(settings, factory, second) == "discarded"  # a duplicate delivery of the winning attempt changes nothing
    assert_completed_once(factory, queued)


def test_results_replace_earlier_partial_strides(settings: Settings, factory: sessionmaker[Session]) -> None:
    """Idempotence does not rely on the table being empty: the result transaction replaces rows."""
    from regenlab_api.models import Stride

    queued = queue_trial(settings, factory)
    with session_scope(factory) as session:
        session.add_all([Stride(trial_id=queued.trial_id, index=i, record={"stale": True}) for i in (0, 1, 99)])
    [job] = store.claim_next(factory, "d1", LEASE_S)
    assert _run(settings, factory, job) == "succeeded"
    assert_completed_once(factory, queued)


def test_a_job_fails_after_max_attempts_of_expired_leases(settings: Settings, factory: sessionmaker[Session]) -> None:
    queued = queue_trial(settings, factory, max_attempts=2)
    for attempt in (1, 2):
        [job] = store.claim_next(factory, "d1", LEASE_S)
        assert job.attempt == attempt
        _expire_lease(factory, queued.job_id)
    assert store.claim_next(factory, "d1", LEASE_S) == []
    row = job_row(factory, queued.job_id)
    assert (row.state, row.attempts, row.error["code"]) == (JobState.failed, 2, "lease_expired")
    assert trial_row(factory, queued.trial_id).status is TrialStatus.failed


def test_a_lost_worker_requeues_until_attempts_run_out(settings: Settings, factory: sessionmaker[Session]) -> None:
    queued = queue_trial(settings, factory, max_attempts=2)
    [job] = store.claim_next(factory, "d1", LEASE_S)
    assert store.requeue(factory, job.id, job.lease_owner, "worker died") is JobState.queued
    assert trial_row(factory, queued.trial_id).status is TrialStatus.queued
    [job] = store.claim_next(factory, "d1", LEASE_S)
    assert store.requeue(factory, job.id, "d1/someone-else", "late report") is None
    assert store.requeue(factory, job.id, job.lease_owner, "worker died") is JobState.failed
    row = job_row(factory, job.id)
    assert (row.attempts, row.error) == (2, {"code": "worker_lost", "detail": "worker died"})


def test_an_unreadable_log_fails_the_job_and_trial_without_retry(settings: Settings, factory: sessionmaker[Session]) -> None:
    queued = queue_trial(settings, factory, data=b"\x89MCAP0\r\n" + b"\x00" * 40)
    [job] = store.claim_next(factory, "d1", LEASE_S)
    assert _run(settings, factory, job) == "failed"
    row, trial = job_row(factory, job.id), trial_row(factory, queued.trial_id)
    assert row.state is JobState.failed and row.attempts == 1 and row.error["code"] == trial.error["code"]
    assert trial.status is TrialStatus.failed and trial.error["where"]["file"] == "walk.mcap"
    assert store.claim_next(factory, "d1", LEASE_S) == []


def test_cancel_of_a_queued_job_is_immediate_and_of_a_finished_one_is_refused(
    settings: Settings, factory: sessionmaker[Session]
) -> None:
    queued = queue_trial(settings, factory)
    assert store.request_cancel(factory, queued.job_id) == "cancelled"
    assert store.request_cancel(factory, queued.job_id) == "finished"
    assert store.claim_next(factory, "d1", LEASE_S) == []
    trial = trial_row(factory, queued.trial_id)
    assert trial.status is TrialStatus.failed and trial.error == ANALYSIS_CANCELLED
    assert store.request_cancel(factory, "no-such-job") == "missing"


def test_cancel_of_a_running_job_stops_it_at_its_next_check(settings: Settings, factory: sessionmaker[Session]) -> None:
    queued = queue_trial(settings, factory)
    [job] = store.claim_next(factory, "d1", LEASE_S)
    assert store.request_cancel(factory, job.id) == "requested"
    assert job_row(factory, job.id).cancel_requested
    assert _run(settings, factory, job) == "cancelled"
    row = job_row(factory, job.id)
    assert row.state is JobState.cancelled and row.lease_owner is None and stored_indexes(factory, queued.trial_id) == []
    assert trial_row(factory, queued.trial_id).error == {"code": "cancelled", "detail": "the analysis was cancelled"}


def test_release_hands_back_only_this_dispatchers_jobs_without_using_an_attempt(
    settings: Settings, factory: sessionmaker[Session]
) -> None:
    mine, theirs = queue_trial(settings, factory), queue_trial(settings, factory)
    store.claim(factory, mine.job_id, "d1", LEASE_S)
    store.claim(factory, theirs.job_id, "d10", LEASE_S)
    assert store.release_owned(factory, "d1") == 1
    assert (job_row(factory, mine.job_id).state, job_row(factory, mine.job_id).attempts) == (JobState.queued, 0)
    assert job_row(factory, theirs.job_id).state is JobState.running


def test_concurrent_claimers_never_share_a_job(settings: Settings) -> None:
    """Eight claimers on their own engines race for 40 jobs: every job is claimed exactly once."""
    engines = [make_engine(settings) for _ in range(8)]
    upgrade_to_head(engines[0])
    factories = [make_session_factory(engine) for engine in engines]
    jobs = {queue_trial(settings, factories[0]).job_id for _ in range(40)}
    barrier = threading.Barrier(len(factories))
    claims: list[list[str]] = [[] for _ in factories]

    def claimer(k: int) -> None:
        barrier.wait()
        while batch := store.claim_next(factories[k], f"d{k}", LEASE_S, limit=2):
            claims[k].extend(job.id for job in batch)

    threads = [threading.Thread(target=claimer, args=(k,)) for k in range(len(factories))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    all_claims = [job_id for batch in claims for job_id in batch]
    assert sorted(all_claims) == sorted(jobs)  # each job once, none twice
    assert sum(1 for batch in claims if batch) >= 2  # the race really was contended
    assert {job_row(factories[0], job_id).attempts for job_id in jobs} == {1}
    for engine in engines:
        engine.dispose()
