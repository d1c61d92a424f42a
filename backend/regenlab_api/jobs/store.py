"""SQL on job rows: claims, leases, heartbeats, completion, cancellation.

Every state change is one guarded `UPDATE ... WHERE` whose row count says whether it
happened, so two dispatchers (or a dispatcher and a worker whose lease was lost) can race
on the same row and exactly one of them wins.  A claim gives the job a fresh
`lease_owner` token; every later write of that attempt must present it.
"""

from __future__ import annotations

import datetime as dt
import uuid
from dataclasses import dataclass
from typing import Any, Literal

from sqlalchemy import and_, or_, select, update
from sqlalchemy.orm import Session, sessionmaker

from ..db import session_scope
from ..models import Job, JobState, utc_now
from .kinds import service_kind

TERMINAL_STATES = frozenset({JobState.succeeded, JobState.failed, JobState.cancelled})
CANCELLED_ERROR: dict[str, Any] = {"code": "cancelled", "detail": "the job was cancelled"}


@dataclass(frozen=True)
class ClaimedJob:
    """What a dispatcher needs to run one attempt of a job."""

    id: str
    kind: str
    lease_owner: str
    attempt: int


def new_lease_owner(dispatcher_id: str) -> str:
    """A token unique to one claim: `<dispatcher id>/<random>`."""
    return f"{dispatcher_id}/{uuid.uuid4().hex[:12]}"


def _lease_until(lease_s: float, now: dt.datetime) -> dt.datetime:
    return now + dt.timedelta(seconds=lease_s)


def _claimable(now: dt.datetime) -> Any:
    expired = and_(Job.state == JobState.running, Job.lease_expires_at < now)
    return and_(Job.attempts < Job.max_attempts, Job.cancel_requested.is_(False),
                or_(Job.state == JobState.queued, expired))


def _owned(job_id: str, lease_owner: str) -> Any:
    return and_(Job.id == job_id, Job.lease_owner == lease_owner, Job.state == JobState.running)


def _subject_changed(session: Session, job_id: str, state: JobState, error: dict[str, Any] | None = None) -> None:
    """Let the job's kind show the new state on the job's subject (e.g. its trial), in this transaction."""
    job = session.get(Job, job_id)
    kind = service_kind(job.kind) if job is not None else None
    if job is not None and kind is not None:
        kind.subject_changed(session, job, state, error)


def claim_next(factory: sessionmaker[Session], dispatcher_id: str, lease_s: float,
               *, limit: int = 1) -> list[ClaimedJob]:
    """Claim up to `limit` jobs (oldest first): queued ones, or running ones whose lease expired."""
    expire_exhausted(factory)
    now = utc_now()
    with factory() as session:
        candidates = session.execute(
            select(Job.id).where(_claimable(now)).order_by(Job.created_at).limit(max(limit * 4, 8))
        ).scalars().all()
    claimed: list[ClaimedJob] = []
    for job_id in candidates:
        if len(claimed) >= limit:
            break
        job = claim(factory, job_id, dispatcher_id, lease_s)
        if job is not None:
            claimed.append(job)
    return claimed


def claim(factory: sessionmaker[Session], job_id: str, dispatcher_id: str, lease_s: float) -> ClaimedJob | None:
    """Atomically take one job; None when another dispatcher got it first (or it is not claimable)."""
    now = utc_now()
    owner = new_lease_owner(dispatcher_id)
    with session_scope(factory) as session:
        result = session.execute(
            update(Job).where(Job.id == job_id, _claimable(now)).values(
                state=JobState.running, attempts=Job.attempts + 1, lease_owner=owner,
                lease_expires_at=_lease_until(lease_s, now), started_at=now, progress=0.0, message="claimed",
            ).execution_options(synchronize_session=False)
        )
        if result.rowcount != 1:
            return None
        kind, attempts = session.execute(select(Job.kind, Job.attempts).where(Job.id == job_id)).one()
        _subject_changed(session, job_id, JobState.running)
    return ClaimedJob(id=job_id, kind=kind, lease_owner=owner, attempt=attempts)


def expire_exhausted(factory: sessionmaker[Session]) -> int:
    """Running jobs whose lease expired with no attempt left fail; cancel-requested ones end cancelled."""
    now = utc_now()
    expired = and_(Job.state == JobState.running, Job.lease_expires_at < now)
    with factory() as session:
        rows = session.execute(
            select(Job.id, Job.lease_owner, Job.cancel_requested).where(
                expired, or_(Job.attempts >= Job.max_attempts, Job.cancel_requested.is_(True))
            )
        ).all()
    for job_id, owner, cancel in rows:
        if cancel:
            finish_cancelled(factory, job_id, owner)
        else:
            fail(factory, job_id, owner, {"code": "lease_expired", "detail": "the worker stopped reporting"},
                 retry=False)
    return len(rows)


def heartbeat(factory: sessionmaker[Session], job_id: str, lease_owner: str, lease_s: float,
              *, progress: float | None = None, message: str | None = None) -> bool:
    """Renew the lease (and report progress); False when this attempt no longer owns the job."""
    now = utc_now()
    values: dict[str, Any] = {"lease_expires_at": _lease_until(lease_s, now)}
    if progress is not None:
        values["progress"] = float(min(max(progress, 0.0), 100.0))
    if message is not None:
        values["message"] = message
    with session_scope(factory) as session:
        result = session.execute(update(Job).where(_owned(job_id, lease_owner)).values(**values))
        return result.rowcount == 1


def begin_finish(session: Session, job_id: str, lease_owner: str) -> bool:
    """First write of the result transaction: True only for the attempt that owns the job.

    Because it writes the job row before anything else, the transaction holds that row's lock
    (PostgreSQL) or the database write lock (SQLite) until commit, so no claim can slip in
    between this check and the results."""
    result = session.execute(
        update(Job).where(_owned(job_id, lease_owner), Job.cancel_requested.is_(False))
        .values(message="storing results")
    )
    return result.rowcount == 1


def mark_succeeded(session: Session, job_id: str, result: dict[str, Any] | None = None) -> None:
    session.execute(update(Job).where(Job.id == job_id).values(
        state=JobState.succeeded, progress=100.0, message="done", finished_at=utc_now(),
        lease_owner=None, lease_expires_at=None, error=None, result=result,
    ))


def fail(factory: sessionmaker[Session], job_id: str, lease_owner: str | None, error: dict[str, Any],
         *, retry: bool) -> JobState | None:
    """End this attempt with an error: back to queued if `retry` and attempts remain, else failed.

    Returns the new state, or None when the attempt no longer owned the job."""
    with session_scope(factory) as session:
        guard = _owned(job_id, lease_owner) if lease_owner is not None else and_(
            Job.id == job_id, Job.state == JobState.running)
        row = session.execute(select(Job.attempts, Job.max_attempts, Job.cancel_requested)
                              .where(guard)).one_or_none()
        if row is None:
            return None
        attempts, max_attempts, cancel = row
        if cancel:
            state, trial_error = JobState.cancelled, CANCELLED_ERROR
        elif retry and attempts < max_attempts:
            state, trial_error = JobState.queued, None
        else:
            state, trial_error = JobState.failed, error
        values: dict[str, Any] = {"state": state, "lease_owner": None, "lease_expires_at": None,
                                  "message": error.get("detail", "")[:500]}
        if state is not JobState.queued:
            values.update(finished_at=utc_now(), error=trial_error)
        if session.execute(update(Job).where(guard).values(**values)).rowcount != 1:
            return None
        _subject_changed(session, job_id, state, None if state is JobState.queued else trial_error)
        return state


def requeue(factory: sessionmaker[Session], job_id: str, lease_owner: str, reason: str) -> JobState | None:
    """The attempt's worker died or its future was lost: queue the job for another attempt."""
    return fail(factory, job_id, lease_owner, {"code": "worker_lost", "detail": reason}, retry=True)


def finish_cancelled(factory: sessionmaker[Session], job_id: str, lease_owner: str | None) -> bool:
    """A running attempt stopped for its cancellation: the job ends cancelled (and its subject shows it)."""
    guard = _owned(job_id, lease_owner) if lease_owner is not None else and_(
        Job.id == job_id, Job.state == JobState.running)
    with session_scope(factory) as session:
        result = session.execute(update(Job).where(guard).values(
            state=JobState.cancelled, finished_at=utc_now(), lease_owner=None, lease_expires_at=None,
            message="cancelled", error=CANCELLED_ERROR,
        ))
        if result.rowcount != 1:
            return False
        _subject_changed(session, job_id, JobState.cancelled, CANCELLED_ERROR)
        return True


CancelOutcome = Literal["cancelled", "requested", "finished", "missing"]


def request_cancel(factory: sessionmaker[Session], job_id: str) -> CancelOutcome:
    """Cancel a job: a queued one at once ("cancelled"), a running one at its attempt's next
    check ("requested"); "finished" when it had already ended, "missing" when there is none."""
    now = utc_now()
    with session_scope(factory) as session:
        queued = session.execute(update(Job).where(Job.id == job_id, Job.state == JobState.queued).values(
            state=JobState.cancelled, finished_at=now, message="cancelled", error=CANCELLED_ERROR))
        if queued.rowcount == 1:
            _subject_changed(session, job_id, JobState.cancelled, CANCELLED_ERROR)
            return "cancelled"
        running = session.execute(update(Job).where(Job.id == job_id, Job.state == JobState.running).values(
            cancel_requested=True, message="cancelling"))
        if running.rowcount == 1:
            return "requested"
        state = session.execute(select(Job.state).where(Job.id == job_id)).scalar_one_or_none()
        return "missing" if state is None else "finished"


def is_cancel_requested(factory: sessionmaker[Session], job_id: str) -> bool:
    with factory() as session:
        return bool(session.execute(select(Job.cancel_requested).where(Job.id == job_id)).scalar_one_or_none())


def cancel_requested_among(factory: sessionmaker[Session], job_ids: list[str]) -> set[str]:
    """Which of these jobs have a cancellation requested (one query)."""
    if not job_ids:
        return set()
    with factory() as session:
        return set(session.execute(select(Job.id).where(Job.id.in_(job_ids), Job.cancel_requested.is_(True)))
                   .scalars())


def release_owned(factory: sessionmaker[Session], dispatcher_id: str) -> int:
    """On a clean shutdown, hand this dispatcher's running jobs back to the queue.

    The interrupted attempt is not counted: a restart of the API should not use up retries."""
    mine = and_(Job.state == JobState.running, Job.lease_owner.startswith(f"{dispatcher_id}/", autoescape=True))
    with factory() as session:
        rows = session.execute(select(Job.id, Job.lease_owner, Job.cancel_requested).where(mine)).all()
    released = 0
    for job_id, owner, cancel in rows:
        if cancel:
            finish_cancelled(factory, job_id, owner)
            continue
        with session_scope(factory) as session:
            result = session.execute(update(Job).where(_owned(job_id, owner)).values(
                state=JobState.queued, lease_owner=None, lease_expires_at=None,
                attempts=Job.attempts - 1, message="requeued: the server restarted"))
            if result.rowcount == 1:
                released += 1
                _subject_changed(session, job_id, JobState.queued)
    return released
