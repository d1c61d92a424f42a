"""Controller parameter sets: the schema the tuning form is drawn from, a patient's revisions,
their diff, approval and device export, the clinic's approval policy and the audit trail.

`GET /api/parameter-schema` is `ControllerParams`'s JSON Schema: for every field its unit
(`x-unit`), default, physical bounds (`minimum`/`maximum`), clinical range
(`x-clinical-range`), label, symbol and one-line meaning (`description`).

A revision is immutable: no route changes its parameters (there is no PUT or PATCH); a change
is a new revision, numbered 1, 2, ... per patient, pointing at the one it changes (`parent_id`).
Its status moves once, from draft to approved, when the automatic checks pass
(`revisions.approval_checks`).  Every create, import, approval, export and policy change
writes an audit event in its own transaction.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query
from sqlalchemy.orm import Session

from regenlab_schema import ControllerParams
from regenlab_schema.parameter_export import DeviceParameterExport
from regenlab_schema.policy import ClinicPolicy

from ... import audit, revisions
from ...display_text import clean_display_text
from ...auth_cache import AuthenticatedUser
from ...models import Device, ParameterSet, Patient, RevisionStatus
from ...problems import Problem, invalid_request, not_found
from ...revision_schemas import (AuditPageOut, ClinicPolicyOut, DiffOut, ParameterSetIn, ParameterSetOut)
from ..deps import (CanApprove, CanManagePolicy, CanRead, CanSaveRevisions, ServicesDep, SessionDep, SignedIn,
                    get_owned)

router = APIRouter(tags=["parameter-sets"])

_REVISION = "parameter_set"


@router.get("/parameter-schema", responses={200: {"description": "ControllerParams as a JSON Schema with units, "
                                                                 "defaults, physical bounds and clinical ranges"}})
def get_parameter_schema(_user: SignedIn) -> dict[str, Any]:
    """The control-law parameters' JSON Schema (`x-clinical-range`: [low, high] in the field's unit)."""
    return ControllerParams.model_json_schema()


def _owned_revision(session: Session, revision_id: str, user: AuthenticatedUser) -> ParameterSet:
    """The caller's clinic's revision (a row of a patient's history); 404 otherwise."""
    row = get_owned(session, ParameterSet, revision_id, user)
    if row.patient_id is None:
        raise not_found("parameter set", revision_id)
    return row


def _out(session: Session, rows: list[ParameterSet]) -> list[dict[str, Any]]:
    people = revisions.authors(session, {user_id for row in rows for user_id in (row.created_by, row.approved_by)})
    return [revisions.revision_out(row, people) for row in rows]


def _saved(session: Session, user: AuthenticatedUser, row: ParameterSet, action: str) -> dict[str, Any]:
    """Audit the new revision and commit both."""
    after = revisions.revision_json(session, row)
    audit.record(session, user=user, action=action, object_type=_REVISION, object_id=row.id, before=None, after=after)
    session.commit()
    return _out(session, [row])[0]


def _checked_links(session: Session, user: AuthenticatedUser, patient: Patient, body: ParameterSetIn) -> None:
    if body.device_id is not None:
        get_owned(session, Device, body.device_id, user)
    if body.parent_id is not None:
        parent = _owned_revision(session, body.parent_id, user)
        if parent.patient_id != patient.id:
            raise invalid_request("parent_id", f"revision {body.parent_id!r} is another patient's; a revision "
                                               "changes one of its own patient's")


@router.post("/patients/{patient_id}/parameter-sets", response_model=ParameterSetOut, status_code=201,
             responses={404: {"description": "the patient, device or parent is not one of the caller's clinic's"},
                        422: {"description": "a parameter unknown, or outside its physical or clinical range "
                                             "(`parameters.<name>`)"}})
def create_parameter_set(patient_id: str, body: ParameterSetIn, user: CanSaveRevisions,
                         session: SessionDep) -> dict[str, Any]:
    """A new draft revision; `parameters` may be partial (the rest take their defaults)."""
    patient = get_owned(session, Patient, patient_id, user)
    params = revisions.validated_parameters(body.parameters)
    _checked_links(session, user, patient, body)
    row = revisions.create_revision(session, user=user, patient_id=patient.id, label=body.label, comment=body.comment,
                                    params=params, device_id=body.device_id, parent_id=body.parent_id)
    return _saved(session, user, row, "parameter_set.create")


@router.post("/patients/{patient_id}/parameter-sets/import", response_model=ParameterSetOut, status_code=201,
             responses={404: {"description": "the patient is not one of the caller's clinic's"},
                        422: {"description": "the checksum is not the parameters', or a parameter is outside its "
                                             "clinical range"}})
def import_parameter_set(patient_id: str, body: DeviceParameterExport, user: CanSaveRevisions,
                         session: SessionDep) -> dict[str, Any]:
    """A new draft revision with exactly the parameters of a device export (its checksum checked)."""
    patient = get_owned(session, Patient, patient_id, user)
    revisions.check_export_checksum(body)
    revisions.require_clinical(body.parameters)
    exported_id = clean_display_text(body.revision_id)  # a file's text: nothing invisible (nor NUL) is stored
    row = revisions.create_revision(
        session, user=user, patient_id=patient.id,
        label=clean_display_text(body.label) or f"imported revision {body.revision}",
        comment=f"imported from the device export of revision {body.revision} ({exported_id})",
        params=body.parameters, device_id=None, parent_id=None, imported_from=exported_id)
    return _saved(session, user, row, "parameter_set.import")


@router.get("/patients/{patient_id}/parameter-sets", response_model=list[ParameterSetOut])
def list_parameter_sets(patient_id: str, user: CanRead, session: SessionDep) -> list[dict[str, Any]]:
    """The patient's revisions, newest first."""
    patient = get_owned(session, Patient, patient_id, user)
    return _out(session, revisions.list_revisions(session, patient_id=patient.id, clinic_id=user.clinic_id))


@router.get("/parameter-sets/{parameter_set_id}", response_model=ParameterSetOut)
def get_parameter_set(parameter_set_id: str, user: CanRead, session: SessionDep) -> dict[str, Any]:
    return _out(session, [_owned_revision(session, parameter_set_id, user)])[0]


@router.get("/parameter-sets/{parameter_set_id}/diff", response_model=DiffOut,
            responses={422: {"description": "no `against` and no parent to compare with"}})
def diff_parameter_set(parameter_set_id: str, user: CanRead, session: SessionDep,
                       against: str | None = Query(None, max_length=64, description="The revision to compare with; "
                                                   "default: the one this revision changes (its parent)")
                       ) -> dict[str, Any]:
    """`changed`: exactly the fields whose values differ, each {"from": against's, "to": this one's}."""
    row = _owned_revision(session, parameter_set_id, user)
    other_id = against if against is not None else row.parent_id
    if other_id is None:
        raise invalid_request("against", "give the revision to compare with: this revision has no parent")
    other = _owned_revision(session, other_id, user)
    return {"id": row.id, "against": other.id,
            "changed": revisions.diff(revisions.parameters_of(other), revisions.parameters_of(row))}


@router.post("/parameter-sets/{parameter_set_id}/approve", response_model=ParameterSetOut,
             responses={409: {"description": "already approved, or an automatic check failed (`reasons`, `checks`)"}})
def approve_parameter_set(parameter_set_id: str, user: CanApprove, session: SessionDep,
                          services: ServicesDep) -> dict[str, Any]:
    """Approve a draft when every automatic check passes (see `revisions.approval_checks`)."""
    row = _owned_revision(session, parameter_set_id, user)
    if row.status == RevisionStatus.approved.value:
        raise revisions.already_approved(row)
    policy, _ = revisions.policy_of(session, clinic_id=user.clinic_id)
    checks = revisions.approval_checks(session, services.settings, row=row, approver=user, policy=policy)
    failed = [check for check in checks if check["status"] == "failed"]
    if failed:
        reasons = [f"{check['check']}: {check['detail']}" for check in failed]
        raise Problem(409, "Conflict", f"revision {row.revision} cannot be approved: " + "; ".join(reasons),
                      code="approval_refused", reasons=reasons, checks=checks)
    before = {"status": row.status}
    approved_at = revisions.mark_approved(session, row=row, approver=user, checks=checks)
    audit.record(session, user=user, action="parameter_set.approve", object_type=_REVISION, object_id=row.id,
                 before=before, after={"status": row.status, "approved_by": user.id,
                                       "approved_at": approved_at.isoformat(), "approval_checks": checks})
    session.commit()
    return _out(session, [row])[0]


@router.get("/parameter-sets/{parameter_set_id}/device-export", response_model=DeviceParameterExport,
            responses={409: {"description": "the revision is not approved"}})
def export_parameter_set(parameter_set_id: str, user: CanRead, session: SessionDep) -> dict[str, Any]:
    """The approved revision in the device format, with the SHA-256 of its canonical parameters."""
    row = _owned_revision(session, parameter_set_id, user)
    if row.status != RevisionStatus.approved.value:
        raise Problem(409, "Conflict", f"revision {row.revision} is a {row.status}: only an approved revision is "
                      "exported to a device (POST .../approve first)", code="not_approved")
    document = revisions.device_export(row).model_dump(mode="json")
    audit.record(session, user=user, action="parameter_set.export", object_type=_REVISION, object_id=row.id,
                 before=None, after={"format": document["format"], "format_version": document["format_version"],
                                     "checksum_sha256": document["checksum_sha256"]})
    session.commit()
    return document


def _policy_out(session: Session, user: AuthenticatedUser) -> dict[str, Any]:
    policy, row = revisions.policy_of(session, clinic_id=user.clinic_id)
    people = revisions.authors(session, {row.updated_by if row is not None else None})
    return {"policy": policy, "updated_by": people.get(row.updated_by or "") if row is not None else None,
            "updated_at": row.updated_at if row is not None else None}


@router.get("/clinic/policy", response_model=ClinicPolicyOut)
def get_clinic_policy(user: CanRead, session: SessionDep) -> dict[str, Any]:
    """The caller's clinic's approval policy (the defaults until an admin sets it)."""
    return _policy_out(session, user)


@router.put("/clinic/policy", response_model=ClinicPolicyOut)
def put_clinic_policy(body: ClinicPolicy, user: CanManagePolicy, session: SessionDep) -> dict[str, Any]:
    """Replace the clinic's policy as a whole (audited with before and after)."""
    before, _ = revisions.policy_of(session, clinic_id=user.clinic_id)
    revisions.set_policy(session, user=user, policy=body)
    audit.record(session, user=user, action="clinic_policy.update", object_type="clinic_policy",
                 object_id=user.clinic_id, before=before.model_dump(mode="json"), after=body.model_dump(mode="json"))
    session.commit()
    return _policy_out(session, user)


@router.get("/audit", response_model=AuditPageOut)
def list_audit_events(user: CanManagePolicy, session: SessionDep, limit: int = Query(50, ge=1, le=500),
                      offset: int = Query(0, ge=0, le=10_000_000)) -> dict[str, Any]:
    """The clinic's audit trail, newest first, `limit` events from `offset`."""
    events, total = audit.page(session, clinic_id=user.clinic_id, limit=limit, offset=offset)
    return {"events": events, "total": total, "limit": limit, "offset": offset}
