"""Accounts: tokens, cookie sessions with the CSRF header, logout, expiry, stored secrets."""

from __future__ import annotations

import datetime as dt

from argon2 import PasswordHasher, Type
from fastapi.testclient import TestClient
from sqlalchemy import select

from regenlab_api import crud, security
from regenlab_api.db import session_scope
from regenlab_api.models import AccessToken, User
from regenlab_api.services import Services

from service_support import PASSWORD, Account


def test_token_flow_gives_a_bearer_token_for_me(client: TestClient, alice: Account) -> None:
    response = client.post("/api/auth/token", data={"username": "ALICE@north.example ", "password": PASSWORD})
    assert response.status_code == 200
    body = response.json()
    assert body["token_type"] == "bearer" and body["expires_in"] == 12 * 3600 and len(body["access_token"]) >= 43
    me = client.get("/api/auth/me", headers={"Authorization": f"Bearer {body['access_token']}"})
    assert me.status_code == 200
    assert me.json() == {"id": alice.user_id, "email": "alice@north.example", "role": "clinician",
                         "permissions": ["approve", "compute", "manage_devices", "manage_jobs", "manage_patients",
                                         "read", "save_revisions", "upload"],
                         "clinic": {"id": alice.clinic_id, "name": "North Clinic"}}


def test_wrong_password_and_unknown_email_get_the_same_problem(client: TestClient, alice: Account) -> None:
    wrong = client.post("/api/auth/token", data={"username": alice.email, "password": "nope"})
    unknown = client.post("/api/auth/token", data={"username": "eve@nowhere.example", "password": "nope"})
    for response in (wrong, unknown):
        assert response.status_code == 401
        assert response.headers["content-type"] == "application/problem+json"
        assert response.json()["code"] == "invalid_credentials"
    assert wrong.json() == unknown.json()
    assert client.post("/api/auth/login", json={"email": alice.email, "password": "nope"}).status_code == 401


def test_missing_or_invalid_credentials_are_401_problems(client: TestClient, alice: Account) -> None:
    for headers in ({}, {"Authorization": "Bearer not-a-token"}, {"Authorization": f"Basic {alice.token}"}):
        response = client.get("/api/auth/me", headers=headers)
        assert response.status_code == 401
        assert response.headers["www-authenticate"] == "Bearer"
        assert response.headers["content-type"] == "application/problem+json"
        assert "log in" in response.json()["detail"]


def test_cookie_session_needs_the_csrf_header_on_unsafe_methods(client: TestClient, alice: Account) -> None:
    login = client.post("/api/auth/login", json={"email": alice.email, "password": PASSWORD})
    assert login.status_code == 200 and login.json()["clinic"]["name"] == "North Clinic"
    set_cookie = login.headers["set-cookie"]
    assert "regenlab_session=" in set_cookie and "HttpOnly" in set_cookie and "SameSite=lax" in set_cookie
    assert client.get("/api/auth/me").json()["email"] == alice.email  # safe method: cookie alone is enough
    patient = {"code": "P-001", "body_mass_kg": 80.0, "side": "left"}
    refused = client.post("/api/patients", json=patient)
    assert refused.status_code == 403 and refused.json()["code"] == "csrf_header_missing"
    assert "X-Requested-With: regenlab" in refused.json()["detail"]
    assert client.get("/api/patients").json() == []  # nothing was created
    accepted = client.post("/api/patients", json=patient, headers={"X-Requested-With": "regenlab"})
    assert accepted.status_code == 201


def test_bearer_clients_need_no_csrf_header(client: TestClient, alice: Account) -> None:
    response = client.post("/api/patients", json={"code": "P-2", "body_mass_kg": 70, "side": "right"},
                           headers=alice.headers)
    assert response.status_code == 201


def test_logout_ends_the_session_and_only_that_one(client: TestClient, alice: Account) -> None:
    client.post("/api/auth/login", json={"email": alice.email, "password": PASSWORD})
    assert client.post("/api/auth/logout").status_code == 403  # cookie without the CSRF header
    assert client.post("/api/auth/logout", headers={"X-Requested-With": "regenlab"}).status_code == 204
    assert client.get("/api/auth/me").status_code == 401
    assert client.get("/api/auth/me", headers=alice.headers).status_code == 200  # the bearer token lives on
    assert client.post("/api/auth/logout", headers=alice.headers).status_code == 204
    assert client.get("/api/auth/me", headers=alice.headers).status_code == 401


def test_expired_tokens_and_inactive_users_are_refused(client: TestClient, services: Services, alice: Account) -> None:
    ttl_clock = [0.0]
    services.token_cache.clock = lambda: ttl_clock[0]
    with session_scope(services.session_factory) as session:
        row = session.get(AccessToken, security.token_digest(alice.token))
        row.expires_at = dt.datetime.now(dt.UTC) - dt.timedelta(seconds=1)
        user = session.get(User, alice.user_id)
        fresh = crud.issue_token(session, user=user, ttl_s=60)
    assert client.get("/api/auth/me", headers=alice.headers).status_code == 401
    assert client.get("/api/auth/me", headers={"Authorization": f"Bearer {fresh}"}).status_code == 200
    with session_scope(services.session_factory) as session:  # as an admin tool in another process would
        session.get(User, alice.user_id).is_active = False
    ttl_clock[0] += services.token_cache.ttl_s  # the documented bound for a change made elsewhere
    assert client.get("/api/auth/me", headers={"Authorization": f"Bearer {fresh}"}).status_code == 401
    assert client.post("/api/auth/token", data={"username": alice.email, "password": PASSWORD}).status_code == 401


def test_only_digests_and_argon2id_hashes_are_stored(services: Services, alice: Account) -> None:
    with session_scope(services.session_factory) as session:
        digests = session.scalars(select(AccessToken.token_sha256)).all()
        password_hash = session.scalar(select(User.password_hash).where(User.id == alice.user_id))
    assert digests == [security.token_digest(alice.token)] and alice.token not in digests
    assert password_hash.startswith("$argon2id$") and PASSWORD not in password_hash


def test_production_password_profile_is_rfc9106_argon2id() -> None:
    profile = security.PASSWORD_PROFILE
    assert (profile.type, profile.time_cost, profile.memory_cost, profile.parallelism) == (Type.ID, 3, 65536, 4)
    assert PasswordHasher.from_parameters(profile).hash("x").startswith("$argon2id$v=19$m=65536,t=3,p=4$")


def test_unknown_email_costs_one_argon2_verification_like_a_wrong_password(services: Services, alice: Account,
                                                                            monkeypatch) -> None:
    """Response time must not reveal which accounts exist: both paths run exactly one argon2
    verification with the same parameters (counted, not timed, so the test cannot flake)."""
    verified: list[str] = []
    real_verify = security.HASHER.verify

    class CountingHasher(PasswordHasher):
        def verify(self, hash, password):  # type: ignore[no-untyped-def]  # noqa: A002
            verified.append(hash.split("$")[3])  # the m=,t=,p= parameter field
            return real_verify(hash, password)

    monkeypatch.setattr(security, "HASHER", CountingHasher.from_parameters(security.PASSWORD_PROFILE))
    with session_scope(services.session_factory) as session:
        session.get(User, alice.user_id).password_hash = security.hash_password(PASSWORD)
    with session_scope(services.session_factory) as session:
        assert crud.authenticate(session, email="nobody@nowhere.example", password="wrong") is None
        unknown = list(verified)
        verified.clear()
        assert crud.authenticate(session, email=alice.email, password="wrong") is None
        known = list(verified)
    assert len(unknown) == len(known) == 1
    assert unknown == known == ["m=65536,t=3,p=4"]


def test_create_user_command_makes_an_account_that_can_log_in(settings, client: TestClient) -> None:
    from regenlab_api.admin import AdminError, create_user_command

    created = create_user_command(settings, "Carol@North.example", "long enough pw", "North Clinic", "researcher")
    assert created.email == "carol@north.example" and created.role == "researcher" and created.clinic_created
    token = client.post("/api/auth/token", data={"username": "carol@north.example", "password": "long enough pw"})
    me = client.get("/api/auth/me", headers={"Authorization": f"Bearer {token.json()['access_token']}"}).json()
    assert (me["role"], me["clinic"]["name"]) == ("researcher", "North Clinic")
    again = create_user_command(settings, "dave@north.example", "long enough pw", "North Clinic", "admin")
    assert again.clinic_id == created.clinic_id and not again.clinic_created
    for args, words in ((("carol@north.example", "long enough pw", "North Clinic", "admin"), "already exists"),
                        (("erin@north.example", "long enough pw", "North Clinic", "owner"), "role must be one of"),
                        (("erin@north.example", "short", "North Clinic", "admin"), "at least 8 characters")):
        try:
            create_user_command(settings, *args)
        except AdminError as error:
            assert words in str(error)
        else:
            raise AssertionError(f"accepted {args}")
