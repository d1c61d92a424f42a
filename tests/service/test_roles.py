"""Role inventory: every route of the OpenAPI document declares one access rule, and every role
gets exactly what the role matrix gives it, in its own clinic and in another.

Walks the OpenAPI document, not a list kept here: a new route without a rule fails
`test_every_route_declares_one_access_rule`, and a new route with a rule is exercised by the
walks below for every role (its own clinic: refused with 403 or let through; another clinic's
objects: 403 or 404).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import httpx
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from regenlab_api import crud
from regenlab_api.auth_cache import AuthenticatedUser
from regenlab_api.suggestions import queue_suggestion
from regenlab_api.db import session_scope
from regenlab_api.models import Job, JobState, ParameterSet, Patient, Trial
from regenlab_api.permissions import OPENAPI_KEY, PUBLIC, ROLE_PERMISSIONS, SIGNED_IN, Permission
from regenlab_api.models import Role
from regenlab_api.services import Services
from regenlab_schema import ControllerParams, DeviceProfile
from regenlab_schema.jobs import ActuatorOptimizeParams
from service_support import Account, TrialLog, make_account, small_replay, upload
from test_clinic_isolation import device_export_of

ROLES = ("researcher", "clinician", "admin")
_PARAM = re.compile(r"\{(\w+)\}")

# A request each route accepts when the role may call it (routes absent here get `{}`).
BODIES: dict[tuple[str, str], dict[str, Any]] = {
    ("POST", "/api/viewer-sessions/{session_id}/cursor"): {"action": "pause"},
    ("POST", "/api/users"): {"email": "new-{n}@north.example", "password": "a long password", "role": "researcher"},
    ("PATCH", "/api/users/{user_id}"): {"is_active": True},
    ("POST", "/api/patients"): {"code": "P-{n}", "body_mass_kg": 80, "side": "left"},
    ("PATCH", "/api/patients/{patient_id}"): {"body_mass_kg": 81},
    ("POST", "/api/devices"): {"name": "knee {n}"},
    ("PATCH", "/api/devices/{device_id}"): {"name": "renamed"},
    ("POST", "/api/trials/{trial_id}/predict"): {"parameters": {"flexion_gamma1_nms_rad_per_m_s": 1.0}},
    ("POST", "/api/drive/surface"): {"omega_points": 4, "duty_points": 4, "boundary_points": 4, "speed_points": 4},
    ("POST", "/api/drive/emulation"): {"scenario": {"duration_s": 0.05, "step_time_s": None}, "locus_points": 10,
                                       "max_points": 100},
    ("POST", "/api/drive/lookup-table"): {"current_max_a": 1.5, "n_current": 8, "velocity_max_rad_s": 900.0,
                                          "n_velocity": 8},
    ("POST", "/api/patients/{patient_id}/parameter-sets"): {"label": "rev {n}",
                                                            "parameters": {"flexion_gamma1_nms_rad_per_m_s": 1.0}},
    ("POST", "/api/patients/{patient_id}/parameter-sets/import"): device_export_of(ControllerParams()),
    ("PUT", "/api/clinic/policy"): {"two_person_approval": False},
    ("POST", "/api/patients/{patient_id}/suggestions"): {"speeds_m_s": [1.0]},
}

# What the role matrix says, written out once more by hand so that the test does not merely
# restate `permissions.ROLE_PERMISSIONS` (one line per permission: the roles holding it).
MATRIX = {
    Permission.read: {"researcher", "clinician", "admin"},
    Permission.upload: {"researcher", "clinician", "admin"},
    Permission.compute: {"researcher", "clinician", "admin"},
    Permission.manage_patients: {"clinician", "admin"},
    Permission.manage_devices: {"clinician", "admin"},
    Permission.manage_jobs: {"clinician", "admin"},
    Permission.save_revisions: {"clinician", "admin"},
    Permission.approve: {"clinician", "admin"},
    Permission.manage_users: {"admin"},
    Permission.manage_policy: {"admin"},
}


def operations(app: FastAPI) -> list[tuple[str, str, dict[str, Any]]]:
    document = app.openapi()
    return [(method.upper(), path, operation) for path, item in document["paths"].items()
            for method, operation in item.items() if path.startswith("/api/")]


def _rule(operation: dict[str, Any]) -> str:
    return str(operation.get(OPENAPI_KEY))


class Objects:
    """Fresh objects of one clinic, made on demand (a DELETE or PATCH never meets a used one)."""

    def __init__(self, services: Services, client: TestClient, owner: Account, trial_log: TrialLog) -> None:
        self.services, self.client, self.owner, self.trial_log = services, client, owner, trial_log
        self.count = 0
        uploaded = upload(client, owner, trial_log.content).json()
        self.trial_id = uploaded["trial_id"]

    def fresh(self, name: str) -> str:
        self.count += 1
        with session_scope(self.services.session_factory) as session:
            clinic_id = self.owner.clinic_id
            if name == "patient_id":
                return crud.create_patient(session, clinic_id=clinic_id, code=f"X-{self.count}", body_mass_kg=70,
                                           side="left").id
            if name == "device_id":
                return crud.create_device(session, clinic_id=clinic_id, name="knee", profile=DeviceProfile()).id
            if name == "user_id":
                clinic = crud.clinic_of(session, clinic_id)
                return crud.create_user(session, clinic=clinic, email=f"target-{self.count}-{clinic_id}@x.example",
                                        password="a long password", role="researcher").id
            if name == "parameter_set_id":
                patient = crud.create_patient(session, clinic_id=clinic_id, code=f"R-{self.count}", body_mass_kg=70,
                                              side="left")
                revision = ParameterSet(clinic_id=clinic_id, patient_id=patient.id, label="draft", revision=1,
                                        params=ControllerParams().model_dump(mode="json"))
                session.add(revision)
                session.flush()
                return revision.id
            if name == "job_id":
                job = Job(clinic_id=clinic_id, kind="analyze_trial", trial_id=self.trial_id, state=JobState.queued)
                session.add(job)
                session.flush()
                return job.id
        if name == "identification_id":
            with session_scope(self.services.session_factory) as session:
                trial = session.get(Trial, self.trial_id)
                return crud.queue_identification(session, trial=trial, leg=False).id
        if name == "suggestion_id":
            with session_scope(self.services.session_factory) as session:
                patient = crud.create_patient(session, clinic_id=self.owner.clinic_id, code=f"S-{self.count}",
                                              body_mass_kg=70, side="left")
                owner = AuthenticatedUser(id=self.owner.user_id, clinic_id=self.owner.clinic_id,
                                          email=self.owner.email, role=Role.clinician)
                return queue_suggestion(session, patient=patient, user=owner, trials=[], speeds_m_s=[1.0],
                                        max_attempts=1).id
        if name == "optimization_id":
            with session_scope(self.services.session_factory) as session:
                return crud.queue_actuator_optimization(session, clinic_id=self.owner.clinic_id,
                                                        params=ActuatorOptimizeParams()).id
        if name == "trial_id":
            return self.trial_id
        if name == "session_id":
            return self.services.viewer.open(small_replay(), user_id=self.owner.user_id,
                                             clinic_id=self.owner.clinic_id).session_id
        raise AssertionError(f"no object factory for path parameter {name!r}: add one")

    def fill(self, path: str) -> str:
        return _PARAM.sub(lambda match: self.fresh(match.group(1)), path)


def _body(method: str, path: str, n: int) -> dict[str, Any]:
    body = BODIES.get((method, path), {})
    return {key: value.format(n=n) if isinstance(value, str) else value for key, value in body.items()}


def _call(client: TestClient, account: Account, method: str, path: str, url: str, n: int) -> httpx.Response:
    if (method, path) == ("POST", "/api/trials"):
        return upload(client, account, f"# not a log {n}\n".encode())
    with client.stream(method, url, headers=account.headers, json=_body(method, path, n)) as response:
        if not response.headers.get("content-type", "").startswith("text/event-stream"):
            response.read()
        return response


def test_the_role_matrix_is_the_documented_one() -> None:
    assert set(ROLE_PERMISSIONS) == set(Role)
    for permission in Permission:
        holders = {role.value for role, permissions in ROLE_PERMISSIONS.items() if permission in permissions}
        assert holders == MATRIX[permission], permission


def test_every_route_declares_one_access_rule(app: FastAPI) -> None:
    valid = {PUBLIC, SIGNED_IN} | {permission.value for permission in Permission}
    undeclared = [(method, path) for method, path, operation in operations(app) if _rule(operation) not in valid]
    assert undeclared == [], "declare an access rule (deps.CanRead, CanUpload, ...) on these routes"
    assert len(operations(app)) >= 30


def test_a_route_without_a_rule_is_caught(app: FastAPI) -> None:
    from fastapi import APIRouter

    from regenlab_api.api import publish_access_rules

    extra = APIRouter()
    extra.add_api_route("/api/widgets", lambda: [], methods=["GET"])
    app.include_router(publish_access_rules(extra))
    app.openapi_schema = None
    assert ("GET", "/api/widgets") in [(m, p) for m, p, op in operations(app) if OPENAPI_KEY not in op]


@pytest.fixture
def accounts(services: Services) -> dict[str, Account]:
    return {role: make_account(services, clinic="North Clinic", email=f"{role}@north.example", role=role)
            for role in ROLES}


def _walk(app: FastAPI, check: Callable[[str, str, str, str], None]) -> int:
    walked = 0
    for method, path, operation in operations(app):
        rule = _rule(operation)
        if rule in (PUBLIC, SIGNED_IN):
            continue
        for role in ROLES:
            check(method, path, rule, role)
            walked += 1
    return walked


def test_each_role_gets_exactly_its_permissions_in_its_clinic(app: FastAPI, client: TestClient, services: Services,
                                                               accounts: dict[str, Account],
                                                               trial_log: TrialLog) -> None:
    objects = Objects(services, client, accounts["admin"], trial_log)

    def check(method: str, path: str, rule: str, role: str) -> None:
        url = objects.fill(path)
        response = _call(client, accounts[role], method, path, url, objects.count)
        if role in MATRIX[Permission(rule)]:
            assert response.status_code not in (401, 403), (method, path, role, response.status_code)
            assert response.status_code < 500, (method, path, role, response.text)
        else:
            assert response.status_code == 403, (method, path, role, response.status_code)
            problem = response.json()
            assert problem["code"] == "permission_denied" and problem["permission"] == rule
            assert role in problem["detail"] and problem["role"] == role

    assert _walk(app, check) >= 3 * 25


def test_refused_changes_change_nothing(client: TestClient, services: Services, accounts: dict[str, Account],
                                        trial_log: TrialLog) -> None:
    objects = Objects(services, client, accounts["admin"], trial_log)
    researcher = accounts["researcher"]
    patient_id, job_id = objects.fresh("patient_id"), objects.fresh("job_id")
    assert client.delete(f"/api/patients/{patient_id}", headers=researcher.headers).status_code == 403
    assert client.patch(f"/api/patients/{patient_id}", json={"body_mass_kg": 99},
                        headers=researcher.headers).status_code == 403
    assert client.delete(f"/api/jobs/{job_id}", headers=researcher.headers).status_code == 403
    with services.session_factory() as session:
        patient = session.get(Patient, patient_id)
        assert patient is not None and patient.body_mass_kg == 70
        job = session.get(Job, job_id)
        assert job is not None and job.state is JobState.queued and not job.cancel_requested


def test_another_clinics_objects_are_404_or_403_for_every_role(app: FastAPI, client: TestClient, services: Services,
                                                               accounts: dict[str, Account], bob: Account,
                                                               trial_log: TrialLog) -> None:
    foreign = Objects(services, client, bob, trial_log)

    def check(method: str, path: str, rule: str, role: str) -> None:
        if not _PARAM.search(path):
            return
        url = foreign.fill(path)
        response = _call(client, accounts[role], method, path, url, foreign.count)
        expected = 404 if role in MATRIX[Permission(rule)] else 403
        assert response.status_code == expected, (method, path, role, response.status_code, response.text)

    _walk(app, check)


def test_me_lists_the_callers_permissions(client: TestClient, accounts: dict[str, Account]) -> None:
    for role, account in accounts.items():
        me = client.get("/api/auth/me", headers=account.headers).json()
        assert me["role"] == role
        assert set(me["permissions"]) == {p.value for p in Permission if role in MATRIX[p]}
