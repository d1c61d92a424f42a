"""Jobs of the caller's clinic: state and progress, cancellation, and a live event stream."""

from __future__ import annotations

import time
from collections.abc import AsyncIterator
from typing import Any

import anyio
import orjson
from fastapi import APIRouter
from fastapi.responses import StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from ...jobs import store
from ...models import Job
from ...problems import Problem, not_found
from ...schemas import JobOut
from ..deps import CanManageJobs, CanRead, ServicesDep, SessionDep, get_owned

router = APIRouter(prefix="/jobs", tags=["jobs"])

EVENT_POLL_INTERVAL_S = 0.25
KEEPALIVE_INTERVAL_S = 15.0
TERMINAL = {state.value for state in store.TERMINAL_STATES}
_open_streams = 0


def open_event_streams() -> int:
    """How many job event streams this process is serving now (they end when the client leaves)."""
    return _open_streams


@router.get("/{job_id}", response_model=JobOut)
def get_job(job_id: str, user: CanRead, session: SessionDep) -> Job:
    return get_owned(session, Job, job_id, user)


@router.delete("/{job_id}", response_model=JobOut, status_code=202,
               responses={409: {"description": "the job has already finished"}})
def cancel_job(job_id: str, user: CanManageJobs, session: SessionDep, services: ServicesDep) -> Job:
    """A queued job is cancelled at once; a running one stops at its next check (its trial ends
    failed with error code `cancelled`)."""
    job = get_owned(session, Job, job_id, user)
    outcome = store.request_cancel(services.session_factory, job.id)
    if outcome == "finished":
        session.refresh(job)
        raise Problem(409, "Job already finished", f"job {job_id!r} has already {job.state.value}; nothing to cancel",
                      code="job_finished", state=job.state.value)
    services.wake_jobs()
    session.refresh(job)
    return job


@router.get("/{job_id}/events", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {}},
                             "description": "`event: job` with the Job JSON on every change, until it ends"}})
async def job_events(job_id: str, user: CanRead, session: SessionDep, services: ServicesDep) -> StreamingResponse:
    """Server-sent events: the job now, then on every change; the stream ends after a terminal state."""
    get_owned(session, Job, job_id, user)
    clinic_id = user.clinic_id
    session.close()  # the stream may last minutes: hold no pooled connection meanwhile
    stream = _job_stream(services.session_factory, job_id, clinic_id)
    return StreamingResponse(stream, media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


def _job_json(factory: sessionmaker[Session], job_id: str, clinic_id: str) -> dict[str, Any] | None:
    with factory() as session:
        job = session.execute(select(Job).where(Job.id == job_id, Job.clinic_id == clinic_id)).scalar_one_or_none()
        return None if job is None else JobOut.model_validate(job).model_dump(mode="json")


async def _job_stream(factory: sessionmaker[Session], job_id: str, clinic_id: str) -> AsyncIterator[bytes]:
    global _open_streams
    _open_streams += 1
    try:
        async for chunk in _job_changes(factory, job_id, clinic_id):
            yield chunk
    finally:
        _open_streams -= 1


async def _job_changes(factory: sessionmaker[Session], job_id: str, clinic_id: str) -> AsyncIterator[bytes]:
    last: dict[str, Any] | None = None
    last_sent_s = time.monotonic()
    yield b"retry: 1000\n\n"
    # No request.is_disconnected() here: StreamingResponse already listens for the disconnect
    # and cancels this generator, and a second reader of `receive` races with it.
    while True:
        current = await anyio.to_thread.run_sync(_job_json, factory, job_id, clinic_id)
        if current is None:
            gone = not_found("job", job_id)
            yield b"event: gone\ndata: " + orjson.dumps({"detail": gone.detail}) + b"\n\n"
            return
        if current != last:
            yield b"event: job\ndata: " + orjson.dumps(current) + b"\n\n"
            last, last_sent_s = current, time.monotonic()
            if current["state"] in TERMINAL:
                return
        elif time.monotonic() - last_sent_s > KEEPALIVE_INTERVAL_S:
            yield b": keep-alive\n\n"
            last_sent_s = time.monotonic()
        await anyio.sleep(EVENT_POLL_INTERVAL_S)
