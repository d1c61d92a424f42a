"""Administration: accounts from the command line and the demo data set.

Demo trials go through the same path as an HTTP upload (stage, validate, publish, Blob +
Trial + queued Job), so the worker pool analyses them like any other.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import orjson
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from . import crud
from .display_text import clean_display_text
from .identity import normalize_email
from .blobs import BlobStore
from .config import Settings
from .db import make_engine, make_session_factory, session_scope
from .migrate import upgrade_to_head
from .trial_store import trial_store
from .models import Role, Trial

DEMO_CLINIC = "Demo Clinic"
DEMO_EMAIL = "demo@regenlab.local"
DEMO_PASSWORD = "regenlab-demo"
# The README's demo trial (`generate-trial --speeds 0.8,1.0,1.2 --strides 45 --seed 1`) and a short one.
DEMO_TRIALS: tuple[tuple[str, TrialSpec], ...] = (
    ("demo-three-speeds.mcap", TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=45, seed=1)),
    ("demo-short-walk.mcap", TrialSpec(speeds_m_s=(1.0,), strides_per_speed=12, switch_every=4, seed=2)),
)


class AdminError(ValueError):
    """An administration command cannot do what was asked; the message says why."""


@dataclass(frozen=True)
class CreatedUser:
    user_id: str
    email: str
    role: str
    clinic_id: str
    clinic_name: str
    clinic_created: bool


@dataclass(frozen=True)
class DemoSeed:
    clinic_id: str
    email: str
    password: str
    trial_ids: tuple[str, ...]
    job_ids: tuple[str, ...]
    log_paths: tuple[Path, ...]

    def __str__(self) -> str:
        logs = ", ".join(str(path) for path in self.log_paths)
        return f"demo clinic ready: {len(self.trial_ids)} demo trials from {logs}"


def create_user_command(settings: Settings, email: str, password: str, clinic: str, role: str) -> CreatedUser:
    """`regenlab admin create-user`: the clinic is created if new; an existing email is an error."""
    if role not in Role.__members__:
        raise AdminError(f"role must be one of {', '.join(Role.__members__)}, got {role!r}")
    if len(password) < 8:
        raise AdminError("the password must have at least 8 characters")
    if "@" not in email or not clean_display_text(clinic):
        raise AdminError("give an email address and a clinic name")
    engine = make_engine(settings)
    try:
        upgrade_to_head(engine)
        with session_scope(make_session_factory(engine)) as session:
            if crud.find_user(session, email=email) is not None:
                raise AdminError(f"a user with email {normalize_email(email)!r} already exists")
            found, created = crud.get_or_create_clinic(session, name=clinic)
            user = crud.create_user(session, clinic=found, email=email, password=password, role=role)
            return CreatedUser(user.id, user.email, user.role.value, found.id, found.name, created)
    finally:
        engine.dispose()


def write_demo_logs(directory: Path) -> list[Path]:
    """The demo logs as MCAP files (with `<name>.truth.json` beside them), generated if missing."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, spec in DEMO_TRIALS:
        path = directory / name
        if not path.is_file():
            trial = generate_trial(spec)
            partial = path.with_name(path.name + ".partial")
            write_mcap(partial, trial.samples)
            partial.replace(path)
            path.with_name(path.stem + ".truth.json").write_bytes(orjson.dumps(trial.truth_dict()))
        paths.append(path)
    return paths


def seed_demo(settings: Settings) -> DemoSeed:
    """The demo clinic, user and trials; running it again adds nothing."""
    engine = make_engine(settings)
    try:
        upgrade_to_head(engine)
        factory = make_session_factory(engine)
        with session_scope(factory) as session:
            clinic, _created = crud.get_or_create_clinic(session, name=DEMO_CLINIC)
            if crud.find_user(session, email=DEMO_EMAIL) is None:
                crud.create_user(session, clinic=clinic, email=DEMO_EMAIL, password=DEMO_PASSWORD, role=Role.clinician)
            clinic_id = clinic.id
        paths = write_demo_logs(settings.regenlab_data_dir / "demo")
        trial_ids, job_ids = [], []
        for path in paths:
            ids = _seed_trial(settings, factory, clinic_id, path)
            trial_ids.append(ids[0])
            job_ids.append(ids[1])
        return DemoSeed(clinic_id, DEMO_EMAIL, DEMO_PASSWORD, tuple(trial_ids), tuple(job_ids), tuple(paths))
    finally:
        engine.dispose()


def _seed_trial(settings: Settings, factory: sessionmaker[Session], clinic_id: str, path: Path) -> tuple[str, str]:
    with session_scope(factory) as session:
        existing = session.scalar(select(Trial).where(Trial.clinic_id == clinic_id, Trial.filename == path.name))
        if existing is not None:
            return existing.id, crud.latest_job_ids(session, [existing.id]).get(existing.id, "")
        user = crud.find_user(session, email=DEMO_EMAIL)
        store = BlobStore(settings.blob_dir)
        staged = store.stage_file(path, max_bytes=settings.regenlab_max_upload_bytes)
        result = crud.ingest_trial(session, store=store, staged=staged, clinic_id=clinic_id,
                                   user_id=user.id if user else None, filename=path.name,
                                   limits=settings.read_limits,
                                   max_attempts=settings.regenlab_job_max_attempts,
                                   trial_files=trial_store(settings))
        return result.trial.id, result.job.id
