"""A worker machine needs only `worker/` and `schema/`: in a virtual environment with the worker's
requirements alone (no FastAPI, no SQLAlchemy, no database driver), `python -m regenlab_worker`
joins an external TLS scheduler and runs the analysis of a trial uploaded to a real
`regenlab serve`, which stores exactly what the core computes."""

from __future__ import annotations

import logging
import os
import subprocess
import venv
from collections.abc import Iterator
from pathlib import Path

import pytest
from distributed import LocalCluster

from jobs_support import bearer_for, expected_strides, generated_log, job_row, tls_files, wait_for
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.models import JobState
from regenlab_worker.pool import tls_security
from serve_support import running_service, service_env

ROOT = Path(__file__).resolve().parents[2]
ABSENT = ("fastapi", "starlette", "uvicorn", "sqlalchemy", "alembic", "psycopg", "argon2", "regenlab_api")
JOB_TIMEOUT_S = 180.0


def _requirements_of(path: Path) -> dict[str, str]:
    pins = [line.split("#", 1)[0].strip() for line in path.read_text().splitlines()]
    return dict(pin.lower().replace("_", "-").split("==") for pin in pins if pin)


def test_the_worker_requirements_are_pinned_as_the_lock_pins_them() -> None:
    worker, lock = _requirements_of(ROOT / "worker" / "requirements.txt"), _requirements_of(ROOT / "requirements.lock")
    assert worker and all(lock.get(name) == version for name, version in worker.items()), \
        {name: (version, lock.get(name)) for name, version in worker.items() if lock.get(name) != version}
    assert not set(worker) & {"fastapi", "sqlalchemy", "uvicorn", "psycopg", "alembic"}


@pytest.fixture(scope="session")
def worker_python(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Python of a fresh virtual environment holding the worker's requirements only."""
    home = tmp_path_factory.mktemp("worker-venv")
    venv.create(home, with_pip=True)
    python = home / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    "-r", str(ROOT / "worker" / "requirements.txt"), "-c", str(ROOT / "requirements.lock")],
                   check=True, timeout=900, capture_output=True)
    return python


def _worker_env() -> dict[str, str]:
    env = {name: value for name, value in os.environ.items() if name not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return {**env, "PYTHONPATH": f"{ROOT / 'worker'}{os.pathsep}{ROOT / 'schema'}"}


def test_the_worker_environment_lacks_the_web_and_database_packages(worker_python: Path) -> None:
    probe = ("import importlib.util, regenlab_worker.pool, regenlab_core.analysis; "
             f"print(','.join(n for n in {ABSENT!r} if importlib.util.find_spec(n)))")
    done = subprocess.run([str(worker_python), "-c", probe], env=_worker_env(), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == ""


@pytest.fixture
def scheduler(tmp_path: Path) -> Iterator[tuple[LocalCluster, dict[str, str]]]:
    """An external TLS scheduler with no workers of its own, and its credentials as settings."""
    tls = tls_files(tmp_path)
    with LocalCluster(n_workers=0, processes=True, dashboard_address=None, host="127.0.0.1",
                      security=tls_security(*tls.values()), silence_logs=logging.ERROR) as cluster:
        yield cluster, tls


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_worker_with_only_worker_and_schema_runs_an_uploaded_trials_analysis(
        settings: Settings, tmp_path: Path, worker_python: Path, scheduler: tuple[LocalCluster, dict[str, str]]) -> None:
    cluster, tls = scheduler
    engine = make_engine(settings)
    upgrade_to_head(engine)
    factory = make_session_factory(engine)
    headers = bearer_for(factory, "North", "n@north.example")
    worker = subprocess.Popen([str(worker_python), "-m", "regenlab_worker", "--scheduler", cluster.scheduler_address,
                               "--data-dir", str(settings.regenlab_data_dir), "--name", "minimal"],
                              env={**_worker_env(), **tls}, cwd=tmp_path, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE)
    try:
        wait_for(lambda: worker.poll() is not None or len(cluster.scheduler.workers) == 1, 120, "the worker to join")
        assert worker.poll() is None, worker.stderr.read().decode() if worker.stderr else ""
        [joined] = cluster.scheduler.workers.values()
        assert joined.name == "minimal"
        env = service_env(settings, REGENLAB_SCHEDULER_ADDRESS=cluster.scheduler_address, **tls)
        with running_service(settings, tmp_path, workers=1, env=env) as service, service.client() as http:
            uploaded = http.post("/api/trials", headers=headers, files={"file": ("walk.mcap", generated_log())})
            assert uploaded.status_code == 202, uploaded.text
            job_id = uploaded.json()["job_id"]
            job = wait_for(lambda: job_row(factory, job_id).state not in (JobState.queued, JobState.running)
                           and job_row(factory, job_id), JOB_TIMEOUT_S, "the job to end")
            assert job.state is JobState.succeeded, (job.error, job.message)
            stored = http.get(f"/api/trials/{uploaded.json()['trial_id']}/strides", headers=headers).json()["strides"]
        assert len(stored) == len(expected_strides()) > 0
        assert [s["electrical_j"] for s in stored] == [s["electrical_j"] for s in expected_strides()]
        assert list(cluster.scheduler.workers.values()) == [joined]  # the only worker there was
    finally:
        worker.terminate()
        worker.wait(timeout=60)
        engine.dispose()
