"""What the service does around each job kind (the workers compute it: `regenlab_worker.kinds`).

For every kind: the parameters its worker gets, resolved from the job's row when an attempt
is submitted (so an attempt sees the trial's device as it is then); what the job's subject
shows while the job moves between states; and how a result is stored, inside the transaction
that completes the job.  A new kind adds a parameter model to `regenlab_schema.jobs`, a
compute function to the worker and a `ServiceKind` here.
"""

from __future__ import annotations

from typing import Any, Protocol

from pydantic import BaseModel
from sqlalchemy import delete, insert, select, update
from sqlalchemy.orm import Session

from regenlab_schema.jobs import (
    ACTUATOR_OPTIMIZE,
    ANALYZE_TRIAL,
    GATED_ANALYSIS,
    IDENTIFY,
    SUGGEST,
    ActuatorOptimizeParams,
    AnalyzeTrialParams,
    GatedAnalysisParams,
    IdentifyTrialParams,
)
from regenlab_worker.storage import limits_params

from ..config import Settings
from ..models import Job, JobState, Stride, Trial, TrialStatus
from ..suggestions import PatientSuggestion
from ..trial_store import trial_ref

ANALYSIS_CANCELLED: dict[str, Any] = {"code": "cancelled", "detail": "the analysis was cancelled"}


class ServiceKind(Protocol):
    def worker_params(self, session: Session, job: Job, settings: Settings) -> BaseModel:
        """The parameters of the attempt about to be submitted."""

    def subject_changed(self, session: Session, job: Job, state: JobState, error: dict[str, Any] | None) -> None:
        """The job entered `state` (queued, running, failed or cancelled; success is `store_result`)."""

    def store_result(self, session: Session, job: Job, result: dict[str, Any]) -> dict[str, Any] | None:
        """Store a successful attempt's result; returns what the job row keeps as its `result`."""


_TRIAL_STATUS = {JobState.queued: TrialStatus.queued, JobState.running: TrialStatus.analyzing,
                 JobState.failed: TrialStatus.failed, JobState.cancelled: TrialStatus.failed}


class TrialAnalysis:
    """`analyze_trial`: the trial's status follows its job; the strides and summary are the result."""

    def worker_params(self, session: Session, job: Job, settings: Settings) -> BaseModel:
        return AnalyzeTrialParams(trial=trial_ref(session, _trial(session, job)),
                                  limits=limits_params(settings.read_limits))

    def subject_changed(self, session: Session, job: Job, state: JobState, error: dict[str, Any] | None) -> None:
        if job.trial_id is None:
            return
        trial_error = ANALYSIS_CANCELLED if state is JobState.cancelled else error
        values: dict[str, Any] = {"status": _TRIAL_STATUS[state]}
        if state in (JobState.failed, JobState.cancelled):
            values["error"] = trial_error
        session.execute(update(Trial).where(Trial.id == job.trial_id).values(**values))

    def store_result(self, session: Session, job: Job, result: dict[str, Any]) -> dict[str, Any] | None:
        assert job.trial_id is not None
        write_analysis(session, job.trial_id, result)
        return {"n_strides": len(result["strides"])}


class GatedTrialAnalysis(TrialAnalysis):
    """`gated_analysis` (tests only): an analysis whose attempts wait at `params.barrier_path`."""

    def worker_params(self, session: Session, job: Job, settings: Settings) -> BaseModel:
        analysis = super().worker_params(session, job, settings)
        return GatedAnalysisParams(analysis=analysis, barrier_path=str((job.params or {})["barrier_path"]))


class TrialIdentification:
    """`identify`: the job is the identification (its subject, the trial, is left as it is); the
    `IdentificationRecord` is its result, kept on the job's row (`GET /api/identifications/{id}`)."""

    def worker_params(self, session: Session, job: Job, settings: Settings) -> BaseModel:
        return IdentifyTrialParams(trial=trial_ref(session, _trial(session, job)),
                                   limits=limits_params(settings.read_limits), leg=bool((job.params or {})["leg"]))

    def subject_changed(self, session: Session, job: Job, state: JobState, error: dict[str, Any] | None) -> None:
        return None

    def store_result(self, session: Session, job: Job, result: dict[str, Any]) -> dict[str, Any] | None:
        return result


class ActuatorOptimization:
    """`actuator_optimize`: a BBO run of a crank-slider design with no subject but its clinic; the
    run's record is its result, kept on the job's row (`GET /api/actuator/optimizations/{id}`)."""

    def worker_params(self, session: Session, job: Job, settings: Settings) -> BaseModel:
        return ActuatorOptimizeParams.model_validate(job.params or {})

    def subject_changed(self, session: Session, job: Job, state: JobState, error: dict[str, Any] | None) -> None:
        return None

    def store_result(self, session: Session, job: Job, result: dict[str, Any]) -> dict[str, Any] | None:
        return result


SERVICE_KINDS: dict[str, ServiceKind] = {ANALYZE_TRIAL: TrialAnalysis(), GATED_ANALYSIS: GatedTrialAnalysis(),
                                         IDENTIFY: TrialIdentification(), SUGGEST: PatientSuggestion(),
                                         ACTUATOR_OPTIMIZE: ActuatorOptimization()}


def service_kind(kind: str) -> ServiceKind | None:
    return SERVICE_KINDS.get(kind)


def _trial(session: Session, job: Job) -> Trial:
    trial = session.execute(select(Trial).where(Trial.id == job.trial_id)).scalar_one_or_none()
    if trial is None:
        raise LookupError(f"job {job.id} has no trial")
    return trial


def write_analysis(session: Session, trial_id: str, result: dict[str, Any]) -> None:
    """Replace a trial's strides, summary and warnings by an analysis (`TrialAnalysisRecord` as JSON)."""
    rows = [{"trial_id": trial_id, "index": record["index"], "record": record} for record in result["strides"]]
    session.execute(delete(Stride).where(Stride.trial_id == trial_id))
    if rows:
        session.execute(insert(Stride), rows)
    session.execute(update(Trial).where(Trial.id == trial_id).values(
        status=TrialStatus.analyzed, n_strides=len(rows), summary=result["summary"],
        warnings=result["warnings"], error=None, results_version=Trial.results_version + 1,
    ))
