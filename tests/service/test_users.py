"""A clinic admin manages the clinic's accounts: create, change role, deactivate, reset password."""

from __future__ import annotations

from fastapi.testclient import TestClient

from regenlab_api.services import Services
from service_support import Account, make_account


def _admin(services: Services) -> Account:
    return make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")


def _token(client: TestClient, email: str, password: str) -> dict[str, str]:
    response = client.post("/api/auth/token", data={"username": email, "password": password})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


def test_an_admin_creates_an_account_that_can_log_in_with_its_role(client: TestClient, services: Services) -> None:
    admin = _admin(services)
    created = client.post("/api/users", json={"email": "Rita@North.example", "password": "a long password",
                                              "role": "researcher"}, headers=admin.headers)
    assert created.status_code == 201, created.text
    assert created.json()["email"] == "rita@north.example" and created.json()["role"] == "researcher"
    headers = _token(client, "rita@north.example", "a long password")
    assert client.get("/api/auth/me", headers=headers).json()["role"] == "researcher"
    assert client.post("/api/patients", json={"code": "P1", "body_mass_kg": 80, "side": "left"},
                       headers=headers).status_code == 403
    listed = client.get("/api/users", headers=admin.headers).json()
    assert [user["email"] for user in listed] == ["admin@north.example", "rita@north.example"]


def test_an_email_is_taken_once_in_any_spelling(client: TestClient, services: Services, alice: Account) -> None:
    admin = _admin(services)
    again = client.post("/api/users", json={"email": " ALICE@north.example", "password": "a long password",
                                            "role": "clinician"}, headers=admin.headers)
    assert again.status_code == 409 and again.json()["code"] == "duplicate_email"


def test_promotion_deactivation_and_password_reset(client: TestClient, services: Services, alice: Account) -> None:
    admin = _admin(services)
    url = f"/api/users/{alice.user_id}"
    assert client.patch(url, json={"role": "admin"}, headers=admin.headers).json()["role"] == "admin"
    assert client.get("/api/users", headers=alice.headers).status_code == 200
    assert client.patch(url, json={"is_active": False}, headers=admin.headers).json()["is_active"] is False
    assert client.get("/api/auth/me", headers=alice.headers).status_code == 401
    reactivated = client.patch(url, json={"is_active": True, "password": "another long one"}, headers=admin.headers)
    assert reactivated.status_code == 200
    assert client.get("/api/auth/me", headers=_token(client, alice.email, "another long one")).status_code == 200


def test_an_admin_cannot_demote_or_deactivate_themselves(client: TestClient, services: Services) -> None:
    admin = _admin(services)
    for change in ({"role": "clinician"}, {"is_active": False}):
        refused = client.patch(f"/api/users/{admin.user_id}", json=change, headers=admin.headers)
        assert refused.status_code == 409 and refused.json()["code"] == "own_account"
    assert client.get("/api/auth/me", headers=admin.headers).json()["role"] == "admin"


def test_a_short_password_or_unknown_role_is_named(client: TestClient, services: Services) -> None:
    admin = _admin(services)
    short = client.post("/api/users", json={"email": "x@north.example", "password": "short", "role": "clinician"},
                        headers=admin.headers)
    assert short.status_code == 422 and "password" in short.json()["detail"]
    role = client.post("/api/users", json={"email": "x@north.example", "password": "a long password",
                                           "role": "owner"}, headers=admin.headers)
    assert role.status_code == 422 and "role" in role.json()["detail"]
