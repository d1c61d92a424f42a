"""One attempt of a job, from the service's side: the `JobSpec` a worker gets, and storing the
`JobOutcome` it returns, guarded by the attempt's lease so that a job completes exactly once.

The dispatcher runs attempts on the worker pool; `run_in_process` runs one here, through the
same worker code (`regenlab_worker.kinds.run`) and the same storing, for tools and tests.
"""

from __future__ import annotations

from typing import Literal

from sqlalchemy.orm import Session, sessionmaker

from regenlab_schema.jobs import JobOutcome, JobSpec
from regenlab_worker import kinds as worker_kinds

from ..config import Settings
from ..db import session_scope
from ..models import Job
from ..trial_store import trial_store
from . import store
from .kinds import service_kind

Stored = Literal["succeeded", "failed", "queued", "cancelled", "discarded"]


class NotRunnable(Exception):
    """The job cannot be attempted (an unknown kind, a subject gone); `error` says why."""

    def __init__(self, code: str, detail: str) -> None:
        super().__init__(detail)
        self.error = {"code": code, "detail": detail}


def attempt_spec(factory: sessionmaker[Session], job: store.ClaimedJob, settings: Settings) -> JobSpec:
    """The spec of a claimed attempt, its parameters resolved from the job's row now."""
    kind = service_kind(job.kind)
    if kind is None:
        raise NotRunnable("unknown_job_kind", f"no job kind {job.kind!r}")
    with factory() as session:
        row = session.get(Job, job.id)
        if row is None:
            raise NotRunnable("missing_job", f"job {job.id} is gone")
        try:
            params = kind.worker_params(session, row, settings).model_dump(mode="json")
        except LookupError as error:
            raise NotRunnable("missing_subject", str(error)) from None
    return JobSpec(job_id=job.id, kind=job.kind, lease_owner=job.lease_owner, params=params)


def store_outcome(factory: sessionmaker[Session], job_id: str, lease_owner: str, outcome: JobOutcome) -> Stored:
    """Store how an attempt ended; "discarded" when it no longer owned the job."""
    if outcome.outcome == "cancelled":
        return "cancelled" if store.finish_cancelled(factory, job_id, lease_owner) else "discarded"
    if outcome.outcome == "failed":
        assert outcome.error is not None
        error = outcome.error.model_dump(mode="json", exclude={"retry"})
        state = store.fail(factory, job_id, lease_owner, error, retry=outcome.error.retry)
        return "discarded" if state is None else state.value  # type: ignore[return-value]
    if _store_result(factory, job_id, lease_owner, outcome.result or {}):
        return "succeeded"
    if store.is_cancel_requested(factory, job_id) and store.finish_cancelled(factory, job_id, lease_owner):
        return "cancelled"
    return "discarded"


def _store_result(factory: sessionmaker[Session], job_id: str, lease_owner: str, result: dict[str, object]) -> bool:
    """The kind's result and the job's success in one transaction, only while the attempt owns the job."""
    with session_scope(factory) as session:
        if not store.begin_finish(session, job_id, lease_owner):
            return False
        job = session.get(Job, job_id)
        kind = service_kind(job.kind) if job is not None else None
        assert job is not None and kind is not None
        store.mark_succeeded(session, job_id, kind.store_result(session, job, result))
    return True


def run_in_process(factory: sessionmaker[Session], job: store.ClaimedJob, settings: Settings) -> Stored:
    """Run a claimed attempt in this process and store its outcome (it stops at its next check
    once the job's cancellation is requested)."""
    try:
        spec = attempt_spec(factory, job, settings)
    except NotRunnable as refused:
        state = store.fail(factory, job.id, job.lease_owner, refused.error, retry=False)
        return "discarded" if state is None else state.value  # type: ignore[return-value]
    context = worker_kinds.LocalContext(trial_store(settings), is_cancelled=lambda: store.is_cancel_requested(
        factory, job.id))
    return store_outcome(factory, job.id, job.lease_owner, worker_kinds.run(spec, context))
