"""Data functions (keyword-only), each scoped to one clinic where the data belongs to one.

Routes and admin commands call these; none of them commits, the caller owns the transaction.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, Text, cast, delete, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from regenlab_core.logio import ReadLimits
from regenlab_core import TrialSamples
from regenlab_schema import DeviceProfile
from regenlab_schema.jobs import ACTUATOR_OPTIMIZE, ANALYZE_TRIAL, GATED_ANALYSIS, IDENTIFY, ActuatorOptimizeParams

#: The kinds whose job is a trial's analysis (a trial's `job_id`), not another job about the trial.
ANALYSIS_KINDS = (ANALYZE_TRIAL, GATED_ANALYSIS)
from regenlab_worker.storage import TrialStore

from . import security
from .auth_cache import AuthenticatedUser
from .blobs import BlobStore, StagedBlob
from .display_text import clean_display_text
from .identity import normalize_email
from .models import AccessToken, Blob, Clinic, Device, Job, JobState, Patient, Role, Stride, Trial, TrialStatus, User
from .trial_store import device_profile, read_log

def utc(value: dt.datetime) -> dt.datetime:
    return value.replace(tzinfo=dt.UTC) if value.tzinfo is None else value


# --- clinics and users ------------------------------------------------------------------


def create_clinic(session: Session, *, name: str) -> Clinic:
    clinic = Clinic(name=clean_display_text(name))
    session.add(clinic)
    session.flush()
    return clinic


def get_or_create_clinic(session: Session, *, name: str) -> tuple[Clinic, bool]:
    clinic = session.scalar(select(Clinic).where(Clinic.name == clean_display_text(name)))
    if clinic is not None:
        return clinic, False
    return create_clinic(session, name=name), True


def find_user(session: Session, *, email: str) -> User | None:
    return session.scalar(select(User).where(User.email == normalize_email(email)))


def create_user(session: Session, *, clinic: Clinic, email: str, password: str, role: Role | str) -> User:
    user = User(clinic_id=clinic.id, email=normalize_email(email), password_hash=security.hash_password(password),
                role=Role(role))
    session.add(user)
    session.flush()
    return user


def list_users(session: Session, *, clinic_id: str) -> list[User]:
    return list(session.scalars(select(User).where(User.clinic_id == clinic_id).order_by(User.email)))


def clinic_of(session: Session, clinic_id: str) -> Clinic:
    clinic = session.get(Clinic, clinic_id)
    if clinic is None:
        raise LookupError(f"no clinic {clinic_id!r}")
    return clinic


def revoke_user_tokens(session: Session, *, user_id: str) -> None:
    """Every token and session of the user ends (after a deactivation or a password change)."""
    session.execute(delete(AccessToken).where(AccessToken.user_id == user_id))


def authenticate(session: Session, *, email: str, password: str) -> User | None:
    """The active user with this email and password, else None; costs one argon2 verification either way."""
    user = find_user(session, email=email)
    if user is None:
        security.burn_verify(password)
        return None
    if not security.verify_password(user.password_hash, password) or not user.is_active:
        return None
    if security.needs_rehash(user.password_hash):
        user.password_hash = security.hash_password(password)
    return user


def issue_token(session: Session, *, user: User, ttl_s: int) -> str:
    """A new opaque token for `user`; only its digest is stored."""
    token = security.new_token()
    now = dt.datetime.now(dt.UTC)
    session.add(AccessToken(token_sha256=security.token_digest(token), user_id=user.id, created_at=now,
                            expires_at=now + dt.timedelta(seconds=ttl_s)))
    session.flush()
    return token


_TOKEN_OWNER = (
    select(User.id, User.clinic_id, User.email, User.role, User.is_active, AccessToken.expires_at)
    .join(AccessToken, AccessToken.user_id == User.id)
)


def token_owner(db: Session | Connection, *, digest: str) -> tuple[AuthenticatedUser, dt.datetime] | None:
    """The active user a live token (given by its digest) belongs to, and the token's expiry
    (aware UTC), else None.  One column query: no ORM objects are built."""
    row = db.execute(_TOKEN_OWNER.where(AccessToken.token_sha256 == digest)).first()
    if row is None:
        return None
    user_id, clinic_id, email, role, is_active, expires_at = row
    expires_at = utc(expires_at)
    if not is_active or expires_at <= dt.datetime.now(dt.UTC):
        return None
    return AuthenticatedUser(id=user_id, clinic_id=clinic_id, email=email, role=Role(role)), expires_at


def revoke_token(session: Session, *, token: str) -> None:
    found = session.get(AccessToken, security.token_digest(token))
    if found is not None:
        session.delete(found)


# --- patients and devices ---------------------------------------------------------------


def list_patients(session: Session, *, clinic_id: str) -> list[Patient]:
    return list(session.scalars(select(Patient).where(Patient.clinic_id == clinic_id).order_by(Patient.code)))


def code_taken(session: Session, *, clinic_id: str, code: str, except_id: str | None = None) -> bool:
    query = select(Patient.id).where(Patient.clinic_id == clinic_id, Patient.code == code)
    if except_id is not None:
        query = query.where(Patient.id != except_id)
    return session.scalar(query) is not None


def create_patient(session: Session, *, clinic_id: str, code: str, body_mass_kg: float, side: str) -> Patient:
    patient = Patient(clinic_id=clinic_id, code=code, body_mass_kg=body_mass_kg, side=side)
    session.add(patient)
    session.flush()
    return patient


def list_devices(session: Session, *, clinic_id: str) -> list[Device]:
    return list(session.scalars(select(Device).where(Device.clinic_id == clinic_id).order_by(Device.name, Device.id)))


def create_device(session: Session, *, clinic_id: str, name: str, profile: DeviceProfile) -> Device:
    device = Device(clinic_id=clinic_id, name=name, profile=profile.model_dump(mode="json"))
    session.add(device)
    session.flush()
    return device


def owned(session: Session, model: type[Any], *, object_id: str, clinic_id: str) -> Any | None:
    """The object of `model` with this id in this clinic, else None (another clinic's is None too)."""
    return session.scalar(select(model).where(model.id == object_id, model.clinic_id == clinic_id))


# --- trials -----------------------------------------------------------------------------


@dataclass(frozen=True)
class IngestResult:
    trial: Trial
    job: Job
    duplicate: bool


def validate_log(staged: StagedBlob, *, filename: str, device: DeviceProfile | None,
                 limits: ReadLimits) -> TrialSamples:
    """The staged log's samples; LogFormatError (naming `filename`, never the server path) unless
    it reads within `limits` (LogTooLargeError beyond them)."""
    staged.close()
    return read_log(staged.path, name=filename, device=device, limits=limits)


def ingest_trial(
    session: Session,
    *,
    store: BlobStore,
    staged: StagedBlob,
    clinic_id: str,
    user_id: str | None,
    filename: str,
    limits: ReadLimits,
    patient_id: str | None = None,
    device: Device | None = None,
    max_attempts: int = 3,
    trial_files: TrialStore | None = None,
) -> IngestResult:
    """Validate a staged upload, publish its blob and add Blob (if new), Trial and a queued Job.

    A log that does not read leaves nothing behind: the staged file is discarded and the
    LogFormatError propagates.  The columns the validation decoded go to `trial_files`, where the
    analysis job finds them, before the job exists.  The caller commits.
    """
    profile = device_profile(device)
    try:
        samples = validate_log(staged, filename=filename, device=profile, limits=limits)
    except BaseException:
        staged.discard()
        raise
    sha256, size_bytes = staged.sha256, staged.size_bytes
    store.publish(staged)
    if trial_files is not None:
        trial_files.keep_columns(sha256, samples, device_is_the_logs=profile is None)
    del samples
    duplicate = session.scalar(
        select(Trial.id).where(Trial.clinic_id == clinic_id, Trial.blob_sha256 == sha256).limit(1)) is not None
    if session.get(Blob, sha256) is None:
        _insert_blob(session, sha256=sha256, size_bytes=size_bytes)
    trial = Trial(clinic_id=clinic_id, patient_id=patient_id, device_id=device.id if device else None,
                  blob_sha256=sha256, filename=filename, uploaded_by=user_id, status=TrialStatus.queued)
    session.add(trial)
    session.flush()
    job = Job(clinic_id=clinic_id, kind=ANALYZE_TRIAL, trial_id=trial.id, state=JobState.queued,
              max_attempts=max_attempts, message="queued")
    session.add(job)
    session.flush()
    return IngestResult(trial=trial, job=job, duplicate=duplicate)


def _insert_blob(session: Session, *, sha256: str, size_bytes: int) -> None:
    try:
        with session.begin_nested():  # a concurrent identical upload may insert it first
            session.add(Blob(sha256=sha256, size_bytes=size_bytes))
    except IntegrityError:
        pass


def latest_job_ids(session: Session, trial_ids: list[str]) -> dict[str, str]:
    """The newest analysis job of each trial."""
    if not trial_ids:
        return {}
    rows = session.execute(
        select(Job.trial_id, Job.id).where(Job.trial_id.in_(trial_ids), Job.kind.in_(ANALYSIS_KINDS))
        .order_by(Job.created_at, Job.id)
    )
    return {trial_id: job_id for trial_id, job_id in rows}


def list_trials(session: Session, *, clinic_id: str) -> list[Trial]:
    return list(session.scalars(
        select(Trial).where(Trial.clinic_id == clinic_id).order_by(Trial.uploaded_at.desc(), Trial.id)))


def trial_results_version(db: Session | Connection, *, trial_id: str, clinic_id: str) -> int | None:
    """The version of a trial's stored results (bumped on every rewrite); None if no such trial
    in this clinic.  On a Connection this is one Core query, without the ORM session layer."""
    return db.execute(
        select(Trial.results_version).where(Trial.id == trial_id, Trial.clinic_id == clinic_id)
    ).scalar_one_or_none()


def stride_json_rows(session: Session, *, trial_id: str, clinic_id: str) -> list[str] | None:
    """The stored stride records of a trial as JSON text, in index order; None if no such trial.

    One indexed query: the trial (for the clinic check) left-joined with its strides, the
    records cast to text so that nothing is parsed on the way out.
    """
    rows = session.execute(
        select(Trial.id, cast(Stride.record, Text))
        .outerjoin(Stride, Stride.trial_id == Trial.id)
        .where(Trial.id == trial_id, Trial.clinic_id == clinic_id)
        .order_by(Stride.index)
    ).all()
    if not rows:
        return None
    return [record for _trial, record in rows if record is not None]


# --- identifications --------------------------------------------------------------------


def queue_identification(session: Session, *, trial: Trial, leg: bool, max_attempts: int = 3) -> Job:
    """A queued `identify` job of the trial (the identification: its id is the job's)."""
    job = Job(clinic_id=trial.clinic_id, kind=IDENTIFY, trial_id=trial.id, params={"leg": leg}, state=JobState.queued,
              max_attempts=max_attempts, message="queued")
    session.add(job)
    session.flush()
    return job


def owned_identification(session: Session, *, identification_id: str, clinic_id: str) -> Job | None:
    """The clinic's `identify` job with this id, else None (another clinic's, or another kind of job)."""
    return session.scalar(select(Job).where(Job.id == identification_id, Job.clinic_id == clinic_id,
                                            Job.kind == IDENTIFY))


#: how many runs `GET /api/actuator/optimizations` lists, newest first
ACTUATOR_OPTIMIZATIONS_LISTED = 50


def queue_actuator_optimization(session: Session, *, clinic_id: str, params: ActuatorOptimizeParams,
                                max_attempts: int = 3) -> Job:
    """A queued `actuator_optimize` job of the clinic (the run: its id is the job's)."""
    job = Job(clinic_id=clinic_id, kind=ACTUATOR_OPTIMIZE, params=params.model_dump(mode="json"),
              state=JobState.queued, max_attempts=max_attempts, message="queued")
    session.add(job)
    session.flush()
    return job


def owned_actuator_optimization(session: Session, *, optimization_id: str, clinic_id: str) -> Job | None:
    """The clinic's `actuator_optimize` job with this id, else None (another clinic's, or another kind)."""
    return session.scalar(select(Job).where(Job.id == optimization_id, Job.clinic_id == clinic_id,
                                            Job.kind == ACTUATOR_OPTIMIZE))


def actuator_optimizations(session: Session, *, clinic_id: str) -> list[Job]:
    """The clinic's newest `actuator_optimize` jobs, newest first."""
    return list(session.scalars(select(Job).where(Job.clinic_id == clinic_id, Job.kind == ACTUATOR_OPTIMIZE)
                                .order_by(Job.created_at.desc(), Job.id.desc()).limit(ACTUATOR_OPTIMIZATIONS_LISTED)))


def adopted_device(session: Session, *, identification_id: str) -> Device | None:
    return session.scalar(select(Device).where(Device.identification_id == identification_id))


#: What a trial without a device was analysed with, in an adopted device's name.
LOGS_OWN_PROFILE = "the log's own profile"


def adopt_identification(session: Session, *, identification: Job, trial: Trial, user_id: str | None) -> Device:
    """A new device of the trial's clinic with the identified profile (the profile the trial was
    analysed with, its drive friction and, if identified, its leg replaced), named "<device>
    (identified from <trial's file>)", with its provenance.  Devices have no revisions: adopting
    is a new device, and the trial's own device is left as it was."""
    assert identification.result is not None
    source = session.get(Device, trial.device_id) if trial.device_id is not None else None
    source_name = source.name if source is not None else LOGS_OWN_PROFILE
    suffix = f" (identified from {trial.filename})"
    name = clean_display_text(source_name[:max(200 - len(suffix), 1)] + suffix)[:200]
    profile = DeviceProfile.read_stored(identification.result["device"])
    device = Device(clinic_id=trial.clinic_id, name=name, profile=profile.model_dump(mode="json"),
                    identification_id=identification.id, provenance={
                        "identification_id": identification.id, "trial_id": trial.id,
                        "trial_filename": trial.filename, "source_device_id": source.id if source else None,
                        "source_device_name": source_name, "identified_leg": bool((identification.params or {})["leg"]),
                        "adopted_by": user_id, "adopted_at": dt.datetime.now(dt.UTC).isoformat()})
    session.add(device)
    session.flush()
    return device
