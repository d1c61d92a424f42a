"""Functions that run on Dask workers: plain arguments in, an outcome string out, no web code.

A task opens its own database engine (one per worker process and URL), reports progress with
heartbeats that renew its lease, stops at the next check when the job is cancelled or when
its lease went to another attempt, and stores its results in one guarded transaction, so a
job completes exactly once however often it is attempted.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy import delete, insert, select, update
from sqlalchemy.orm import Session, sessionmaker

from regenlab_core import LogFormatError, ParameterError, TrialSamples
from regenlab_core.analysis import TrialAnalysis, analyze
from regenlab_core.logio import ReadLimits, read_trial
from regenlab_schema import DeviceProfile

from ..blobs import BlobStore
from ..column_cache import ColumnCache
from ..config import Settings
from ..db import make_engine, make_session_factory, session_scope
from ..models import Device, Job, Stride, Trial, TrialStatus
from . import store

OUTCOMES = ("succeeded", "failed", "cancelled", "discarded")
_TEST_DELAY_REPORT_S = 0.1
_factories: dict[tuple[str, str], sessionmaker[Session]] = {}
_factories_lock = threading.Lock()


class _Cancelled(Exception):
    """The job's cancel was requested; the attempt stops here."""


class _LeaseLost(Exception):
    """Another attempt owns the job now; this attempt's work is thrown away."""


def session_factory_for(database_url: str, data_dir: str) -> sessionmaker[Session]:
    """One engine per worker process and database, reused by every task it runs."""
    key = (database_url, data_dir)
    with _factories_lock:
        if key not in _factories:
            settings = Settings.model_construct(database_url=database_url, regenlab_data_dir=Path(data_dir))
            _factories[key] = make_session_factory(make_engine(settings))
        return _factories[key]


def blob_path(data_dir: str | Path, sha256: str) -> Path:
    """Where the content-addressed blob store under the data directory keeps a blob."""
    return BlobStore(Path(data_dir) / "blobs").path(sha256)


class _Attempt:
    """One attempt of one job: its lease token, and the checks made between steps."""

    def __init__(self, factory: sessionmaker[Session], job_id: str, lease_owner: str, lease_s: float) -> None:
        self.factory, self.job_id, self.lease_owner, self.lease_s = factory, job_id, lease_owner, lease_s

    def step(self, progress: float, message: str) -> None:
        if not store.heartbeat(self.factory, self.job_id, self.lease_owner, self.lease_s,
                               progress=progress, message=message):
            if store.is_cancel_requested(self.factory, self.job_id):
                raise _Cancelled()
            raise _LeaseLost()
        if store.is_cancel_requested(self.factory, self.job_id):
            raise _Cancelled()


def run_analysis_job(job_id: str, database_url: str, data_dir: str, lease_owner: str,
                     *, limits: ReadLimits, lease_s: float = 30.0, test_delay_s: float = 0.0) -> str:
    """Analyse the job's trial and store strides, summary and warnings; returns an outcome.

    `limits` are the deployment's (`Settings.read_limits`), for a log the column cache lacks.
    `test_delay_s` stretches the analysing step (with heartbeats and cancel checks every
    0.1 s) so that fault tests can interrupt a job; it is 0 in normal operation."""
    attempt = _Attempt(session_factory_for(database_url, data_dir), job_id, lease_owner, lease_s)
    try:
        attempt.step(5, "reading the log")
        trial_id, sha256, device, filename = _load_trial(attempt)
        samples = trial_samples(data_dir, sha256, device=device, filename=filename, limits=limits)
        attempt.step(60, "analysing strides")
        _test_delay(attempt, test_delay_s)
        analysis = analyze(samples)
        attempt.step(90, "storing results")
        return _store_results(attempt, trial_id, analysis)
    except _Cancelled:
        return "cancelled" if store.finish_cancelled(attempt.factory, job_id, lease_owner) else "discarded"
    except _LeaseLost:
        return "discarded"
    except LogFormatError as error:
        problem = {"code": error.code, "detail": str(error), "where": error.where}
        return _permanent_failure(attempt, problem)
    except ParameterError as error:
        problem = {"code": "invalid_parameter", "detail": str(error), "parameter": error.parameter}
        return _permanent_failure(attempt, problem)


def _permanent_failure(attempt: _Attempt, problem: dict[str, Any]) -> str:
    state = store.fail(attempt.factory, attempt.job_id, attempt.lease_owner, problem, retry=False)
    return "discarded" if state is None else state.value


def trial_samples(data_dir: str | Path, sha256: str, *, device: DeviceProfile | None, filename: str,
                  limits: ReadLimits) -> TrialSamples:
    """The samples of a trial's blob: the columns its upload decoded and validated when the
    column cache holds them, else a parse of the blob (whose columns are then cached)."""
    columns = ColumnCache.in_data_dir(data_dir)
    cached = columns.samples(sha256, device=device, source=filename)
    if cached is not None:
        return cached
    samples = read_trial(blob_path(data_dir, sha256), device=device, name=filename, limits=limits)
    columns.store(sha256, samples, device_is_the_logs=device is None)
    return samples


def _load_trial(attempt: _Attempt) -> tuple[str, str, DeviceProfile | None, str]:
    with attempt.factory() as session:
        trial = session.execute(select(Trial).join(Job, Job.trial_id == Trial.id)
                                .where(Job.id == attempt.job_id)).scalar_one()
        profile = None
        if trial.device_id is not None:
            profile = session.execute(select(Device.profile).where(Device.id == trial.device_id)).scalar_one_or_none()
        device = DeviceProfile.model_validate(profile) if profile is not None else None
        return trial.id, trial.blob_sha256, device, trial.filename


def _test_delay(attempt: _Attempt, delay_s: float) -> None:
    start = time.monotonic()
    while (elapsed := time.monotonic() - start) < delay_s:
        time.sleep(min(_TEST_DELAY_REPORT_S, delay_s - elapsed))
        attempt.step(60 + 29 * min(elapsed / delay_s, 1.0), "analysing strides")


def _store_results(attempt: _Attempt, trial_id: str, analysis: TrialAnalysis) -> str:
    """Replace the trial's strides and complete the job in one transaction, or discard the result."""
    result = analysis.to_dict()
    rows = [{"trial_id": trial_id, "index": record["index"], "record": record} for record in result["strides"]]
    with session_scope(attempt.factory) as session:
        if not store.begin_finish(session, attempt.job_id, attempt.lease_owner):
            owned = False
        else:
            owned = True
            _write_results(session, trial_id, rows, result)
            store.mark_succeeded(session, attempt.job_id)
    if owned:
        return "succeeded"
    if store.is_cancel_requested(attempt.factory, attempt.job_id):
        return "cancelled" if store.finish_cancelled(attempt.factory, attempt.job_id, attempt.lease_owner) \
            else "discarded"
    return "discarded"


def _write_results(session: Session, trial_id: str, rows: list[dict[str, Any]], result: dict[str, Any]) -> None:
    session.execute(delete(Stride).where(Stride.trial_id == trial_id))
    if rows:
        session.execute(insert(Stride), rows)
    session.execute(update(Trial).where(Trial.id == trial_id).values(
        status=TrialStatus.analyzed, n_strides=len(rows), summary=result["summary"],
        warnings=result["warnings"], error=None, results_version=Trial.results_version + 1,
    ))


TASKS: dict[str, Callable[..., str]] = {"analyze_trial": run_analysis_job}
