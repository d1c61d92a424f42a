"""Suggested control-law parameters of a patient (`regenlab_core.optimal.suggestion`, the
dissertation's Appendix II), as jobs on the worker pool.

A suggestion is a `suggest` job: its id is the job's, its progress (the phase and stride or speed
being solved, the shooting residual) and events are the job's (`/api/jobs/{id}/events`), and its
`SuggestionRecord`, with the id of the draft revision it made, is the job's stored result (see
`regenlab_api.suggestions`).  Making a draft revision is saving one, so starting a suggestion
needs the permission to save revisions.  Another clinic's patient or suggestion is answered as
an unknown one (404).
"""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy.orm import Session

from ... import suggestions
from ...auth_cache import AuthenticatedUser
from ...models import Job, JobState, Patient, Trial, TrialStatus
from ...problems import invalid_request, not_found
from ...schemas import SuggestionIn, SuggestionOut
from ..deps import CanRead, CanSaveRevisions, ServicesDep, SessionDep, get_owned

router = APIRouter(tags=["suggestions"])


def _out(job: Job) -> SuggestionOut:
    params = job.params or {}
    assert job.patient_id is not None  # a suggestion's job goes with its patient
    return SuggestionOut(
        id=job.id, patient_id=job.patient_id, trial_ids=params.get("trial_ids", []),
        speeds_m_s=params.get("speeds_m_s", []), parent_revision_id=params.get("parent_revision_id"),
        state=job.state, progress=job.progress, message=job.message, error=job.error, created_at=job.created_at,
        finished_at=job.finished_at, result=job.result if job.state is JobState.succeeded else None)


def _trials(session: Session, patient: Patient, trial_ids: list[str]) -> list[Trial]:
    """The named trials, each the patient's and analysed; 422 naming `trial_ids.<k>` otherwise."""
    found: list[Trial] = []
    for k, trial_id in enumerate(trial_ids):
        where = f"trial_ids.{k}"
        if trial_id in trial_ids[:k]:
            raise invalid_request(where, f"trial {trial_id!r} is named twice")
        trial = session.get(Trial, trial_id)
        if trial is None or trial.clinic_id != patient.clinic_id or trial.patient_id != patient.id:
            raise invalid_request(where, f"no trial {trial_id!r} of patient {patient.code!r}")
        if trial.status is not TrialStatus.analyzed:
            raise invalid_request(where, f"trial {trial.filename!r} is {trial.status.value}, not analysed: its "
                                         "strides are not known yet", code="trial_not_analyzed")
        if not trial.n_strides:
            raise invalid_request(where, f"trial {trial.filename!r} has no complete stride to solve",
                                  code="no_strides")
        found.append(trial)
    return found


@router.post("/patients/{patient_id}/suggestions", response_model=SuggestionOut, status_code=202,
             responses={404: {"description": "no such patient in the caller's clinic"},
                        422: {"description": "a trial that is not the patient's, not analysed or without a complete stride (`trial_ids.<k>`), "
                                             "a speed outside 0.6–1.6 m/s, or neither or both of trial_ids and "
                                             "speeds_m_s"}})
def start_suggestion(patient_id: str, body: SuggestionIn, user: CanSaveRevisions, session: SessionDep,
                     services: ServicesDep) -> SuggestionOut:
    """Queue a suggestion: the laws fitted to the optimal swing of the trials' recorded strides, or
    of the reference gait at the speeds; on success it makes a draft revision of the patient."""
    patient = get_owned(session, Patient, patient_id, user)
    if bool(body.trial_ids) == bool(body.speeds_m_s):
        raise invalid_request("speeds_m_s" if body.speeds_m_s else "trial_ids",
                              "give either trial_ids (the patient's analysed trials) or speeds_m_s (the reference "
                              "gait), not both and not neither")
    if len(set(body.speeds_m_s)) != len(body.speeds_m_s):
        raise invalid_request("speeds_m_s", "each speed once")
    trials = _trials(session, patient, body.trial_ids)
    job = suggestions.queue_suggestion(session, patient=patient, user=user, trials=trials, speeds_m_s=body.speeds_m_s,
                                       max_attempts=services.settings.regenlab_job_max_attempts)
    session.commit()
    services.wake_jobs()
    return _out(job)


@router.get("/patients/{patient_id}/suggestions", response_model=list[SuggestionOut])
def list_suggestions(patient_id: str, user: CanRead, session: SessionDep) -> list[SuggestionOut]:
    """The patient's suggestions, newest first."""
    patient = get_owned(session, Patient, patient_id, user)
    return [_out(job) for job in suggestions.patient_suggestions(session, patient_id=patient.id,
                                                                 clinic_id=user.clinic_id)]


@router.get("/suggestions/{suggestion_id}", response_model=SuggestionOut)
def get_suggestion(suggestion_id: str, user: CanRead, session: SessionDep) -> SuggestionOut:
    job = suggestions.owned_suggestion(session, suggestion_id=suggestion_id, clinic_id=user.clinic_id)
    if job is None:
        raise not_found("suggestion", suggestion_id)
    return _out(job)
