"""The decoded-column cache: an upload's validation parse is the only parse of its log.

The analysis job reads the columns the upload stored (and its results equal those of a fresh
parse); an entry that is incomplete or damaged is never read, the blob is parsed instead.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from regenlab_worker import column_cache
from regenlab_worker.column_cache import ColumnCache
from regenlab_worker.storage import TrialStore
from regenlab_api.db import session_scope
from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.models import Job, Stride, Trial
from regenlab_api.services import Services
from regenlab_core import TrialSamples
from regenlab_core.analysis import analyze
from regenlab_core.logio import read_trial
from regenlab_schema import DeviceProfile
from regenlab_schema.layouts import OLD_NMS_RAD

from service_support import Account, TrialLog, upload

CUSTOM = DeviceProfile.model_validate({"drive": {"torque_constant_nm_per_a": 0.0125}})


def _cache(services: Services) -> ColumnCache:
    return ColumnCache.in_data_dir(services.settings.regenlab_data_dir)


def _sha256(log: TrialLog) -> str:
    return hashlib.sha256(log.content).hexdigest()


def assert_same_samples(got: TrialSamples, want: TrialSamples) -> None:
    assert np.array_equal(got.t_s, want.t_s) and got.t_s.dtype == want.t_s.dtype
    assert list(got.signals) == list(want.signals)
    for name, values in want.signals.items():
        assert got[name].dtype == values.dtype, name
        assert np.array_equal(got[name], values), name
    assert (got.device, got.source, got.warnings) == (want.device, want.source, want.warnings)


def _run_job(services: Services, job_id: str) -> str:
    """What a worker does with the job, and the service with its outcome, in this process."""
    [claimed] = store.claim_next(services.session_factory, "test-dispatcher", 30.0, limit=1)
    assert claimed.id == job_id
    return run_in_process(services.session_factory, claimed, services.settings)


def _stored(services: Services, trial_id: str) -> dict[str, Any]:
    with session_scope(services.session_factory) as session:
        trial = session.get(Trial, trial_id)
        records = session.scalars(select(Stride.record).where(Stride.trial_id == trial_id).order_by(Stride.index))
        return {"strides": list(records), "summary": trial.summary, "warnings": trial.warnings}


def _fresh(log: TrialLog, device: DeviceProfile | None = None) -> dict[str, Any]:
    return analyze(read_trial(log.path, device=device, name="walk.mcap")).to_dict()


@pytest.fixture
def no_parsing(monkeypatch: pytest.MonkeyPatch) -> None:
    """The job may not parse the log: it must find the upload's columns."""
    def refuse(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the job parsed the log although its upload's columns were cached")

    monkeypatch.setattr(TrialStore, "_read", refuse)  # the store's one way to read a blob


def test_an_upload_stores_every_decoded_column_text_included(client: TestClient, services: Services, alice: Account,
                                                             trial_log: TrialLog) -> None:
    upload(client, alice, trial_log.content)
    cached = _cache(services).samples(_sha256(trial_log), device=None, source="walk.mcap")
    assert cached is not None
    fresh = read_trial(trial_log.path, name="walk.mcap")
    assert {"controller", "gait_phase"} <= set(fresh.signals)
    assert_same_samples(cached, fresh)
    assert not list(_cache(services).root.glob(".building-*"))


def test_the_job_reads_the_uploads_columns_and_equals_a_fresh_parse(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog, no_parsing: None) -> None:
    body = upload(client, alice, trial_log.content).json()
    assert _run_job(services, body["job_id"]) == "succeeded"
    assert _stored(services, body["trial_id"]) == _fresh(trial_log)


def test_a_device_override_is_applied_to_the_cached_columns(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog, no_parsing: None) -> None:
    device = client.post("/api/devices", json={"name": "refit", "profile": CUSTOM.model_dump(mode="json")},
                         headers=alice.headers).json()
    body = upload(client, alice, trial_log.content, device_id=device["id"]).json()
    sha256 = _sha256(trial_log)
    assert _cache(services).log_device(sha256) is None  # read with the override: the log's own record unread
    assert _run_job(services, body["job_id"]) == "succeeded"
    stored = _stored(services, body["trial_id"])
    assert stored == _fresh(trial_log, CUSTOM) and stored != _fresh(trial_log)
    series = client.get(f"/api/trials/{body['trial_id']}/timeseries", params={"fields": "electrical_power_w"},
                        headers=alice.headers)
    assert series.status_code == 200
    upload(client, alice, trial_log.content)  # the same bytes without a device: the entry learns the log's own
    assert _cache(services).log_device(sha256) == read_trial(trial_log.path).device


def test_a_write_that_fails_midway_leaves_no_entry_and_the_job_parses(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog,
        monkeypatch: pytest.MonkeyPatch) -> None:
    real_save, saved = column_cache._save, []

    def crash_after_three(path: Path, values: np.ndarray) -> None:
        if len(saved) == 3:
            raise OSError(28, "No space left on device")
        saved.append(path)
        real_save(path, values)

    monkeypatch.setattr(column_cache, "_save", crash_after_three)
    body = upload(client, alice, trial_log.content)
    assert body.status_code == 202  # the upload does not depend on the cache
    cache = _cache(services)
    assert not cache.directory(_sha256(trial_log)).exists() and not list(cache.root.glob(".building-*"))
    monkeypatch.setattr(column_cache, "_save", real_save)
    assert _run_job(services, body.json()["job_id"]) == "succeeded"
    assert _stored(services, body.json()["trial_id"]) == _fresh(trial_log)
    assert cache.samples(_sha256(trial_log), device=None, source="walk.mcap") is not None  # rebuilt by the job


@pytest.mark.parametrize("damage", ["no manifest", "truncated column", "codes out of range", "other format"])
def test_an_incomplete_or_damaged_entry_is_never_read(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog, damage: str) -> None:
    body = upload(client, alice, trial_log.content).json()
    directory = _cache(services).directory(_sha256(trial_log))
    if damage == "no manifest":
        (directory / column_cache.MANIFEST).unlink()
    elif damage == "truncated column":
        column = directory / "knee_angle_rad.npy"
        column.write_bytes(column.read_bytes()[:1000])
    elif damage == "codes out of range":
        np.save(directory / column_cache.TEXT_DIR / "controller.npy",
                np.full(len(read_trial(trial_log.path)), 99, dtype=np.int32))
    else:
        manifest = directory / column_cache.MANIFEST
        manifest.write_text(manifest.read_text().replace('"format": 1', '"format": 0'))
    assert _cache(services).samples(_sha256(trial_log), device=None, source="walk.mcap") is None
    assert _run_job(services, body["job_id"]) == "succeeded"
    assert _stored(services, body["trial_id"]) == _fresh(trial_log)


def test_an_entry_whose_profile_has_layout_version_1_is_still_read(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog, no_parsing: None) -> None:
    """An entry written before the profile's version 2 holds its device.json in layout 1: the job
    still uses the entry, with the same profile, and gets what a fresh parse gets."""
    body = upload(client, alice, trial_log.content).json()
    sha256 = _sha256(trial_log)
    own = read_trial(trial_log.path).device
    layout_1 = own.model_dump(mode="json") | {"schema_version": 1}
    layout_1["drive"] = {name.replace("_nms_rad", f"_{OLD_NMS_RAD}"): value
                         for name, value in layout_1["drive"].items()}
    device_json = _cache(services).directory(sha256) / column_cache.DEVICE
    device_json.write_text(json.dumps(layout_1), encoding="utf-8")
    assert f"viscous_friction_{OLD_NMS_RAD}" in device_json.read_text()
    assert _cache(services).log_device(sha256) == own
    assert _run_job(services, body["job_id"]) == "succeeded"
    assert _stored(services, body["trial_id"]) == _fresh(trial_log)


def test_an_entry_whose_profile_is_layout_2_or_version_less_keeps_the_old_defaults(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog) -> None:
    """A device.json of layout 2 (or of no version) omitting the friction frame and the leg's I and
    l stood for the defaults of then: friction at the knee, I = l = 0.25."""
    upload(client, alice, trial_log.content)
    sha256 = _sha256(trial_log)
    device_json = _cache(services).directory(sha256) / column_cache.DEVICE
    for document in ({"schema_version": 2, "patient_body_mass_kg": 78.0}, {"patient_body_mass_kg": 78.0}):
        device_json.write_text(json.dumps(document), encoding="utf-8")
        read = _cache(services).log_device(sha256)
        assert read is not None and read.drive.friction_frame == "knee" and read.patient_body_mass_kg == 78.0
        assert (read.leg.inertia_about_knee_kg_m2, read.leg.com_distance_m) == (0.25, 0.25)
    device_json.write_text(json.dumps({"schema_version": 3, "patient_body_mass_kg": 78.0}), encoding="utf-8")
    assert _cache(services).log_device(sha256) == DeviceProfile(patient_body_mass_kg=78.0)


def test_storing_again_keeps_the_one_entry(services: Services, trial_log: TrialLog) -> None:
    cache, samples, sha256 = _cache(services), read_trial(trial_log.path, name="walk.mcap"), _sha256(trial_log)
    assert cache.store(sha256, samples, device_is_the_logs=True)
    manifest = cache.directory(sha256) / column_cache.MANIFEST
    written = manifest.stat().st_mtime_ns
    assert cache.store(sha256, samples, device_is_the_logs=True)
    assert manifest.stat().st_mtime_ns == written and [p.name for p in cache.root.iterdir()] == [sha256]
    with session_scope(services.session_factory) as session:
        assert session.scalar(select(Job.id)) is None  # nothing else was touched
