"""Identification of a trial's drive from its swings (`regenlab_core.identify`, `regenlab identify`),
as a job on the worker pool, and adopting its result as a device profile.

An identification is an `identify` job: its id is the job's, its progress and events are the
job's (`/api/jobs/{id}`, `/api/jobs/{id}/events`), and its `IdentificationRecord` is the job's
stored result, so it needs no table of its own and is read later like any job's.  A log the core
cannot identify from (no swing phase, a missing channel, a leg the data do not determine) fails
the job with the core's error, naming what is missing, in `error`.  Devices have no revisions,
so adopting makes a new device with the identified profile and its provenance.  Another
clinic's trial or identification is answered as an unknown one (404).
"""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ... import crud
from ...auth_cache import AuthenticatedUser
from ...models import Device, Job, JobState, Trial
from ...problems import Problem, not_found
from ...schemas import DeviceOut, IdentificationIn, IdentificationOut
from ..deps import CanCompute, CanManageDevices, CanRead, ServicesDep, SessionDep, get_owned

router = APIRouter(tags=["identifications"])


def _identification(session: Session, identification_id: str, user: AuthenticatedUser) -> Job:
    found = crud.owned_identification(session, identification_id=identification_id, clinic_id=user.clinic_id)
    if found is None:
        raise not_found("identification", identification_id)
    return found


def _out(session: Session, job: Job) -> IdentificationOut:
    adopted = crud.adopted_device(session, identification_id=job.id)
    assert job.trial_id is not None  # an identification's job goes with its trial
    return IdentificationOut(
        id=job.id, trial_id=job.trial_id, leg=bool((job.params or {}).get("leg")), state=job.state,
        progress=job.progress, message=job.message, error=job.error, created_at=job.created_at,
        finished_at=job.finished_at, result=job.result if job.state is JobState.succeeded else None,
        adopted_device_id=adopted.id if adopted is not None else None)


@router.post("/trials/{trial_id}/identifications", response_model=IdentificationOut, status_code=202)
def start_identification(trial_id: str, user: CanCompute, session: SessionDep, services: ServicesDep,
                         body: IdentificationIn | None = None) -> IdentificationOut:
    """Queue the identification of the trial's drive friction (and with `leg` its leg) from its
    swings, with the device profile the trial's analysis applies."""
    trial = get_owned(session, Trial, trial_id, user)
    job = crud.queue_identification(session, trial=trial, leg=(body or IdentificationIn()).leg,
                                    max_attempts=services.settings.regenlab_job_max_attempts)
    session.commit()
    services.wake_jobs()
    return _out(session, job)


@router.get("/identifications/{identification_id}", response_model=IdentificationOut)
def get_identification(identification_id: str, user: CanRead, session: SessionDep) -> IdentificationOut:
    return _out(session, _identification(session, identification_id, user))


@router.post("/identifications/{identification_id}/adopt", response_model=DeviceOut, status_code=201,
             responses={409: {"description": "not succeeded, or already adopted"}})
def adopt_identification(identification_id: str, user: CanManageDevices, session: SessionDep) -> Device:
    """A new device with the identified profile, named after the trial's device and the trial,
    with its provenance (devices have no revisions; the trial's device is left as it was)."""
    job = _identification(session, identification_id, user)
    if job.state is not JobState.succeeded:
        raise Problem(409, "Conflict", f"identification {identification_id!r} is {job.state.value}; only a succeeded "
                      "identification can be adopted", code="identification_not_succeeded", state=job.state.value)
    already = crud.adopted_device(session, identification_id=job.id)
    if already is not None:
        raise _already_adopted(identification_id, already.id)
    trial = get_owned(session, Trial, job.trial_id or "", user)
    try:
        device = crud.adopt_identification(session, identification=job, trial=trial, user_id=user.id)
        session.commit()
    except IntegrityError:  # adopted concurrently
        session.rollback()
        winner = crud.adopted_device(session, identification_id=job.id)
        raise _already_adopted(identification_id, winner.id if winner else "") from None
    return device


def _already_adopted(identification_id: str, device_id: str) -> Problem:
    return Problem(409, "Conflict", f"identification {identification_id!r} was already adopted as device "
                   f"{device_id!r}", code="already_adopted", device_id=device_id)
