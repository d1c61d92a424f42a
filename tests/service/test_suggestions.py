"""Suggestions as jobs, on SQLite and PostgreSQL, with real uploaded logs: the stored record is
the core's `suggestion_record` on the same input, number for number; it makes a draft revision
of the suggested set (fitted within the clinical ranges), audited, whose parent is the revision it was set beside; the
progress names the phase, the stride or speed and the shooting residual; another clinic's patient
or suggestion is 404; bad input is a 422 naming the field and stores nothing."""

from __future__ import annotations

import io
import json
import math
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.models import AuditEvent, Job, Trial
from regenlab_api.services import Services
from regenlab_api.trial_store import trial_ref, trial_store
from regenlab_core.analysis import analyze
from regenlab_core import TrialSamples
from regenlab_core.logio import read_trial, write_mcap
from regenlab_core.optimal.suggest import EXTENSION_FIELDS
from regenlab_core.optimal.suggestion import recorded_cases, reference_cases, suggestion_record
from regenlab_core.predict import prediction_basis
from regenlab_schema import ControllerParams, DeviceProfile
from regenlab_schema.control import clinical_range
from regenlab_schema.jobs import SuggestParams
from regenlab_worker.kinds import LocalContext, suggest
from regenlab_worker.storage import limits_params
from service_support import Account, TrialLog, analyze_into_db, make_account, upload

SPEEDS_M_S = [0.8, 1.0, 1.2]
TUNED = {"flexion_gamma1_nms_rad_per_m_s": 1.17}


def _patient(client: TestClient, account: Account, code: str = "P-1") -> str:
    response = client.post("/api/patients", json={"code": code, "body_mass_kg": 85, "side": "right"},
                           headers=account.headers)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def _revision(client: TestClient, account: Account, patient_id: str) -> dict[str, Any]:
    response = client.post(f"/api/patients/{patient_id}/parameter-sets",
                           json={"label": "tuned", "parameters": TUNED}, headers=account.headers)
    assert response.status_code == 201, response.text
    return response.json()


def _start(client: TestClient, account: Account, patient_id: str, **body: Any) -> dict[str, Any]:
    response = client.post(f"/api/patients/{patient_id}/suggestions", json=body, headers=account.headers)
    assert response.status_code == 202, response.text
    return response.json()


def _run(services: Services, job_id: str) -> str:
    claimed = store.claim(services.session_factory, job_id, "suggest-test", lease_s=300.0)
    assert claimed is not None
    return run_in_process(services.session_factory, claimed, services.settings)


def _as_stored(value: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(value))


def _analysed_trial(client: TestClient, services: Services, account: Account, log: TrialLog, patient_id: str) -> str:
    accepted = upload(client, account, log.content, filename=log.path.name, patient_id=patient_id)
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    analyze_into_db(services, trial_id)
    return trial_id


def _job_count(services: Services) -> int:
    with services.session_factory() as session:
        return session.scalar(select(func.count()).select_from(Job)) or 0


def test_a_reference_suggestion_stores_the_cores_record_and_a_draft_revision(
        client: TestClient, services: Services, alice: Account) -> None:
    patient_id = _patient(client, alice)
    parent = _revision(client, alice, patient_id)
    queued = _start(client, alice, patient_id, speeds_m_s=SPEEDS_M_S)
    assert queued["state"] == "queued" and queued["result"] is None and queued["parent_revision_id"] == parent["id"]
    assert queued["speeds_m_s"] == SPEEDS_M_S and queued["trial_ids"] == []
    assert _run(services, queued["id"]) == "succeeded"

    got = client.get(f"/api/suggestions/{queued['id']}", headers=alice.headers).json()
    assert got["state"] == "succeeded" and got["progress"] == 100.0 and got["error"] is None
    current = ControllerParams(**TUNED)
    expected = _as_stored(suggestion_record(reference_cases(SPEEDS_M_S), DeviceProfile(), current))
    result = got["result"]
    assert {k: v for k, v in result.items() if k != "revision_id"} == expected
    assert result["parameters"]["current"] == current.model_dump()
    assert [row["case"] for row in result["figures"]] == ["0.8 m/s", "1 m/s", "1.2 m/s"]
    assert result["cases_solved"] == 3 and result["cases_failed"] == []
    assert all(phase["boundary_error"] <= 1e-4 for case in result["optima"] for phase in case["phases"])

    revision = client.get(f"/api/parameter-sets/{result['revision_id']}", headers=alice.headers).json()
    assert revision["status"] == "draft" and revision["parent_id"] == parent["id"]
    assert revision["revision"] == parent["revision"] + 1 and revision["author"]["id"] == alice.user_id
    assert revision["parameters"] == result["parameters"]["suggested"]
    for name, value in revision["parameters"].items():
        assert value in clinical_range(name)
    fitted = result["parameters"]["fitted"]
    constrained = {item["name"]: item for item in result["constrained"]}
    assert constrained, "on the reference gait the unconstrained fit leaves (5.9)'s clinical ranges"
    for name, value in fitted.items():
        if name in constrained:  # outside its range as fitted, inside as suggested, and said so
            assert value not in clinical_range(name) and constrained[name]["fitted"] == value
            assert constrained[name]["suggested"] == revision["parameters"][name]
            assert constrained[name]["clinical_range"] == [clinical_range(name).low, clinical_range(name).high]
            assert name in revision["comment"]
        elif name not in EXTENSION_FIELDS:  # only (5.9) is refitted within the ranges
            assert revision["parameters"][name] == value
    with services.session_factory() as session:
        events = session.scalars(select(AuditEvent).where(AuditEvent.object_id == result["revision_id"])).all()
    assert [(event.action, event.actor_id) for event in events] == [("parameter_set.suggest", alice.user_id)]

    second = _start(client, alice, patient_id, speeds_m_s=[1.0])
    listed = client.get(f"/api/patients/{patient_id}/suggestions", headers=alice.headers).json()
    assert [item["id"] for item in listed] == [second["id"], queued["id"]]
    assert listed[0]["parent_revision_id"] == result["revision_id"]  # the draft is now the newest revision


def test_a_suggestion_on_recorded_strides_is_the_cores_on_the_same_log(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog) -> None:
    patient_id = _patient(client, alice)
    trial_id = _analysed_trial(client, services, alice, trial_log, patient_id)
    queued = _start(client, alice, patient_id, trial_ids=[trial_id])
    assert queued["parent_revision_id"] is None
    assert _run(services, queued["id"]) == "succeeded"
    result = client.get(f"/api/suggestions/{queued['id']}", headers=alice.headers).json()["result"]

    samples = read_trial(trial_log.path)
    strides = [stride.to_dict() for stride in analyze(samples).strides]
    basis = prediction_basis({"t_s": samples.t_s, **samples.signals}, strides, samples.device)
    cases, refused = recorded_cases(basis, "walk.mcap")
    expected = _as_stored(suggestion_record(cases, samples.device, ControllerParams(), basis=basis, refused=refused))
    assert {k: v for k, v in result.items() if k != "revision_id"} == expected
    assert result["source"] == "trials" and result["figures"][0]["n_strides"] == len(strides) == 6
    assert result["cases_solved"] + len(result["cases_failed"]) == 6
    figures = result["figures"][0]
    for label in ("suggested", "current", "baseline"):
        row = figures[label]
        assert row["swing_electrical_j"] == pytest.approx(row["swing_flexion_electrical_j"]
                                                          + row["swing_extension_electrical_j"], rel=1e-12)
        assert math.radians(40) < row["peak_flexion_rad"] < math.radians(90)
    trace = result["optima"][0]["phases"][0]
    assert trace["phase"] == "swing_flexion" and len(trace["t_s"]) == len(trace["nominal_knee_angle_rad"])
    # the nominal motion of a recorded stride is the recorded one: it starts where the optimum starts
    assert trace["nominal_knee_angle_rad"][0] == pytest.approx(trace["knee_angle_rad"][0], abs=1e-12)


def test_progress_names_the_phase_the_case_and_the_shooting_residual(services: Services, alice: Account,
                                                                     trial_log: TrialLog, client: TestClient) -> None:
    patient_id = _patient(client, alice)
    trial_id = _analysed_trial(client, services, alice, trial_log, patient_id)
    with services.session_factory() as session:
        ref = trial_ref(session, session.get(Trial, trial_id))
    context = LocalContext(trial_store(services.settings))
    suggest(SuggestParams(trials=[ref], limits=limits_params(services.settings.read_limits)), context)
    percents = [percent for percent, _ in context.reported]
    messages = [message for _, message in context.reported]
    assert percents == sorted(percents) and 0.0 <= percents[0] and percents[-1] <= 100.0
    assert messages[0] == "reading and analysing walk.mcap"
    solving = [m for m in messages if "shooting residual" in m or "not converged" in m]
    assert len(solving) >= 6  # at least one phase of each of 6 strides
    assert solving[0].startswith("swing flexion of walk.mcap stride 0 (1 of 12): shooting residual ")
    assert float(solving[0].rsplit(" ", 1)[1]) <= 1e-4
    assert any(m.startswith("swing extension of walk.mcap stride ") for m in solving)

    reference = LocalContext(trial_store(services.settings))
    suggest(SuggestParams(speeds_m_s=[1.0], limits=limits_params(services.settings.read_limits)), reference)
    assert [m.split(":")[0] for _, m in reference.reported[:2]] == ["swing flexion of 1 m/s (1 of 2)",
                                                                    "swing extension of 1 m/s (2 of 2)"]
    assert reference.reported[1][0] == pytest.approx(85.0)


def test_another_clinics_patient_or_suggestion_is_unknown(client: TestClient, services: Services, alice: Account,
                                                          bob: Account) -> None:
    patient_id = _patient(client, alice)
    queued = _start(client, alice, patient_id, speeds_m_s=[1.0])
    before = _job_count(services)
    refused = client.post(f"/api/patients/{patient_id}/suggestions", json={"speeds_m_s": [1.0]}, headers=bob.headers)
    assert refused.status_code == 404
    assert client.get(f"/api/patients/{patient_id}/suggestions", headers=bob.headers).status_code == 404
    assert client.get(f"/api/suggestions/{queued['id']}", headers=bob.headers).status_code == 404
    assert client.get("/api/suggestions/nope", headers=alice.headers).status_code == 404
    assert _job_count(services) == before
    # a patient's suggestions go with the patient
    assert client.delete(f"/api/patients/{patient_id}", headers=alice.headers).status_code == 204
    assert client.get(f"/api/suggestions/{queued['id']}", headers=alice.headers).status_code == 404
    assert _job_count(services) == before - 1


@pytest.mark.parametrize(("body", "field"), [
    ({}, "trial_ids"),
    ({"speeds_m_s": [1.0], "trial_ids": ["x"]}, "speeds_m_s"),
    ({"speeds_m_s": [2.0]}, "speeds_m_s.0"),
    ({"speeds_m_s": [1.0, 1.0]}, "speeds_m_s"),
    ({"speeds_m_s": [0.7, 0.8, 0.9, 1.0, 1.1, 1.2]}, "speeds_m_s"),
    ({"speeds_m_s": [1.0], "weights": 1}, "weights"),
    ({"trial_ids": ["no-such-trial"]}, "trial_ids.0"),
])
def test_bad_input_is_a_422_naming_the_field_and_stores_nothing(client: TestClient, services: Services,
                                                                 alice: Account, body: dict[str, Any],
                                                                 field: str) -> None:
    patient_id = _patient(client, alice)
    before = _job_count(services)
    response = client.post(f"/api/patients/{patient_id}/suggestions", json=body, headers=alice.headers)
    assert response.status_code == 422, response.text
    problem = response.json()
    named = problem.get("field") or problem["errors"][0]["field"]
    assert named == field and field.split(".")[0] in problem["detail"]
    assert _job_count(services) == before


def test_a_trial_must_be_the_patients_and_analysed(client: TestClient, services: Services, alice: Account,
                                                   trial_log: TrialLog, other_trial_log: TrialLog) -> None:
    patient_id, other = _patient(client, alice), _patient(client, alice, "P-2")
    theirs = _analysed_trial(client, services, alice, trial_log, other)
    unanalysed = upload(client, alice, other_trial_log.content, filename="walk-fast.mcap",
                        patient_id=patient_id).json()["trial_id"]
    before = _job_count(services)
    response = client.post(f"/api/patients/{patient_id}/suggestions", json={"trial_ids": [theirs]},
                           headers=alice.headers)
    assert response.status_code == 422 and response.json()["field"] == "trial_ids.0"
    assert "P-1" in response.json()["detail"]
    response = client.post(f"/api/patients/{patient_id}/suggestions", json={"trial_ids": [unanalysed]},
                           headers=alice.headers)
    assert response.status_code == 422 and response.json()["code"] == "trial_not_analyzed"
    assert response.json()["field"] == "trial_ids.0"
    assert _job_count(services) == before


def _standing_log() -> bytes:
    """Five seconds of standing still at 500 Hz: a log that analyses to no stride."""
    t = np.arange(0.0, 5.0, 1 / 500)
    rng = np.random.default_rng(3)
    signals = {name: np.zeros_like(t) for name in ("knee_angle_rad", "knee_velocity_rad_s", "shank_angle_rad",
                                                   "shank_velocity_rad_s", "motor_current_a")}
    signals |= {"axial_force_n": 450.0 + 15.0 * rng.standard_normal(t.shape), "battery_current_a": np.full_like(t, 0.1),
                "battery_voltage_v": np.full_like(t, 24.0)}
    buffer = io.BytesIO()
    write_mcap(buffer, TrialSamples(t_s=t, signals=signals))
    return buffer.getvalue()


def test_a_trial_without_a_complete_stride_is_refused_naming_it(client: TestClient, services: Services,
                                                                 alice: Account) -> None:
    patient_id = _patient(client, alice)
    accepted = upload(client, alice, _standing_log(), filename="standing.mcap", patient_id=patient_id)
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    assert analyze_into_db(services, trial_id).strides == ()
    before = _job_count(services)
    response = client.post(f"/api/patients/{patient_id}/suggestions", json={"trial_ids": [trial_id]},
                           headers=alice.headers)
    assert response.status_code == 422 and response.json()["code"] == "no_strides"
    assert response.json()["field"] == "trial_ids.0" and "standing.mcap" in response.json()["detail"]
    assert _job_count(services) == before


def test_a_researcher_may_read_suggestions_but_not_start_one(client: TestClient, services: Services,
                                                             alice: Account) -> None:
    researcher = make_account(services, clinic="North Clinic", email="rita@north.example", role="researcher")
    patient_id = _patient(client, alice)
    refused = client.post(f"/api/patients/{patient_id}/suggestions", json={"speeds_m_s": [1.0]},
                          headers=researcher.headers)
    assert refused.status_code == 403 and "save_revisions" in refused.text
    queued = _start(client, alice, patient_id, speeds_m_s=[1.0])
    assert client.get(f"/api/suggestions/{queued['id']}", headers=researcher.headers).json()["id"] == queued["id"]
