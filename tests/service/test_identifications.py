"""Identification of a trial's drive as a job, on SQLite and PostgreSQL, with real uploaded logs:
the job's stored result is `identify` on the same log with the profile the trial's analysis
applies, number for number; a log it cannot identify from fails the job with the core's error;
another clinic's trial or identification is 404; adopting makes the device it says it makes."""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.services import Services
from regenlab_core.identify import IdentifyOptions, identification_record, identify
from regenlab_core.logio import read_trial, write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import DeviceProfile
from service_support import Account, TrialLog, make_account, upload

KNEE_FRAME = DeviceProfile(drive={"friction_frame": "knee"})


def _identify(client: TestClient, account: Account, trial_id: str, **body: Any) -> dict[str, Any]:
    response = client.post(f"/api/trials/{trial_id}/identifications", json=body, headers=account.headers)
    assert response.status_code == 202, response.text
    return response.json()


def _run(services: Services, job_id: str) -> str:
    """One attempt of the job, in this process, through the worker's code and the service's storing."""
    claimed = store.claim(services.session_factory, job_id, "identify-test", lease_s=120.0)
    assert claimed is not None
    return run_in_process(services.session_factory, claimed, services.settings)


def _uploaded(client: TestClient, account: Account, content: bytes, **fields: str) -> str:
    accepted = upload(client, account, content, **fields)
    assert accepted.status_code == 202, accepted.text
    return accepted.json()["trial_id"]


def _as_stored(value: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(value))


def test_the_jobs_result_is_identify_on_the_same_log(client: TestClient, services: Services, alice: Account,
                                                      trial_log: TrialLog) -> None:
    trial_id = _uploaded(client, alice, trial_log.content)
    analysis_job = client.get(f"/api/trials/{trial_id}", headers=alice.headers).json()["job_id"]
    queued = _identify(client, alice, trial_id)
    assert queued["state"] == "queued" and queued["result"] is None and queued["leg"] is False
    assert _run(services, queued["id"]) == "succeeded"

    got = client.get(f"/api/identifications/{queued['id']}", headers=alice.headers).json()
    samples = read_trial(trial_log.path)
    expected = _as_stored(identification_record(identify(samples), samples.device))
    assert got["state"] == "succeeded" and got["progress"] == 100.0 and got["error"] is None
    assert got["result"] | {"leg": None} == expected | {"leg": None}  # the API spells the absent leg null
    assert got["result"]["leg"] is None and "leg" not in expected
    assert got["result"]["drive"]["coulomb_friction_nm"] == expected["drive"]["coulomb_friction_nm"]
    torque = got["result"]["torque"]
    assert len(torque["t_s"]) == torque["n_samples"] == got["result"]["samples_used"] > 100
    residual = np.subtract(torque["implied_friction_torque_nm"], torque["modelled_friction_torque_nm"])
    assert np.sqrt(np.mean(residual**2)) == pytest.approx(got["result"]["rms_residual_nm"], rel=1e-9)
    # the job reads the same; the trial's own job is still its analysis
    job = client.get(f"/api/jobs/{queued['id']}", headers=alice.headers).json()
    assert job["kind"] == "identify" and job["result"] == expected
    assert client.get(f"/api/trials/{trial_id}", headers=alice.headers).json()["job_id"] == analysis_job


def test_the_trials_device_is_the_profile_identified_against(client: TestClient, services: Services,
                                                              alice: Account, trial_log: TrialLog) -> None:
    device = client.post("/api/devices", json={"name": "ECT knee-frame", "profile": KNEE_FRAME.model_dump()},
                         headers=alice.headers).json()
    trial_id = _uploaded(client, alice, trial_log.content, device_id=device["id"])
    queued = _identify(client, alice, trial_id)
    assert _run(services, queued["id"]) == "succeeded"
    result = client.get(f"/api/identifications/{queued['id']}", headers=alice.headers).json()["result"]
    samples = read_trial(trial_log.path, device=KNEE_FRAME)
    expected = _as_stored(identification_record(identify(samples), KNEE_FRAME))
    assert result["friction_frame"] == "knee" == result["device"]["drive"]["friction_frame"]
    assert result["estimates"] == expected["estimates"] and result["ci95"] == expected["ci95"]
    assert result["device"] == expected["device"]
    assert result["profile"] == KNEE_FRAME.model_dump(mode="json") == expected["profile"]


def test_adopting_makes_a_device_with_the_identified_values(client: TestClient, services: Services,
                                                            alice: Account, trial_log: TrialLog) -> None:
    source = client.post("/api/devices", json={"name": "Left ECT"}, headers=alice.headers).json()
    trial_id = _uploaded(client, alice, trial_log.content, device_id=source["id"])
    queued = _identify(client, alice, trial_id)
    early = client.post(f"/api/identifications/{queued['id']}/adopt", headers=alice.headers)
    assert early.status_code == 409 and early.json()["code"] == "identification_not_succeeded"
    assert _run(services, queued["id"]) == "succeeded"
    result = client.get(f"/api/identifications/{queued['id']}", headers=alice.headers).json()["result"]

    adopted = client.post(f"/api/identifications/{queued['id']}/adopt", headers=alice.headers)
    assert adopted.status_code == 201, adopted.text
    device = adopted.json()
    assert device["name"] == "Left ECT (identified from walk.mcap)" and device["id"] != source["id"]
    profile = DeviceProfile.read_stored(device["profile"])
    before = DeviceProfile.read_stored(source["profile"])
    for name, value in result["estimates"].items():
        assert getattr(profile.drive, name) == max(value, 0.0) != getattr(before.drive, name)
    assert profile.leg == before.leg  # not identified: the profile's leg stays
    assert profile.model_copy(update={"drive": before.drive}) == before  # nothing else changed
    provenance = device["provenance"]
    assert provenance["identification_id"] == queued["id"] and provenance["trial_id"] == trial_id
    assert provenance["source_device_id"] == source["id"] and provenance["source_device_name"] == "Left ECT"
    assert provenance["adopted_by"] == alice.user_id and provenance["identified_leg"] is False
    assert client.get(f"/api/devices/{device['id']}", headers=alice.headers).json() == device
    assert client.get(f"/api/identifications/{queued['id']}", headers=alice.headers).json()[
        "adopted_device_id"] == device["id"]
    again = client.post(f"/api/identifications/{queued['id']}/adopt", headers=alice.headers)
    assert again.status_code == 409 and again.json()["device_id"] == device["id"]
    assert len(client.get("/api/devices", headers=alice.headers).json()) == 2
    assert client.get(f"/api/devices/{source['id']}", headers=alice.headers).json() == source  # left as it was


def test_a_researcher_may_identify_but_not_adopt(client: TestClient, services: Services, alice: Account,
                                                 trial_log: TrialLog) -> None:
    researcher = make_account(services, clinic="North Clinic", email="rita@north.example", role="researcher")
    trial_id = _uploaded(client, alice, trial_log.content)
    queued = _identify(client, researcher, trial_id)
    assert _run(services, queued["id"]) == "succeeded"
    refused = client.post(f"/api/identifications/{queued['id']}/adopt", headers=researcher.headers)
    assert refused.status_code == 403 and refused.json()["permission"] == "manage_devices"
    assert client.get("/api/devices", headers=alice.headers).json() == []


def test_another_clinics_trial_and_identification_are_404(client: TestClient, services: Services, alice: Account,
                                                          bob: Account, trial_log: TrialLog) -> None:
    trial_id = _uploaded(client, alice, trial_log.content)
    queued = _identify(client, alice, trial_id)
    assert _run(services, queued["id"]) == "succeeded"
    for response in (
        client.post(f"/api/trials/{trial_id}/identifications", json={}, headers=bob.headers),
        client.get(f"/api/identifications/{queued['id']}", headers=bob.headers),
        client.post(f"/api/identifications/{queued['id']}/adopt", headers=bob.headers),
        client.get("/api/identifications/0123456789abcdef0123456789abcdef", headers=alice.headers),
    ):
        assert response.status_code == 404, response.text
        assert response.headers["content-type"].startswith("application/problem+json")
    analysis_job = client.get(f"/api/trials/{trial_id}", headers=alice.headers).json()["job_id"]
    assert client.get(f"/api/identifications/{analysis_job}", headers=alice.headers).status_code == 404
    assert client.get("/api/devices", headers=bob.headers).json() == []


def test_a_passive_log_with_the_leg_fails_with_the_cores_reason(client: TestClient, services: Services,
                                                                alice: Account, trial_log: TrialLog) -> None:
    trial_id = _uploaded(client, alice, trial_log.content)
    queued = _identify(client, alice, trial_id, leg=True)
    assert queued["leg"] is True
    assert _run(services, queued["id"]) == "failed"
    got = client.get(f"/api/identifications/{queued['id']}", headers=alice.headers).json()
    with pytest.raises(Exception) as raised:
        identify(read_trial(trial_log.path), options=IdentifyOptions(identify_leg=True))
    assert got["state"] == "failed" and got["result"] is None
    assert got["error"]["code"] == "invalid_parameter" and got["error"]["detail"] == str(raised.value)
    assert "inertia_about_knee_kg_m2" in got["error"]["where"]["parameter"]
    assert "keep the leg known (no --leg)" in got["error"]["detail"]
    adopt = client.post(f"/api/identifications/{queued['id']}/adopt", headers=alice.headers)
    assert adopt.status_code == 409


def test_a_log_without_swings_fails_naming_what_is_missing(client: TestClient, services: Services,
                                                           alice: Account) -> None:
    """A log of standing: the load never drops below F0, so there is no toe-off and no swing."""
    samples = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=3, switch_every=3, seed=4)).samples
    samples.signals["axial_force_n"] = np.full(len(samples), 700.0)
    buffer = io.BytesIO()
    write_mcap(buffer, samples)
    trial_id = _uploaded(client, alice, buffer.getvalue(), filename="standing.mcap")
    queued = _identify(client, alice, trial_id)
    assert _run(services, queued["id"]) == "failed"
    error = client.get(f"/api/identifications/{queued['id']}", headers=alice.headers).json()["error"]
    assert error["code"] == "no_swing" and "no swing phase" in error["detail"]
    assert error["where"]["channel"] == "axial_force_n"
