"""API schemas (pydantic), one family per resource.  Database tables are in `models.py`."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from regenlab_schema import AnalysisSummary, DeviceProfile
from regenlab_schema.identification import IdentificationRecord
from regenlab_schema.jobs import MAX_SUGGESTION_SPEEDS, MAX_SUGGESTION_TRIALS
from regenlab_schema.metadata import labelled
from regenlab_schema.quantities import BodyMassKg
from regenlab_schema.records import StrideRecord
from regenlab_schema.suggestion import SuggestionRecord

from .display_text import clean_display_text
from .identity import normalize_email
from .models import JobState, TrialStatus


def _as_utc(value: dt.datetime) -> dt.datetime:
    # SQLite hands back naive datetimes; everything is stored in UTC.
    return value.replace(tzinfo=dt.UTC) if value.tzinfo is None else value.astimezone(dt.UTC)


UtcDateTime = Annotated[dt.datetime, AfterValidator(_as_utc)]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True)


class _Out(BaseModel):
    model_config = ConfigDict(from_attributes=True)


# --- auth -------------------------------------------------------------------------------


class LoginIn(_In):
    email: str = Field(min_length=3, max_length=320)
    password: str = Field(min_length=1, max_length=1024)


class TokenOut(BaseModel):
    access_token: str
    token_type: Literal["bearer"] = "bearer"
    expires_in: int = Field(description="Lifetime of the token [s]")


class ClinicOut(_Out):
    id: str
    name: str


class MeOut(BaseModel):
    id: str
    email: str
    role: str
    permissions: list[str] = Field(description="What this account may do (see the role matrix in the README)")
    clinic: ClinicOut


# --- users (clinic admins) --------------------------------------------------------------

RoleName = Literal["admin", "clinician", "researcher"]
Password = Annotated[str, Field(min_length=8, max_length=1024)]


def _email_address(value: str) -> str:
    email = normalize_email(value)
    local, at, domain = email.partition("@")
    if not (local and at and domain) or "@" in domain or any(char.isspace() for char in email):
        raise ValueError("not an email address (name@domain)")
    return email


EmailAddress = Annotated[str, Field(min_length=3, max_length=320), AfterValidator(_email_address)]


class UserIn(_In):
    email: EmailAddress
    password: Password
    role: RoleName


class UserPatch(_In):
    role: RoleName | None = None
    is_active: bool | None = None
    password: Password | None = None


class UserOut(_Out):
    id: str
    email: str
    role: str
    is_active: bool
    created_at: UtcDateTime


# --- patients ---------------------------------------------------------------------------

PatientCode = Annotated[
    str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$",
               description="Pseudonymous code, unique within the clinic (letters, digits, . _ -)")
]
Side = Literal["left", "right"]


class PatientIn(_In):
    model_config = ConfigDict(json_schema_extra=labelled(body_mass_kg=("body mass", "m_B")))

    code: PatientCode
    body_mass_kg: BodyMassKg = Field(description="Body mass [kg]")
    side: Side


class PatientPatch(_In):
    model_config = ConfigDict(json_schema_extra=labelled(body_mass_kg=("body mass", "m_B")))

    code: PatientCode | None = None
    body_mass_kg: BodyMassKg | None = Field(None, description="Body mass [kg]")
    side: Side | None = None


class PatientOut(_Out):
    id: str
    code: str
    body_mass_kg: float
    side: str
    created_at: UtcDateTime


# --- devices ----------------------------------------------------------------------------

def _display_name(value: str) -> str:
    cleaned = clean_display_text(value)
    if not cleaned:
        raise ValueError("must contain visible characters")
    return cleaned


DeviceName = Annotated[str, Field(min_length=1, max_length=200), AfterValidator(_display_name)]


class DeviceIn(_In):
    name: DeviceName
    profile: DeviceProfile = Field(default_factory=DeviceProfile)


class DevicePatch(_In):
    name: DeviceName | None = None
    profile: DeviceProfile | None = None


class DeviceProvenance(BaseModel):
    """Where an adopted device's profile came from: an identification of one trial's swings."""

    identification_id: str = Field(description="The identification (its job's id) the profile was adopted from")
    trial_id: str = Field(description="The trial whose swings were identified")
    trial_filename: str = Field(description="That trial's log, as uploaded")
    source_device_id: str | None = Field(description="The device the trial was analysed with (null: the log's own)")
    source_device_name: str = Field(description="Its name, or the log's own profile")
    identified_leg: bool = Field(description="The leg (I, l) was identified too, not only the drive friction")
    adopted_by: str | None = Field(description="The account that adopted it")
    adopted_at: UtcDateTime


class DeviceOut(_Out):
    id: str
    name: str
    profile: dict[str, Any]
    created_at: UtcDateTime
    provenance: DeviceProvenance | None = Field(None, description="Set on a device adopted from an identification")


# --- trials -----------------------------------------------------------------------------


class UploadOut(BaseModel):
    trial_id: str
    job_id: str
    blob_sha256: str
    duplicate: bool = Field(description="This clinic already uploaded a file with the same content")


class TrialSummaryOut(BaseModel):
    id: str
    filename: str
    status: TrialStatus
    uploaded_at: UtcDateTime
    patient_id: str | None
    device_id: str | None
    n_strides: int | None
    job_id: str | None


class TrialDetailOut(TrialSummaryOut):
    summary: AnalysisSummary | None = Field(description="The analysis summary; null until the trial is analysed")
    warnings: list[str] | None
    error: dict[str, Any] | None
    blob_sha256: str
    size_bytes: int


class TimeseriesOut(BaseModel):
    t_s: list[float] = Field(description="Sample times of the returned points [s]")
    signals: dict[str, list[float]] = Field(description="One array per field, aligned with t_s (units in the names)")
    t0: float = Field(description="Start of the window [s]")
    t1: float = Field(description="End of the window [s]")
    n_total: int = Field(description="Samples in the window before decimation")
    decimation: int = Field(description="Samples per min/max bucket; 1 = every sample")


# --- jobs (shape shared with the jobs routes) -----------------------------------------


class JobOut(_Out):
    id: str
    kind: str
    params: dict[str, Any] | None = Field(description="What the job was asked to do (the kind's own inputs)")
    result: dict[str, Any] | None = Field(description="What a succeeded job produced: an analysis in brief, an "
                                           "identification its IdentificationRecord")
    trial_id: str | None
    state: JobState
    attempts: int
    progress: float = Field(description="0-100 [%]")
    message: str
    created_at: UtcDateTime
    started_at: UtcDateTime | None
    finished_at: UtcDateTime | None
    error: dict[str, Any] | None


class StridesOut(BaseModel):
    """`GET /api/trials/{id}/strides`: the core's stride records, in stride order."""

    strides: list[StrideRecord]


# --- identifications (an `identify` job and its result) ---------------------------------


class IdentificationIn(_In):
    leg: bool = Field(False, description="Also identify the leg's inertia I and m·l of (5.4), not only the friction")


class IdentificationOut(BaseModel):
    """An identification of a trial's drive: its job's state and, once it succeeded, the record.
    Its id is its job's id (`GET /api/jobs/{id}/events` follows its progress)."""

    id: str
    trial_id: str
    leg: bool = Field(description="The leg (I, m·l of (5.4)) is identified too")
    state: JobState
    progress: float = Field(description="0-100 [%]")
    message: str
    error: dict[str, Any] | None = Field(description="Why it failed: code, detail and where (e.g. the missing channel)")
    created_at: UtcDateTime
    finished_at: UtcDateTime | None
    result: IdentificationRecord | None = Field(description="The identification; null until the job succeeded")
    adopted_device_id: str | None = Field(description="The device adopted from it, if any")


class SuggestionIn(_In):
    """What a suggestion is fitted on: the patient's analysed trials, or (without trials) the
    reference gait at walking speeds; the patient's newest revision is what it is set beside."""

    model_config = ConfigDict(json_schema_extra=labelled(speeds_m_s=("walking speeds", "w")))

    trial_ids: list[Annotated[str, Field(min_length=1, max_length=64)]] = Field(
        default_factory=list, max_length=MAX_SUGGESTION_TRIALS,
        description="The patient's analysed trials whose recorded strides to solve (each trial once)")
    speeds_m_s: list[Annotated[float, Field(ge=0.6, le=1.6)]] = Field(
        default_factory=list, max_length=MAX_SUGGESTION_SPEEDS,
        description="Reference-gait walking speeds [m/s] (0.6–1.6), used when no trial is given")


class SuggestionOut(BaseModel):
    """A suggestion: its job's state and, once it succeeded, the record with the draft revision
    it made.  Its id is its job's (`GET /api/jobs/{id}/events` follows its progress)."""

    id: str
    patient_id: str
    trial_ids: list[str]
    speeds_m_s: list[float] = Field(description="[m/s]")
    parent_revision_id: str | None = Field(description="The revision it is set beside (null: the defaults)")
    state: JobState
    progress: float = Field(description="0-100 [%]")
    message: str = Field(description="What it is doing: the phase and stride or speed being solved, its residual")
    error: dict[str, Any] | None = Field(description="Why it failed: code, detail and where")
    created_at: UtcDateTime
    finished_at: UtcDateTime | None
    result: SuggestionRecord | None = Field(description="The suggestion; null until the job succeeded")
