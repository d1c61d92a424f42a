"""Service test fixtures and helpers: every test that takes `settings` runs on SQLite and on PostgreSQL."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text

from regenlab_api.config import Settings

POSTGRES_ADMIN_URL = os.environ.get("REGENLAB_TEST_POSTGRES_URL", "postgresql+psycopg://root@127.0.0.1:5432/test")


@pytest.fixture(scope="session")
def postgres_server() -> str:
    """The admin URL of the test PostgreSQL server; fails (never skips) when it is unreachable."""
    engine = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
    except Exception as exc:  # noqa: BLE001 - any failure here means the environment is broken
        pytest.fail(f"PostgreSQL is required for the service tests ({POSTGRES_ADMIN_URL}): {exc}")
    finally:
        engine.dispose()
    return POSTGRES_ADMIN_URL


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A fresh, empty database per test: a SQLite file, or a new PostgreSQL database."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'regenlab.db'}"
        return
    admin_url = request.getfixturevalue("postgres_server")
    name = f"regenlab_t_{uuid.uuid4().hex[:12]}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield admin_url.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture
def settings(tmp_path: Path, database_url: str) -> Settings:
    return Settings(regenlab_data_dir=tmp_path / "data", database_url=database_url)


# --- app, accounts and trial factories --------------------------------------------------

from dataclasses import dataclass  # noqa: E402

import httpx  # noqa: E402
from argon2 import PasswordHasher  # noqa: E402
from fastapi import FastAPI  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

from regenlab_api import crud, security  # noqa: E402
from regenlab_api.app import create_app  # noqa: E402
from regenlab_api.blobs import BlobStore  # noqa: E402
from regenlab_api.db import session_scope  # noqa: E402
from regenlab_api.models import Trial  # noqa: E402
from regenlab_api.services import Services  # noqa: E402
from regenlab_core.analysis import TrialAnalysis, analyze  # noqa: E402
from regenlab_core.logio import read_trial, write_mcap  # noqa: E402
from regenlab_core.synthetic import TrialSpec, generate_trial  # noqa: E402

PASSWORD = "correct horse battery staple"


@pytest.fixture(autouse=True)
def _cheap_password_hashing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Still argon2id, at a cost that lets tests create many accounts (test_auth checks the real one)."""
    monkeypatch.setattr(security, "HASHER", PasswordHasher(time_cost=1, memory_cost=1024, parallelism=1))


@dataclass(frozen=True)
class Account:
    clinic_id: str
    user_id: str
    email: str
    token: str

    @property
    def headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"}


@dataclass(frozen=True)
class TrialLog:
    path: Path
    content: bytes
    n_strides_truth: int


@pytest.fixture
def app(settings: Settings) -> FastAPI:
    return create_app(settings, run_jobs=False)


@pytest.fixture
def client(app: FastAPI) -> Iterator[TestClient]:
    with TestClient(app) as test_client:
        yield test_client


@pytest.fixture
def services(app: FastAPI) -> Services:
    return app.state.services


def make_account(services: Services, *, clinic: str, email: str, role: str = "clinician") -> Account:
    with session_scope(services.session_factory) as session:
        found, _created = crud.get_or_create_clinic(session, name=clinic)
        user = crud.create_user(session, clinic=found, email=email, password=PASSWORD, role=role)
        token = crud.issue_token(session, user=user, ttl_s=3600)
        return Account(clinic_id=found.id, user_id=user.id, email=user.email, token=token)


@pytest.fixture
def alice(services: Services) -> Account:
    return make_account(services, clinic="North Clinic", email="alice@north.example")


@pytest.fixture
def bob(services: Services) -> Account:
    return make_account(services, clinic="South Clinic", email="bob@south.example")


def _write_log(directory: Path, name: str, spec: TrialSpec) -> TrialLog:
    trial = generate_trial(spec)
    path = directory / name
    write_mcap(path, trial.samples)
    return TrialLog(path=path, content=path.read_bytes(), n_strides_truth=len(trial.truth))


@pytest.fixture(scope="session")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> TrialLog:
    """A short real trial: 6 full strides at 1.0 m/s, 500 Hz, seed 7."""
    spec = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=6, switch_every=3, seed=7)
    return _write_log(tmp_path_factory.mktemp("logs"), "walk.mcap", spec)


@pytest.fixture(scope="session")
def other_trial_log(tmp_path_factory: pytest.TempPathFactory) -> TrialLog:
    """A different trial (4 strides at 1.2 m/s, seed 8): different bytes, different sha256."""
    spec = TrialSpec(speeds_m_s=(1.2,), strides_per_speed=4, switch_every=2, seed=8)
    return _write_log(tmp_path_factory.mktemp("logs"), "walk-fast.mcap", spec)


def upload(client: TestClient, account: Account | None, content: bytes, filename: str = "walk.mcap",
           **fields: str) -> httpx.Response:
    headers = account.headers if account is not None else {}
    return client.post("/api/trials", files={"file": (filename, content, "application/octet-stream")},
                       data=fields, headers=headers)


def analyze_into_db(services: Services, trial_id: str) -> TrialAnalysis:
    """Do what the analysis job does, in-process: analyse the blob and store the results with
    the job's own result writer."""
    from regenlab_api.jobs.kinds import write_analysis

    with session_scope(services.session_factory) as session:
        trial = session.get(Trial, trial_id)
        assert trial is not None
        analysis = analyze(read_trial(BlobStore(services.settings.blob_dir).path(trial.blob_sha256)))
        write_analysis(session, trial_id, analysis.to_dict())
    return analysis


def files_under(directory: Path) -> list[Path]:
    return sorted(path for path in directory.rglob("*") if path.is_file()) if directory.exists() else []


def small_replay():  # -> regenlab_api.viewer.replay.Replay
    """A viewer session's replay: the average stride of a generated three-stride trial."""
    from regenlab_api.viewer.replay import build_replay
    from regenlab_schema import DeviceProfile

    trial = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=3, switch_every=3, seed=5))
    records = [record.to_dict() for record in analyze(trial.samples).strides]
    return build_replay({"t_s": trial.samples.t_s, **trial.samples.signals}, records, DeviceProfile(), None, None)


def run_coroutine(coroutine):
    """`asyncio.run` on a thread of its own: the test process's main thread may already run an
    event loop (Playwright's, when browser tests share the process)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1) as pool:
        return pool.submit(asyncio.run, coroutine).result()
