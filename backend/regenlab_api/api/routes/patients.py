"""Patients of the caller's clinic: pseudonymous code, body mass, prosthesis side."""

from __future__ import annotations

from fastapi import APIRouter, Response

from ... import crud
from ...models import Patient
from ...problems import Problem
from ...schemas import PatientIn, PatientOut, PatientPatch
from ..deps import CanManagePatients, CanRead, SessionDep, get_owned

router = APIRouter(prefix="/patients", tags=["patients"])


def _code_conflict(code: str) -> Problem:
    return Problem(409, "Conflict", f"code: a patient with code {code!r} already exists in this clinic",
                   code="duplicate_code", field="code")


@router.get("", response_model=list[PatientOut])
def list_patients(user: CanRead, session: SessionDep) -> list[Patient]:
    return crud.list_patients(session, clinic_id=user.clinic_id)


@router.post("", response_model=PatientOut, status_code=201)
def create_patient(body: PatientIn, user: CanManagePatients, session: SessionDep) -> Patient:
    if crud.code_taken(session, clinic_id=user.clinic_id, code=body.code):
        raise _code_conflict(body.code)
    patient = crud.create_patient(session, clinic_id=user.clinic_id, **body.model_dump())
    session.commit()
    return patient


@router.get("/{patient_id}", response_model=PatientOut)
def get_patient(patient_id: str, user: CanRead, session: SessionDep) -> Patient:
    return get_owned(session, Patient, patient_id, user)


@router.patch("/{patient_id}", response_model=PatientOut)
def update_patient(patient_id: str, body: PatientPatch, user: CanManagePatients, session: SessionDep) -> Patient:
    patient = get_owned(session, Patient, patient_id, user)
    changes = body.model_dump(exclude_unset=True, exclude_none=True)
    if "code" in changes and crud.code_taken(session, clinic_id=user.clinic_id, code=changes["code"],
                                             except_id=patient.id):
        raise _code_conflict(changes["code"])
    for name, value in changes.items():
        setattr(patient, name, value)
    session.commit()
    return patient


@router.delete("/{patient_id}", status_code=204)
def delete_patient(patient_id: str, user: CanManagePatients, session: SessionDep) -> Response:
    """Deletes the patient; their trials stay, no longer linked to a patient."""
    session.delete(get_owned(session, Patient, patient_id, user))
    session.commit()
    return Response(status_code=204)
