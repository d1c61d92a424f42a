"""Patients and devices: CRUD within the clinic, validation naming the field."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from regenlab_schema import DeviceProfile

from service_support import Account, TrialLog, upload


def _patient(client: TestClient, account: Account, **overrides: object) -> dict:
    body = {"code": "KN-0001", "body_mass_kg": 82.5, "side": "left", **overrides}
    response = client.post("/api/patients", json=body, headers=account.headers)
    assert response.status_code == 201, response.text
    return response.json()


def test_patient_crud(client: TestClient, alice: Account) -> None:
    created = _patient(client, alice)
    assert set(created) == {"id", "code", "body_mass_kg", "side", "created_at"}
    assert (created["code"], created["body_mass_kg"], created["side"]) == ("KN-0001", 82.5, "left")
    assert created["created_at"].endswith(("Z", "+00:00"))
    second = _patient(client, alice, code="KN-0000", side="right")
    listed = client.get("/api/patients", headers=alice.headers).json()
    assert [patient["code"] for patient in listed] == ["KN-0000", "KN-0001"]
    url = f"/api/patients/{created['id']}"
    assert client.get(url, headers=alice.headers).json() == created
    patched = client.patch(url, json={"body_mass_kg": 79.0}, headers=alice.headers).json()
    assert (patched["code"], patched["body_mass_kg"], patched["side"]) == ("KN-0001", 79.0, "left")
    assert client.delete(url, headers=alice.headers).status_code == 204
    assert client.get(url, headers=alice.headers).status_code == 404
    assert [patient["id"] for patient in client.get("/api/patients", headers=alice.headers).json()] == [second["id"]]


def test_patient_codes_are_unique_within_a_clinic_only(client: TestClient, alice: Account, bob: Account) -> None:
    first = _patient(client, alice)
    again = client.post("/api/patients", json={"code": "KN-0001", "body_mass_kg": 60, "side": "right"},
                        headers=alice.headers)
    assert again.status_code == 409 and again.json()["field"] == "code" and "KN-0001" in again.json()["detail"]
    _patient(client, bob)  # the same code in another clinic is another patient
    other = _patient(client, alice, code="KN-0002")
    clash = client.patch(f"/api/patients/{other['id']}", json={"code": first["code"]}, headers=alice.headers)
    assert clash.status_code == 409


def test_patient_validation_names_the_field(client: TestClient, alice: Account) -> None:
    cases = [({"code": "X", "body_mass_kg": 0, "side": "left"}, "body_mass_kg"),
             ({"code": "X", "body_mass_kg": 70, "side": "up"}, "side"),
             ({"code": "bad code!", "body_mass_kg": 70, "side": "left"}, "code"),
             ({"code": "X", "body_mass_kg": 70, "side": "left", "name": "Jane Doe"}, "name"),
             ({"body_mass_kg": 70, "side": "left"}, "code")]
    for body, field in cases:
        response = client.post("/api/patients", json=body, headers=alice.headers)
        assert response.status_code == 422, body
        problem = response.json()
        assert problem["code"] == "invalid_request" and problem["detail"].startswith(f"{field}:")
        assert [error["field"] for error in problem["errors"]] == [field]


def test_deleting_a_patient_keeps_their_trials(client: TestClient, alice: Account, trial_log: TrialLog) -> None:
    patient = _patient(client, alice)
    trial_id = upload(client, alice, trial_log.content, patient_id=patient["id"]).json()["trial_id"]
    assert client.get(f"/api/trials/{trial_id}", headers=alice.headers).json()["patient_id"] == patient["id"]
    client.delete(f"/api/patients/{patient['id']}", headers=alice.headers)
    assert client.get(f"/api/trials/{trial_id}", headers=alice.headers).json()["patient_id"] is None


def test_device_crud_with_default_and_custom_profiles(client: TestClient, alice: Account) -> None:
    response = client.post("/api/devices", json={"name": "ECT knee #1"}, headers=alice.headers)
    assert response.status_code == 201
    device = response.json()
    assert device["profile"] == DeviceProfile().model_dump(mode="json")
    assert device["profile"]["drive"]["torque_constant_nm_per_a"] == 0.0105  # Table 5.2
    custom = DeviceProfile(patient_body_mass_kg=72.0).model_dump(mode="json")
    url = f"/api/devices/{device['id']}"
    patched = client.patch(url, json={"name": "ECT knee #1 (refit)", "profile": custom}, headers=alice.headers).json()
    assert patched["name"] == "ECT knee #1 (refit)" and patched["profile"]["patient_body_mass_kg"] == 72.0
    assert client.get(url, headers=alice.headers).json() == patched
    assert [d["id"] for d in client.get("/api/devices", headers=alice.headers).json()] == [device["id"]]
    assert client.delete(url, headers=alice.headers).status_code == 204
    assert client.get(url, headers=alice.headers).status_code == 404


def test_device_profile_validation_names_the_nested_field(client: TestClient, alice: Account) -> None:
    bad = {"name": "k", "profile": {"drive": {"torque_constant_nm_per_a": -1}}}
    problem = client.post("/api/devices", json=bad, headers=alice.headers).json()
    assert problem["status"] == 422 and problem["detail"].startswith("profile.drive.torque_constant_nm_per_a:")
    unknown = {"name": "k", "profile": {"drive": {"gear": 3}}}
    assert client.post("/api/devices", json=unknown, headers=alice.headers).json()["errors"][0]["field"] == \
        "profile.drive.gear"
    empty_name = client.post("/api/devices", json={"name": ""}, headers=alice.headers).json()
    assert empty_name["errors"][0]["field"] == "name"


@pytest.mark.parametrize("method", ["POST", "PATCH"])
def test_device_with_a_com_distance_of_1e200_is_a_422_naming_value_and_range(
        client: TestClient, alice: Account, method: str) -> None:
    # m·l² of it overflowed in the LegParams validator: an OverflowError pydantic let through, a 500
    body = {"name": "k", "profile": {"leg": {"com_distance_m": 1e200}}}
    url = "/api/devices"
    if method == "PATCH":
        url += "/" + client.post(url, json={"name": "k"}, headers=alice.headers).json()["id"]
    response = client.request(method, url, json=body, headers=alice.headers)
    assert response.status_code == 422
    assert response.json()["errors"] == [{"field": "profile.leg.com_distance_m",
                                          "message": "1e+200 is outside the allowed range (0, 1] m"}]
