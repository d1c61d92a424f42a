"""Parameter revisions: validation of a saved set, numbering per patient, the diff, the device
export, the clinic policy and the automatic checks an approval needs.  Routes call these; none
of them commits (the route owns the transaction, and its audit event is part of it).

The approval's prediction runs on the patient's most recent analysed trial (by upload time):
the strides that show how the patient walks now, at the cost of one trial's prediction (well
under a second for tens of strides).  Each stride keeps the controller it was recorded with
(`predict_trial` without a configuration), on the revision's device if it names one, else the
trial's, so the passive-drive limit is the one of the knee the revision goes to.
"""

from __future__ import annotations

import datetime as dt
import math
from typing import Any

from pydantic import ValidationError
from sqlalchemy import func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from regenlab_core.predict import predict_trial
from regenlab_schema import ControllerParams
from regenlab_schema.control import outside_clinical_range
from regenlab_schema.parameter_export import DeviceParameterExport, parameters_sha256
from regenlab_schema.jobs import TrialRef
from regenlab_schema.policy import ClinicPolicy

from .auth_cache import AuthenticatedUser
from .config import Settings
from .models import ClinicPolicyRow, Device, ParameterSet, RevisionStatus, Trial, TrialStatus, User
from .problems import Problem
from .trial_store import device_profile, trial_ref, trial_store


def _invalid(errors: list[tuple[str, str]]) -> Problem:
    """A 422 in the shape of a request validation error, one entry per field."""
    detail = "; ".join(f"{field}: {message}" for field, message in errors)
    return Problem(422, "Invalid request", detail, code="invalid_request", field=errors[0][0],
                   errors=[{"field": field, "message": message} for field, message in errors])


def clinical_errors(params: ControllerParams, where: str = "parameters") -> list[tuple[str, str]]:
    return [(f"{where}.{name}", f"{value!r} is outside the clinical range {allowed}")
            for name, value, allowed in outside_clinical_range(params)]


def validated_parameters(raw: dict[str, Any]) -> ControllerParams:
    """The complete set from a partial one; 422 naming each unknown name, each value outside its
    physical bounds, then each value outside its clinical range (`parameters.<name>`)."""
    try:
        params = ControllerParams.model_validate(raw)
    except ValidationError as exc:
        raise _invalid([(".".join(["parameters", *(str(part) for part in error["loc"])]),
                         "unknown parameter (GET /api/parameter-schema lists them)"
                         if error["type"] == "extra_forbidden" else error["msg"])
                        for error in exc.errors()]) from None
    errors = clinical_errors(params)
    if errors:
        raise _invalid(errors)
    return params


def require_clinical(params: ControllerParams) -> None:
    errors = clinical_errors(params)
    if errors:
        raise _invalid(errors)


def next_revision_number(session: Session, *, patient_id: str) -> int:
    latest = session.scalar(select(func.max(ParameterSet.revision)).where(ParameterSet.patient_id == patient_id))
    return (latest or 0) + 1


def list_revisions(session: Session, *, patient_id: str, clinic_id: str) -> list[ParameterSet]:
    return list(session.scalars(select(ParameterSet).where(ParameterSet.patient_id == patient_id,
                                                           ParameterSet.clinic_id == clinic_id)
                                .order_by(ParameterSet.revision.desc())))


def create_revision(session: Session, *, user: AuthenticatedUser, patient_id: str, label: str, comment: str,
                    params: ControllerParams, device_id: str | None, parent_id: str | None,
                    imported_from: str | None = None) -> ParameterSet:
    row = ParameterSet(clinic_id=user.clinic_id, patient_id=patient_id, device_id=device_id, parent_id=parent_id,
                       label=label, comment=comment, params=params.model_dump(mode="json"),
                       revision=next_revision_number(session, patient_id=patient_id), imported_from=imported_from,
                       status=RevisionStatus.draft.value, created_by=user.id)
    session.add(row)
    try:
        session.flush()
    except IntegrityError:  # (patient_id, revision) is unique: another save took this number
        session.rollback()
        raise Problem(409, "Conflict", "another revision of this patient was saved at the same moment; save again",
                      code="revision_taken") from None
    return row


def mark_approved(session: Session, *, row: ParameterSet, approver: AuthenticatedUser,
                  checks: list[dict[str, Any]]) -> dt.datetime:
    """Draft → approved, only if it is still a draft (two approvals at once: one wins, the other is 409)."""
    approved_at = dt.datetime.now(dt.UTC)
    moved = session.execute(update(ParameterSet).where(ParameterSet.id == row.id,
                                                       ParameterSet.status == RevisionStatus.draft.value)
                            .values(status=RevisionStatus.approved.value, approved_by=approver.id,
                                    approved_at=approved_at, approval_checks=checks)
                            .execution_options(synchronize_session=False))
    if moved.rowcount != 1:  # type: ignore[attr-defined]
        session.rollback()
        raise already_approved(row)
    session.refresh(row)
    return approved_at


def already_approved(row: ParameterSet) -> Problem:
    return Problem(409, "Conflict", f"revision {row.revision} is already approved", code="already_approved")


def parameters_of(row: ParameterSet) -> ControllerParams:
    return ControllerParams.model_validate(row.params)


def authors(session: Session, user_ids: set[str | None]) -> dict[str, dict[str, str]]:
    ids = {user_id for user_id in user_ids if user_id is not None}
    if not ids:
        return {}
    return {user_id: {"id": user_id, "email": email}
            for user_id, email in session.execute(select(User.id, User.email).where(User.id.in_(ids))).all()}


def revision_out(row: ParameterSet, people: dict[str, dict[str, str]]) -> dict[str, Any]:
    return {"id": row.id, "patient_id": row.patient_id, "revision": row.revision, "label": row.label,
            "comment": row.comment, "parameters": row.params, "device_id": row.device_id, "parent_id": row.parent_id,
            "imported_from": row.imported_from, "author": people.get(row.created_by or ""),
            "created_at": row.created_at, "status": row.status, "approved_by": people.get(row.approved_by or ""),
            "approved_at": row.approved_at, "approval_checks": row.approval_checks}


def revision_json(session: Session, row: ParameterSet) -> dict[str, Any]:
    """The revision as the API answers it, JSON-ready (for the audit trail's `after`)."""
    from .revision_schemas import ParameterSetOut

    out = revision_out(row, authors(session, {row.created_by, row.approved_by}))
    return ParameterSetOut.model_validate(out).model_dump(mode="json")


def diff(before: ControllerParams, after: ControllerParams) -> dict[str, dict[str, float]]:
    """Exactly the fields whose values differ: name → {"from", "to"}."""
    return {name: {"from": getattr(before, name), "to": getattr(after, name)}
            for name in ControllerParams.model_fields if getattr(before, name) != getattr(after, name)}


def device_export(row: ParameterSet) -> DeviceParameterExport:
    params = parameters_of(row)
    return DeviceParameterExport(revision_id=row.id, revision=row.revision, label=row.label, parameters=params,
                                 checksum_sha256=parameters_sha256(params))


def check_export_checksum(document: DeviceParameterExport) -> None:
    expected = parameters_sha256(document.parameters)
    if document.checksum_sha256 != expected:
        message = (f"{document.checksum_sha256} is not the SHA-256 of the canonical parameters ({expected}): the "
                   "file was changed after its export")
        raise _invalid([("checksum_sha256", message)])


# --- the clinic's policy ----------------------------------------------------------------


def policy_of(session: Session, *, clinic_id: str) -> tuple[ClinicPolicy, ClinicPolicyRow | None]:
    row = session.get(ClinicPolicyRow, clinic_id)
    return (ClinicPolicy.model_validate(row.policy) if row is not None else ClinicPolicy()), row


def set_policy(session: Session, *, user: AuthenticatedUser, policy: ClinicPolicy) -> ClinicPolicyRow:
    row = session.get(ClinicPolicyRow, user.clinic_id)
    if row is None:
        row = ClinicPolicyRow(clinic_id=user.clinic_id, policy={})
        session.add(row)
    row.policy, row.updated_by, row.updated_at = policy.model_dump(mode="json"), user.id, dt.datetime.now(dt.UTC)
    session.flush()
    return row


# --- approval ---------------------------------------------------------------------------


def _check(name: str, failed: list[int], n_strides: int, what: str, trial: Trial) -> dict[str, Any]:
    where = f"of trial {trial.filename!r} ({trial.id})"
    if not failed:
        return {"check": name, "status": "passed", "strides": [],
                "detail": f"{what} on all {n_strides} strides {where}"}
    listed = ", ".join(str(k) for k in failed)
    return {"check": name, "status": "failed", "strides": failed,
            "detail": f"not {what} on {len(failed)} of {n_strides} strides {where} (strides {listed})"}


def _prediction_checks(prediction: dict[str, Any], policy: ClinicPolicy, trial: Trial) -> list[dict[str, Any]]:
    strides, limits = prediction["strides"], policy.prediction_limits
    n = len(strides)
    low_deg, high_deg = math.degrees(limits.peak_flexion_min_rad), math.degrees(limits.peak_flexion_max_rad)
    speed_deg_s = math.degrees(limits.terminal_velocity_max_rad_s)
    return [
        _check("passive_drive_limit", [s["index"] for s in strides if s["saturated_samples"]], n,
               "commanded damping within the passive drive's limit (k·n)²/R", trial),
        _check("peak_flexion", [s["index"] for s in strides
                                if not limits.peak_flexion_min_rad <= s["peak_flexion_rad"] <= limits.peak_flexion_max_rad],
               n, f"predicted peak flexion inside {low_deg:g}–{high_deg:g}°", trial),
        _check("terminal_velocity", [s["index"] for s in strides
                                     if abs(s["terminal_velocity_rad_s"]) > limits.terminal_velocity_max_rad_s],
               n, f"predicted terminal extension speed within {speed_deg_s:g} °/s", trial),
        _check("swing_duration", [s["index"] for s in strides
                                  if not policy.swing_duration_min_s <= s["swing_duration_s"] <= policy.swing_duration_max_s],
               n, f"predicted swing duration inside {policy.swing_duration_min_s:g}–{policy.swing_duration_max_s:g} s",
               trial),
    ]


def latest_analysed_trial(session: Session, *, patient_id: str, clinic_id: str) -> Trial | None:
    return session.scalar(select(Trial).where(Trial.patient_id == patient_id, Trial.clinic_id == clinic_id,
                                              Trial.status == TrialStatus.analyzed)
                          .order_by(Trial.uploaded_at.desc(), Trial.id.desc()).limit(1))


def approval_checks(session: Session, settings: Settings, *, row: ParameterSet, approver: AuthenticatedUser,
                    policy: ClinicPolicy) -> list[dict[str, Any]]:
    """Every automatic check of an approval, passed or failed (see the module docstring)."""
    params = parameters_of(row)
    errors = clinical_errors(params)
    checks = [{"check": "clinical_ranges", "status": "failed" if errors else "passed", "strides": [],
               "detail": "; ".join(f"{field}: {message}" for field, message in errors)
               or "every value inside its clinical range"}]
    trial = latest_analysed_trial(session, patient_id=row.patient_id or "", clinic_id=row.clinic_id)
    if trial is None:
        checks += [{"check": name, "status": "not_applicable", "strides": [],
                    "detail": "the patient has no analysed trial to predict on"}
                   for name in ("passive_drive_limit", "peak_flexion", "terminal_velocity", "swing_duration")]
    else:
        ref = trial_ref(session, trial)
        device = session.get(Device, row.device_id) if row.device_id is not None else None
        if device is not None:
            ref = TrialRef(blob_sha256=ref.blob_sha256, filename=ref.filename, device=device_profile(device))
        samples = trial_store(settings).samples(ref, settings.read_limits)
        prediction = predict_trial(samples, params, limits=policy.prediction_limits)
        checks += _prediction_checks(prediction, policy, trial)
    if policy.two_person_approval:
        same = row.created_by == approver.id
        checks.append({"check": "two_person_approval", "status": "failed" if same else "passed", "strides": [],
                       "detail": f"the clinic's policy asks for two people: {approver.email} saved this revision and "
                                 "may not also approve it" if same else "approved by someone other than its author"})
    return checks
