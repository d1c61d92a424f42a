"""Walks every route: without credentials it is 401; with another clinic's ids it is 404.

A route with a path id is covered automatically when its resource (first path segment) has an
object of the other clinic made by `_clinic_b_objects`; a route without one must be listed in ROUTES_WITHOUT_IDS with what checks it.  A new
route that is neither makes this test fail until it is listed.
"""

from __future__ import annotations

import re
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.routing import APIRoute, iter_route_contexts
from fastapi.testclient import TestClient

from regenlab_api.services import Services
from regenlab_schema import ControllerParams
from regenlab_schema.parameter_export import DeviceParameterExport, parameters_sha256
from service_support import Account, TrialLog, make_account, small_replay, upload

PUBLIC = {("GET", "/api/health"): "liveness probe", ("POST", "/api/auth/token"): "obtains credentials",
          ("POST", "/api/auth/login"): "obtains credentials"}
ROUTES_WITHOUT_IDS = {
    ("POST", "/api/auth/logout"): "acts on the caller's own token only",
    ("GET", "/api/auth/me"): "returns the caller only",
    ("GET", "/api/patients"): "list: checked below to hold only the caller's clinic",
    ("POST", "/api/patients"): "creates in the caller's clinic",
    ("GET", "/api/devices"): "list: checked below",
    ("POST", "/api/devices"): "creates in the caller's clinic",
    ("GET", "/api/trials"): "list: checked below",
    ("POST", "/api/trials"): "another clinic's patient_id/device_id: checked below",
    ("POST", "/api/comparisons"): "another clinic's trial ids in the groups: checked below (and test_comparisons)",
    ("GET", "/api/users"): "list: checked below",
    ("POST", "/api/users"): "creates in the caller's clinic",
    ("GET", "/api/drive/presets"): "built-in reference data, no clinic objects",
    ("POST", "/api/drive/surface"): "computed from the request body alone (test_drive_api)",
    ("POST", "/api/drive/metrics"): "computed from the request body alone (test_drive_api)",
    ("POST", "/api/drive/emulation"): "computed from the request body alone (test_drive_api)",
    ("POST", "/api/drive/lookup-table"): "computed from the request body alone (test_drive_api)",
    ("GET", "/api/fidelity"): "the dissertation's figures with the defaults, no clinic objects (test_fidelity_api)",
    ("GET", "/api/optimal/servo"): "computed from the query alone, no clinic objects (test_optimal_api)",
    ("GET", "/api/parameter-schema"): "the ControllerParams schema, no clinic objects (test_parameter_sets)",
    ("GET", "/api/clinic/policy"): "the caller's clinic's policy only (test_parameter_sets)",
    ("PUT", "/api/clinic/policy"): "changes the caller's clinic's policy only (test_parameter_sets)",
    ("GET", "/api/audit"): "the caller's clinic's events only (test_parameter_sets)",
    ("POST", "/api/actuator/evaluate"): "computed from the request body alone (test_actuator_api)",
    ("POST", "/api/actuator/viewer"): "a session of the caller's from the request body alone (test_viewer)",
    ("POST", "/api/actuator/optimizations"): "creates in the caller's clinic",
    ("GET", "/api/actuator/optimizations"): "list of the caller's clinic's runs (test_actuator_api)",
}


def device_export_of(params: ControllerParams) -> dict[str, Any]:
    """A well-formed device export of `params` (as an import's body)."""
    return DeviceParameterExport(revision_id="0" * 32, revision=1, label="from the knee", parameters=params,
                                 checksum_sha256=parameters_sha256(params)).model_dump(mode="json")


BODIES: dict[tuple[str, str], Any] = {
    ("PATCH", "/api/patients/{patient_id}"): {"body_mass_kg": 70.0},
    ("POST", "/api/patients/{patient_id}/parameter-sets"): {"label": "tuned", "parameters": {}},
    ("POST", "/api/patients/{patient_id}/suggestions"): {"speeds_m_s": [1.0]},
    ("POST", "/api/viewer-sessions/{session_id}/cursor"): {"action": "pause"},
    ("POST", "/api/patients/{patient_id}/parameter-sets/import"): device_export_of(ControllerParams()),
}
# What the own clinic's call answers where it is not a success, and why.
OWN_CLINIC_REFUSALS = {("POST", "/api/parameter-sets/{parameter_set_id}/approve"):
                       (409, "_clinic_b_objects approved it already, so that its device export answers"),
                       ("POST", "/api/trials/{trial_id}/predict"):
                       (409, "_clinic_b_objects' trial is uploaded, not analysed (test_predict_api predicts on one)"),
                       ("POST", "/api/trials/{trial_id}/viewer"):
                       (409, "_clinic_b_objects' trial is uploaded, not analysed (test_viewer replays one)"),
                       ("GET", "/api/viewer-sessions/{session_id}/cursor"):
                       (404, "a viewer session is its user's own, not its clinic's: a colleague is refused too"),
                       ("POST", "/api/viewer-sessions/{session_id}/cursor"):
                       (404, "a viewer session is its user's own, not its clinic's: a colleague is refused too"),
                       ("DELETE", "/api/viewer-sessions/{session_id}"):
                       (404, "a viewer session is its user's own (test_viewer ends one as its owner)")}
_PARAM = re.compile(r"\{(\w+)\}")


def api_routes(app: FastAPI) -> list[tuple[str, str]]:
    routes = []
    for context in iter_route_contexts(app.routes):
        if isinstance(context.original_route, APIRoute) and context.path.startswith("/api/"):
            routes += [(method, context.path) for method in sorted(context.original_route.methods)]
    return routes


def routes_with_ids(app: FastAPI, resources: set[str]) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(covered routes, routes neither covered nor listed)."""
    covered, unlisted = [], []
    for method, path in api_routes(app):
        if (method, path) in PUBLIC or (method, path) in ROUTES_WITHOUT_IDS:
            continue
        if _PARAM.search(path) and path.split("/")[2] in resources:
            covered.append((method, path))
        else:
            unlisted.append((method, path))
    return covered, unlisted


def _clinic_b_objects(client: TestClient, bob: Account, trial_log: TrialLog,
                      services: Services | None = None) -> dict[str, str]:
    """Clinic B's objects; with `services` also a succeeded identification of its trial (so that
    its own clinic may adopt it)."""
    patient = client.post("/api/patients", json={"code": "B-1", "body_mass_kg": 90, "side": "right"},
                          headers=bob.headers).json()
    device = client.post("/api/devices", json={"name": "B knee"}, headers=bob.headers).json()
    uploaded = upload(client, bob, trial_log.content, patient_id=patient["id"], device_id=device["id"]).json()
    first = client.post(f"/api/patients/{patient['id']}/parameter-sets", json={"label": "first", "parameters": {}},
                        headers=bob.headers).json()
    revision = client.post(f"/api/patients/{patient['id']}/parameter-sets", headers=bob.headers, json={
        "label": "second", "parameters": {"flexion_gamma1_nms_rad_per_m_s": 1.0}, "parent_id": first["id"]}).json()
    assert client.post(f"/api/parameter-sets/{revision['id']}/approve", headers=bob.headers).status_code == 200
    suggestion = client.post(f"/api/patients/{patient['id']}/suggestions", json={"speeds_m_s": [1.0]},
                             headers=bob.headers).json()
    objects = {"patients": patient["id"], "devices": device["id"], "trials": uploaded["trial_id"],
               "jobs": uploaded["job_id"], "users": bob.user_id, "parameter-sets": revision["id"],
               "suggestions": suggestion["id"],
               "actuator": client.post("/api/actuator/optimizations", json={"population": 10, "generations": 2},
                                       headers=bob.headers).json()["id"]}
    if services is not None:
        from regenlab_api.jobs import store
        from regenlab_api.jobs.attempts import run_in_process

        queued = client.post(f"/api/trials/{uploaded['trial_id']}/identifications", json={},
                             headers=bob.headers).json()
        claimed = store.claim(services.session_factory, queued["id"], "isolation-test", lease_s=120.0)
        assert claimed is not None
        assert run_in_process(services.session_factory, claimed, services.settings) == "succeeded"
        objects["identifications"] = queued["id"]
        objects["viewer-sessions"] = services.viewer.open(small_replay(), user_id=bob.user_id,
                                                          clinic_id=bob.clinic_id).session_id
    return objects


def _fill(path: str, object_id: str) -> str:
    return _PARAM.sub(object_id, path)


def test_every_route_needs_credentials(app: FastAPI, client: TestClient) -> None:
    routes = api_routes(app)
    assert len(routes) >= 17
    for method, path in routes:
        if (method, path) in PUBLIC:
            continue
        response = client.request(method, _fill(path, "0" * 32), json=BODIES.get((method, path), {}))
        assert response.status_code == 401, (method, path, response.status_code)
        assert response.headers["content-type"] == "application/problem+json"


def test_another_clinics_objects_are_404_on_every_route(app: FastAPI, client: TestClient, services: Services,
                                                        bob: Account, trial_log: TrialLog) -> None:
    # Admins of both clinics, so that no route is refused for the role (test_roles walks the roles).
    alice = make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")
    bob_admin = make_account(services, clinic="South Clinic", email="admin@south.example", role="admin")
    objects = _clinic_b_objects(client, bob, trial_log, services)
    covered, unlisted = routes_with_ids(app, set(objects))
    assert unlisted == [], "list these routes in ROUTES_WITHOUT_IDS or give their resource an object"
    assert {("GET", "/api/trials/{trial_id}/strides"), ("DELETE", "/api/patients/{patient_id}"),
            ("GET", "/api/parameter-sets/{parameter_set_id}/device-export"),
            ("POST", "/api/patients/{patient_id}/parameter-sets/import"),
            ("POST", "/api/identifications/{identification_id}/adopt"),
            ("POST", "/api/patients/{patient_id}/suggestions"), ("GET", "/api/suggestions/{suggestion_id}")} <= set(covered)
    for method, path in covered:
        resource = path.split("/")[2]
        response = client.request(method, _fill(path, objects[resource]), headers=alice.headers,
                                  json=BODIES.get((method, path), {}))
        assert response.status_code == 404, (method, path, response.status_code, response.text)
        assert response.json()["code"] == "not_found" and objects[resource] in response.json()["detail"]
        # The same id works for its own clinic (streams are only opened, not read to their end).
        with client.stream("GET" if method == "DELETE" else method, _fill(path, objects[resource]),
                           headers=bob_admin.headers, json=BODIES.get((method, path), {})) as own:
            expected, _why = OWN_CLINIC_REFUSALS.get((method, path), (None, ""))
            assert own.status_code < 400 or own.status_code == expected, (method, path, own.status_code)
    # The objects survived alice's attempts (DELETE included).
    for resource in ("patients", "devices", "trials"):
        assert client.get(f"/api/{resource}/{objects[resource]}", headers=bob.headers).status_code == 200
    assert [user["id"] for user in client.get("/api/users", headers=alice.headers).json()] == [alice.user_id]


def test_a_new_route_fails_the_walk_until_it_is_listed(app: FastAPI) -> None:
    extra = APIRouter()
    extra.add_api_route("/api/widgets/{widget_id}", lambda widget_id: {}, methods=["GET"])
    extra.add_api_route("/api/widgets", lambda: [], methods=["GET"])
    app.include_router(extra)
    _covered, unlisted = routes_with_ids(app, {"patients", "devices", "trials", "jobs", "users", "parameter-sets",
                                                "identifications", "suggestions", "actuator", "viewer-sessions"})
    assert unlisted == [("GET", "/api/widgets/{widget_id}"), ("GET", "/api/widgets")]


def test_lists_and_uploads_stay_within_the_clinic(client: TestClient, alice: Account, bob: Account,
                                                  trial_log: TrialLog) -> None:
    objects = _clinic_b_objects(client, bob, trial_log)
    for resource in ("patients", "devices", "trials"):
        assert client.get(f"/api/{resource}", headers=alice.headers).json() == []
        assert [item["id"] for item in client.get(f"/api/{resource}", headers=bob.headers).json()] == \
            [objects[resource]]
    for field, kind in (("patient_id", "patient"), ("device_id", "device")):
        response = upload(client, alice, trial_log.content, **{field: objects[f"{kind}s"]})
        assert response.status_code == 404 and kind in response.json()["detail"]
    assert client.get("/api/trials", headers=alice.headers).json() == []
    foreign = {"trial_ids": [objects["trials"]]}
    compared = client.post("/api/comparisons", json={"a": foreign, "b": foreign}, headers=alice.headers)
    assert compared.status_code == 404 and objects["trials"] in compared.json()["detail"]
