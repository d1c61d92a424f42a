"""Trials of the caller's clinic: the list and one trial's details (the upload is `uploads`,
its stride records `strides`, its signals `timeseries`)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from ... import crud
from ...models import Blob, Trial
from ...schemas import TrialDetailOut, TrialSummaryOut
from ..deps import CanRead, SessionDep, get_owned

router = APIRouter(prefix="/trials", tags=["trials"])


def _summary_fields(trial: Trial, job_id: str | None) -> dict[str, Any]:
    return {"id": trial.id, "filename": trial.filename, "status": trial.status.value, "uploaded_at": trial.uploaded_at,
            "patient_id": trial.patient_id, "device_id": trial.device_id, "n_strides": trial.n_strides,
            "job_id": job_id}


@router.get("", response_model=list[TrialSummaryOut])
def list_trials(user: CanRead, session: SessionDep) -> list[TrialSummaryOut]:
    trials = crud.list_trials(session, clinic_id=user.clinic_id)
    jobs = crud.latest_job_ids(session, [trial.id for trial in trials])
    return [TrialSummaryOut(**_summary_fields(trial, jobs.get(trial.id))) for trial in trials]


@router.get("/{trial_id}", response_model=TrialDetailOut)
def get_trial(trial_id: str, user: CanRead, session: SessionDep) -> TrialDetailOut:
    trial = get_owned(session, Trial, trial_id, user)
    blob = session.get(Blob, trial.blob_sha256)
    return TrialDetailOut(**_summary_fields(trial, crud.latest_job_ids(session, [trial.id]).get(trial.id)),
                          summary=trial.summary, warnings=trial.warnings, error=trial.error,
                          blob_sha256=trial.blob_sha256, size_bytes=blob.size_bytes if blob else 0)
