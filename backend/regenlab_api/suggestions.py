"""Parameter suggestions of a patient: a `suggest` job (its id is the suggestion's), the
parameters it resolves for its worker, and on success the draft revision it makes.

What the suggestion is set beside is fixed when it is asked for: the patient's newest revision
(its parameters, its device) or, without one, the defaults of Table 5.3; the stored job names
that revision as the draft's parent.  The trials' logs are read with the profile each trial's
analysis applies; the reference gait with the newest revision's device, else the default
(calibrated) profile.  On success the suggested set (fitted within the clinical ranges: the
record's `constrained` names what the unconstrained fit put outside) becomes a draft revision of the patient, audited as
made by whoever asked, in the transaction that completes the job.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import Session

from regenlab_schema import ControllerParams, DeviceProfile
from regenlab_schema.jobs import SUGGEST, SuggestParams
from regenlab_worker.storage import limits_params

from . import audit, revisions
from .auth_cache import AuthenticatedUser
from .config import Settings
from .models import Device, Job, JobState, ParameterSet, Patient, Role, Trial, User
from .trial_store import device_profile, trial_ref

_REVISION = "parameter_set"


def queue_suggestion(session: Session, *, patient: Patient, user: AuthenticatedUser, trials: list[Trial],
                     speeds_m_s: list[float], max_attempts: int) -> Job:
    """A queued `suggest` job for the patient, beside its newest revision (or the defaults)."""
    newest = next(iter(revisions.list_revisions(session, patient_id=patient.id, clinic_id=patient.clinic_id)), None)
    current = revisions.parameters_of(newest) if newest is not None else ControllerParams()
    params = {"trial_ids": [trial.id for trial in trials], "speeds_m_s": speeds_m_s, "requested_by": user.id,
              "parent_revision_id": newest.id if newest is not None else None,
              "device_id": newest.device_id if newest is not None else None, "current": current.model_dump()}
    job = Job(clinic_id=patient.clinic_id, kind=SUGGEST, patient_id=patient.id, params=params, state=JobState.queued,
              max_attempts=max_attempts, message="queued")
    session.add(job)
    session.flush()
    return job


def owned_suggestion(session: Session, *, suggestion_id: str, clinic_id: str) -> Job | None:
    return session.scalar(select(Job).where(Job.id == suggestion_id, Job.clinic_id == clinic_id, Job.kind == SUGGEST))


def patient_suggestions(session: Session, *, patient_id: str, clinic_id: str) -> list[Job]:
    """Newest first."""
    return list(session.scalars(select(Job).where(Job.patient_id == patient_id, Job.clinic_id == clinic_id,
                                                  Job.kind == SUGGEST)
                                .order_by(Job.created_at.desc(), Job.id.desc())))


class PatientSuggestion:
    """`suggest` (a `ServiceKind`): the patient is its subject and is left as it is; the record is
    the job's result, with the id of the draft revision it made."""

    def worker_params(self, session: Session, job: Job, settings: Settings) -> BaseModel:
        stored = job.params or {}
        trials = []
        for trial_id in stored["trial_ids"]:
            trial = session.get(Trial, trial_id)
            if trial is None or trial.clinic_id != job.clinic_id:
                raise LookupError(f"suggestion {job.id}: trial {trial_id} is gone")
            trials.append(trial_ref(session, trial))
        device = session.get(Device, stored["device_id"]) if stored.get("device_id") else None
        return SuggestParams(trials=trials, limits=limits_params(settings.read_limits), speeds_m_s=stored["speeds_m_s"],
                             device=device_profile(device) or DeviceProfile(),
                             current=ControllerParams.model_validate(stored["current"]))

    def subject_changed(self, session: Session, job: Job, state: JobState, error: dict[str, Any] | None) -> None:
        return None

    def store_result(self, session: Session, job: Job, result: dict[str, Any]) -> dict[str, Any] | None:
        stored = job.params or {}
        author = session.get(User, stored.get("requested_by") or "")
        if author is None or job.patient_id is None:
            return {**result, "revision_id": None}
        user = AuthenticatedUser(id=author.id, clinic_id=job.clinic_id, email=author.email, role=Role(author.role))
        suggested = ControllerParams.model_validate(result["parameters"]["suggested"])
        parent = session.get(ParameterSet, stored.get("parent_revision_id") or "")
        row = revisions.create_revision(
            session, user=user, patient_id=job.patient_id, label=f"Suggested ({_source(stored)})",
            comment=_comment(job, result), params=suggested, device_id=stored.get("device_id"),
            parent_id=parent.id if parent is not None else None)
        audit.record(session, user=user, action="parameter_set.suggest", object_type=_REVISION, object_id=row.id,
                     before=None, after=revisions.revision_json(session, row))
        return {**result, "revision_id": row.id}


def _source(stored: dict[str, Any]) -> str:
    trials = len(stored["trial_ids"])
    if trials:
        return f"{trials} trial{'s' if trials > 1 else ''}"
    return "reference gait at " + ", ".join(f"{speed:g}" for speed in stored["speeds_m_s"]) + " m/s"


def _comment(job: Job, result: dict[str, Any]) -> str:
    lines = [f"Fitted to the optimal swing (Appendix II) by suggestion {job.id}: {result['cases_solved']} cases "
             f"solved, {len(result['cases_failed'])} left out."]
    if result["constrained"]:
        lines.append("Fitted within the clinical ranges; outside them the unconstrained fit gave: " + "; ".join(
            f"{item['name']} {item['fitted']:.4g} (suggested {item['suggested']:.4g})"
            for item in result["constrained"]))
    return "\n".join(lines)
