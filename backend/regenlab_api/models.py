"""Database tables (SQLAlchemy 2).  API schemas live apart in `schemas.py`.

Every row that belongs to a clinic carries `clinic_id`; queries are always scoped by it.
Identifiers are random UUIDs so that ids reveal nothing across clinics.
"""

from __future__ import annotations

import datetime as dt
import enum
import uuid
from typing import Any

from sqlalchemy import JSON, BigInteger, DateTime, Enum, Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column


def new_id() -> str:
    return uuid.uuid4().hex


def utc_now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


class Base(DeclarativeBase):
    type_annotation_map = {dt.datetime: DateTime(timezone=True), dict[str, Any]: JSON, list[Any]: JSON}


class Role(str, enum.Enum):
    admin = "admin"
    clinician = "clinician"
    researcher = "researcher"


class TrialStatus(str, enum.Enum):
    queued = "queued"
    analyzing = "analyzing"
    analyzed = "analyzed"
    failed = "failed"


class JobState(str, enum.Enum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    cancelled = "cancelled"


class Clinic(Base):
    __tablename__ = "clinics"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)


class User(Base):
    __tablename__ = "users"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), index=True)
    email: Mapped[str] = mapped_column(String(320), unique=True)
    password_hash: Mapped[str] = mapped_column(String(200))
    role: Mapped[Role] = mapped_column(Enum(Role, name="user_role"))
    is_active: Mapped[bool] = mapped_column(default=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)


class AccessToken(Base):
    """Opaque bearer tokens and browser sessions; only the token's sha256 is stored."""

    __tablename__ = "access_tokens"
    token_sha256: Mapped[str] = mapped_column(String(64), primary_key=True)
    user_id: Mapped[str] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)
    expires_at: Mapped[dt.datetime] = mapped_column()


class LoginThrottleRow(Base):
    """Recent failed logins of one account key (`identity.normalize_email`), see `login_throttle`."""

    __tablename__ = "login_throttle"
    account_key: Mapped[str] = mapped_column(String(320), primary_key=True)
    failed_at_s: Mapped[list[Any]] = mapped_column(JSON)  # unix times [s] of the failures in the window
    last_failed_at_s: Mapped[float] = mapped_column(Float, index=True)


class Patient(Base):
    __tablename__ = "patients"
    __table_args__ = (UniqueConstraint("clinic_id", "code"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), index=True)
    code: Mapped[str] = mapped_column(String(64))
    body_mass_kg: Mapped[float] = mapped_column(Float)
    side: Mapped[str] = mapped_column(String(5))
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)


class Device(Base):
    """A fitted prosthesis and its profile.  One adopted from an identification names it
    (`identification_id`, the `identify` job; one device per identification) and keeps its
    `provenance` (see `crud.adopt_identification`), which outlives that job and its trial."""

    __tablename__ = "devices"
    __table_args__ = (UniqueConstraint("identification_id", name="uq_devices_identification_id"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    profile: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)
    identification_id: Mapped[str | None] = mapped_column(String(32))
    provenance: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class Blob(Base):
    """A raw upload, stored once under its sha256 and never modified."""

    __tablename__ = "blobs"
    sha256: Mapped[str] = mapped_column(String(64), primary_key=True)
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)


class Trial(Base):
    __tablename__ = "trials"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), index=True)
    patient_id: Mapped[str | None] = mapped_column(ForeignKey("patients.id", ondelete="SET NULL"), index=True)
    device_id: Mapped[str | None] = mapped_column(ForeignKey("devices.id", ondelete="SET NULL"))
    blob_sha256: Mapped[str] = mapped_column(ForeignKey("blobs.sha256"), index=True)
    filename: Mapped[str] = mapped_column(String(255))
    uploaded_by: Mapped[str | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    uploaded_at: Mapped[dt.datetime] = mapped_column(default=utc_now)
    status: Mapped[TrialStatus] = mapped_column(Enum(TrialStatus, name="trial_status"), default=TrialStatus.queued)
    n_strides: Mapped[int | None] = mapped_column(Integer)
    results_version: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    warnings: Mapped[list[Any] | None] = mapped_column(JSON)
    error: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class Stride(Base):
    """One analysed stride; (trial_id, index) is unique so a re-run job cannot store it twice."""

    __tablename__ = "strides"
    __table_args__ = (UniqueConstraint("trial_id", "index"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    trial_id: Mapped[str] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), index=True)
    index: Mapped[int] = mapped_column(Integer)
    record: Mapped[dict[str, Any]] = mapped_column(JSON)


class RevisionStatus(str, enum.Enum):
    draft = "draft"
    approved = "approved"


class ParameterSet(Base):
    """One revision of a patient's controller parameters (`ControllerParams`, complete).  Its
    parameters never change: a change is a new revision, numbered 1, 2, ... per patient.  Only
    its status moves, once, from draft to approved, with the checks that allowed it.  Rows from
    before revisions (migration 0008) have no patient and belong to no history."""

    __tablename__ = "parameter_sets"
    __table_args__ = (UniqueConstraint("patient_id", "revision", name="uq_parameter_sets_patient_id_revision"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), index=True)
    patient_id: Mapped[str | None] = mapped_column(ForeignKey("patients.id", ondelete="CASCADE"), index=True)
    device_id: Mapped[str | None] = mapped_column(ForeignKey("devices.id", ondelete="SET NULL"))
    parent_id: Mapped[str | None] = mapped_column(ForeignKey("parameter_sets.id", ondelete="SET NULL"))
    label: Mapped[str] = mapped_column(String(200))
    comment: Mapped[str] = mapped_column(Text, default="", server_default="")
    revision: Mapped[int] = mapped_column(Integer, default=1)
    params: Mapped[dict[str, Any]] = mapped_column(JSON)
    imported_from: Mapped[str | None] = mapped_column(String(64))  #: the revision id an imported export named
    status: Mapped[str] = mapped_column(String(16), default=RevisionStatus.draft.value,
                                        server_default=RevisionStatus.draft.value)
    created_by: Mapped[str | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)
    approved_by: Mapped[str | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    approved_at: Mapped[dt.datetime | None] = mapped_column()
    approval_checks: Mapped[list[Any] | None] = mapped_column(JSON)  #: the checks that passed at approval


class ClinicPolicyRow(Base):
    """A clinic's policy (`regenlab_schema.policy.ClinicPolicy`); no row: the defaults."""

    __tablename__ = "clinic_policies"
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), primary_key=True)
    policy: Mapped[dict[str, Any]] = mapped_column(JSON)
    updated_by: Mapped[str | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"))
    updated_at: Mapped[dt.datetime] = mapped_column(default=utc_now)


class AuditEvent(Base):
    """One action on a clinic's parameter sets or policy: who, when, what, on which object, and
    the object before and after.  Append-only: written in the transaction of the action; the
    database refuses any UPDATE or DELETE of a row (triggers of migration 0008) and so does the
    ORM (`audit`).  So the actor is a plain id and email, not a key that a deleted account would
    null, and a clinic with events cannot be deleted."""

    __tablename__ = "audit_events"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id"), index=True)
    actor_id: Mapped[str] = mapped_column(String(32))
    actor_email: Mapped[str] = mapped_column(String(320))
    at: Mapped[dt.datetime] = mapped_column(default=utc_now)
    action: Mapped[str] = mapped_column(String(64))
    object_type: Mapped[str] = mapped_column(String(64))
    object_id: Mapped[str] = mapped_column(String(64))
    before: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    after: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class Job(Base):
    """A unit of work on the worker pool: a kind (`regenlab_schema.jobs`), its parameters, progress
    and result.  The row is the truth: a job survives any process dying.  `trial_id` is the
    subject of the kinds that work on one trial (an analysis)."""

    __tablename__ = "jobs"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    clinic_id: Mapped[str] = mapped_column(ForeignKey("clinics.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(64))
    params: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    trial_id: Mapped[str | None] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), index=True)
    #: the subject of the kinds that work on a patient (a suggestion)
    patient_id: Mapped[str | None] = mapped_column(ForeignKey("patients.id", ondelete="CASCADE"), index=True)
    state: Mapped[JobState] = mapped_column(Enum(JobState, name="job_state"), default=JobState.queued, index=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="")
    lease_owner: Mapped[str | None] = mapped_column(String(128))
    lease_expires_at: Mapped[dt.datetime | None] = mapped_column()
    cancel_requested: Mapped[bool] = mapped_column(default=False)
    created_at: Mapped[dt.datetime] = mapped_column(default=utc_now)
    started_at: Mapped[dt.datetime | None] = mapped_column()
    finished_at: Mapped[dt.datetime | None] = mapped_column()
    error: Mapped[dict[str, Any] | None] = mapped_column(JSON)
