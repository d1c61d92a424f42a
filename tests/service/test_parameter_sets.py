"""Parameter sets over the API: the parameter schema, revisions (immutable, numbered per patient,
diffed field by field), their device export and import, approval and the audit trail."""

from __future__ import annotations

import math
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from regenlab_api.audit import AuditTrailIsAppendOnly
from regenlab_api.models import AuditEvent, ParameterSet
from regenlab_api.services import Services
from regenlab_core.logio import read_trial
from regenlab_core.predict import predict_trial
from regenlab_schema import ControllerParams
from regenlab_schema.control import CLINICAL_RANGE, clinical_range
from regenlab_schema.parameter_export import parameters_sha256
from regenlab_schema.policy import ClinicPolicy
from service_support import Account, TrialLog, analyze_into_db, make_account, upload


def test_the_parameter_schema_gives_every_field_its_unit_default_range_and_meaning(client: TestClient,
                                                                                   alice: Account) -> None:
    assert client.get("/api/parameter-schema").status_code == 401
    schema = client.get("/api/parameter-schema", headers=alice.headers).json()
    assert list(schema["properties"]) == list(ControllerParams.model_fields)
    defaults = ControllerParams().model_dump()
    for name, prop in schema["properties"].items():
        assert prop["default"] == defaults[name]
        assert prop[CLINICAL_RANGE] == [clinical_range(name).low, clinical_range(name).high]
        assert prop["x-unit"] == clinical_range(name).unit and prop["description"]
        assert prop.get("minimum", prop.get("exclusiveMinimum")) <= prop[CLINICAL_RANGE][0] < prop[CLINICAL_RANGE][1] <= prop["maximum"]


# --- revisions --------------------------------------------------------------------------

CHANGED = {"flexion_gamma1_nms_rad_per_m_s": 1.17, "extension_delta_m_nms_rad_per_m_s": 0.5}  # γ1 + 30 %, δ_M × 0.5


def _patient(client: TestClient, account: Account, code: str = "P-1") -> str:
    response = client.post("/api/patients", json={"code": code, "body_mass_kg": 85, "side": "right"},
                           headers=account.headers)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def _save(client: TestClient, account: Account, patient_id: str, parameters: dict[str, Any],
          **fields: Any) -> dict[str, Any]:
    response = client.post(f"/api/patients/{patient_id}/parameter-sets",
                           json={"label": "tuned", "comment": "", "parameters": parameters, **fields},
                           headers=account.headers)
    assert response.status_code == 201, response.text
    return response.json()


def _audit(client: TestClient, admin: Account, **query: int) -> dict[str, Any]:
    response = client.get("/api/audit", params=query, headers=admin.headers)
    assert response.status_code == 200, response.text
    return response.json()


def test_a_revision_fills_in_defaults_is_numbered_per_patient_and_listed_newest_first(
        client: TestClient, alice: Account) -> None:
    patient_id, other_patient = _patient(client, alice), _patient(client, alice, "P-2")
    first = _save(client, alice, patient_id, {"flexion_gamma1_nms_rad_per_m_s": 1.17}, comment="γ1 + 30 %")
    assert first["revision"] == 1 and first["status"] == "draft" and first["comment"] == "γ1 + 30 %"
    assert first["parameters"] == ControllerParams(flexion_gamma1_nms_rad_per_m_s=1.17).model_dump()
    assert first["author"] == {"id": alice.user_id, "email": alice.email} and first["created_at"]
    second = _save(client, alice, patient_id, CHANGED, parent_id=first["id"])
    assert second["revision"] == 2 and second["parent_id"] == first["id"]
    assert _save(client, alice, other_patient, {})["revision"] == 1  # numbered per patient
    listed = client.get(f"/api/patients/{patient_id}/parameter-sets", headers=alice.headers).json()
    assert [item["revision"] for item in listed] == [2, 1]
    assert client.get(f"/api/parameter-sets/{first['id']}", headers=alice.headers).json() == first


def test_no_route_changes_a_revision_a_change_is_a_new_revision(app: FastAPI, client: TestClient,
                                                                 alice: Account) -> None:
    writes = {(method, path) for path, item in app.openapi()["paths"].items() for method in item
              if "parameter-sets" in path and method in ("put", "patch", "delete")}
    assert writes == set()
    patient_id = _patient(client, alice)
    first = _save(client, alice, patient_id, {})
    url = f"/api/parameter-sets/{first['id']}"
    for method in ("PUT", "PATCH", "DELETE"):
        response = client.request(method, url, json={"parameters": CHANGED}, headers=alice.headers)
        assert response.status_code in (404, 405), (method, response.status_code)
    changed = _save(client, alice, patient_id, CHANGED, parent_id=first["id"])
    assert client.get(url, headers=alice.headers).json() == first  # untouched
    assert changed["id"] != first["id"] and changed["revision"] == 2


def test_the_diff_names_exactly_the_changed_fields(client: TestClient, alice: Account) -> None:
    patient_id = _patient(client, alice)
    first = _save(client, alice, patient_id, {})
    second = _save(client, alice, patient_id, CHANGED, parent_id=first["id"])
    defaults = ControllerParams()
    expected = {name: {"from": getattr(defaults, name), "to": value} for name, value in CHANGED.items()}
    by_parent = client.get(f"/api/parameter-sets/{second['id']}/diff", headers=alice.headers).json()
    assert by_parent == {"id": second["id"], "against": first["id"], "changed": expected}
    explicit = client.get(f"/api/parameter-sets/{first['id']}/diff", params={"against": second["id"]},
                          headers=alice.headers).json()
    assert explicit["changed"] == {name: {"from": value, "to": getattr(defaults, name)} for name, value in CHANGED.items()}
    assert client.get(f"/api/parameter-sets/{first['id']}/diff", params={"against": first["id"]},
                      headers=alice.headers).json()["changed"] == {}
    no_parent = client.get(f"/api/parameter-sets/{first['id']}/diff", headers=alice.headers)
    assert no_parent.status_code == 422 and no_parent.json()["field"] == "against"


@pytest.mark.parametrize(("name", "value"), [("flexion_gamma1_nms_rad_per_m_s", 1.81), ("axial_force_f0_n", 2.0),
                                             ("extension_delta0_rad", math.radians(60.0))])
def test_a_value_outside_its_clinical_range_is_422_naming_it_and_nothing_is_stored(
        client: TestClient, services: Services, alice: Account, name: str, value: float) -> None:
    patient_id = _patient(client, alice)
    response = client.post(f"/api/patients/{patient_id}/parameter-sets",
                           json={"label": "too far", "parameters": {name: value}}, headers=alice.headers)
    assert response.status_code == 422 and response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    allowed = clinical_range(name)
    assert problem["field"] == f"parameters.{name}" and problem["errors"][0]["field"] == f"parameters.{name}"
    assert repr(value) in problem["detail"] and str(allowed) in problem["detail"]
    assert value not in allowed and allowed.low in allowed
    with services.session_factory() as session:
        assert session.scalar(select(func.count()).select_from(ParameterSet)) == 0
        assert session.scalar(select(func.count()).select_from(AuditEvent)) == 0


def test_an_unknown_or_physically_impossible_parameter_is_422_naming_it(client: TestClient, alice: Account) -> None:
    patient_id = _patient(client, alice)
    for parameters, field in (({"gamma9": 1.0}, "parameters.gamma9"),
                              ({"stance_beta0": 1e300}, "parameters.stance_beta0"),
                              ({"flexion_gamma0_nms_rad": "soft"}, "parameters.flexion_gamma0_nms_rad")):
        response = client.post(f"/api/patients/{patient_id}/parameter-sets",
                               json={"label": "x", "parameters": parameters}, headers=alice.headers)
        assert response.status_code == 422 and response.json()["field"] == field, response.text


def test_export_is_refused_before_approval_and_an_import_of_an_export_round_trips(
        client: TestClient, alice: Account) -> None:
    patient_id = _patient(client, alice)
    saved = _save(client, alice, patient_id, CHANGED)
    refused = client.get(f"/api/parameter-sets/{saved['id']}/device-export", headers=alice.headers)
    assert refused.status_code == 409 and refused.json()["code"] == "not_approved"
    assert "draft" in refused.json()["detail"] and "approved" in refused.json()["detail"]
    assert client.post(f"/api/parameter-sets/{saved['id']}/approve", headers=alice.headers).status_code == 200
    export = client.get(f"/api/parameter-sets/{saved['id']}/device-export", headers=alice.headers).json()
    assert export["revision_id"] == saved["id"] and export["revision"] == 1
    assert export["checksum_sha256"] == parameters_sha256(ControllerParams(**CHANGED))
    imported = client.post(f"/api/patients/{patient_id}/parameter-sets/import", json=export, headers=alice.headers)
    assert imported.status_code == 201, imported.text
    assert imported.json()["parameters"] == saved["parameters"] == export["parameters"]
    assert imported.json()["imported_from"] == saved["id"] and imported.json()["status"] == "draft"
    assert imported.json()["revision"] == 2

    tampered = {**export, "parameters": {**export["parameters"], "flexion_gamma1_nms_rad_per_m_s": 1.2}}
    for document in (tampered, {**export, "checksum_sha256": "0" * 64}):
        bad = client.post(f"/api/patients/{patient_id}/parameter-sets/import", json=document, headers=alice.headers)
        assert bad.status_code == 422 and bad.json()["field"] == "checksum_sha256", bad.text
    assert len(client.get(f"/api/patients/{patient_id}/parameter-sets", headers=alice.headers).json()) == 2


def test_links_to_another_clinics_objects_are_404(client: TestClient, alice: Account, bob: Account) -> None:
    patient_id, bobs_patient = _patient(client, alice), _patient(client, bob, "B-1")
    bobs_revision = _save(client, bob, bobs_patient, {})
    bobs_device = client.post("/api/devices", json={"name": "B knee"}, headers=bob.headers).json()["id"]
    for fields, kind in (({"parent_id": bobs_revision["id"]}, "parameter set"), ({"device_id": bobs_device}, "device")):
        response = client.post(f"/api/patients/{patient_id}/parameter-sets",
                               json={"label": "x", "parameters": {}, **fields}, headers=alice.headers)
        assert response.status_code == 404 and kind in response.json()["detail"], response.text
    own = _save(client, alice, patient_id, {})
    diffed = client.get(f"/api/parameter-sets/{own['id']}/diff", params={"against": bobs_revision["id"]},
                        headers=alice.headers)
    assert diffed.status_code == 404
    other_patient = _patient(client, alice, "P-2")
    wrong_parent = client.post(f"/api/patients/{other_patient}/parameter-sets",
                               json={"label": "x", "parameters": {}, "parent_id": own["id"]}, headers=alice.headers)
    assert wrong_parent.status_code == 422 and wrong_parent.json()["field"] == "parent_id"


# --- approval and policy ----------------------------------------------------------------

STIFF = {"flexion_gamma0_nms_rad": 0.5, "flexion_gamma1_nms_rad_per_m_s": 1.8}  # in range, beyond the drive


def _walked(client: TestClient, services: Services, account: Account, patient_id: str, log: TrialLog) -> str:
    trial_id = upload(client, account, log.content, patient_id=patient_id).json()["trial_id"]
    analyze_into_db(services, trial_id)
    return trial_id


def _predicted(log: TrialLog, parameters: dict[str, Any], policy: ClinicPolicy) -> list[dict[str, Any]]:
    return predict_trial(read_trial(log.path), ControllerParams(**parameters),
                         limits=policy.prediction_limits)["strides"]


def test_approval_is_refused_with_the_reasons_the_prediction_on_the_patients_strides_gives(
        client: TestClient, services: Services, alice: Account, trial_log: TrialLog) -> None:
    patient_id = _patient(client, alice)
    _walked(client, services, alice, patient_id, trial_log)
    stiff = _save(client, alice, patient_id, STIFF)
    strides = _predicted(trial_log, STIFF, ClinicPolicy())
    saturated = [s["index"] for s in strides if s["saturated_samples"]]
    assert saturated  # the premise: this set asks more of the drive than (k·n)²/R on the recorded strides
    refused = client.post(f"/api/parameter-sets/{stiff['id']}/approve", headers=alice.headers)
    assert refused.status_code == 409 and refused.json()["code"] == "approval_refused"
    checks = {check["check"]: check for check in refused.json()["checks"]}
    assert checks["passive_drive_limit"]["status"] == "failed" and checks["passive_drive_limit"]["strides"] == saturated
    assert checks["clinical_ranges"]["status"] == "passed"
    assert any(reason.startswith("passive_drive_limit: not commanded damping within") and "(k·n)²/R" in reason
               for reason in refused.json()["reasons"])
    assert client.get(f"/api/parameter-sets/{stiff['id']}", headers=alice.headers).json()["status"] == "draft"

    # Table 5.3 passes with the default limits, and fails a window narrowed below its peaks.
    table = _save(client, alice, patient_id, {})
    table_strides = _predicted(trial_log, {}, ClinicPolicy())
    peaks = [s["peak_flexion_rad"] for s in table_strides]
    narrow = ClinicPolicy(prediction_limits={"peak_flexion_min_rad": max(peaks) + math.radians(0.5),
                                             "peak_flexion_max_rad": math.radians(80.0)})
    admin = make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")
    assert client.put("/api/clinic/policy", json=narrow.model_dump(), headers=admin.headers).status_code == 200
    window = client.post(f"/api/parameter-sets/{table['id']}/approve", headers=alice.headers)
    assert window.status_code == 409
    peak_check = {check["check"]: check for check in window.json()["checks"]}["peak_flexion"]
    assert peak_check["status"] == "failed" and peak_check["strides"] == [s["index"] for s in table_strides]
    assert f"inside {math.degrees(narrow.prediction_limits.peak_flexion_min_rad):g}–80°" in peak_check["detail"]
    assert client.put("/api/clinic/policy", json={}, headers=admin.headers).status_code == 200
    approved = client.post(f"/api/parameter-sets/{table['id']}/approve", headers=alice.headers)
    assert approved.status_code == 200, approved.text
    body = approved.json()
    assert body["status"] == "approved" and body["approved_by"]["id"] == alice.user_id and body["approved_at"]
    assert {check["status"] for check in body["approval_checks"]} == {"passed"}
    again = client.post(f"/api/parameter-sets/{table['id']}/approve", headers=alice.headers)
    assert again.status_code == 409 and again.json()["code"] == "already_approved"


def test_without_analysed_trials_only_the_ranges_are_checked(client: TestClient, alice: Account) -> None:
    patient_id = _patient(client, alice)
    approved = client.post(f"/api/parameter-sets/{_save(client, alice, patient_id, STIFF)['id']}/approve",
                           headers=alice.headers).json()
    statuses = {check["check"]: check["status"] for check in approved["approval_checks"]}
    assert statuses == {"clinical_ranges": "passed", "passive_drive_limit": "not_applicable",
                        "peak_flexion": "not_applicable", "terminal_velocity": "not_applicable",
                        "swing_duration": "not_applicable"}


def test_two_person_approval_needs_an_approver_other_than_the_author(client: TestClient, services: Services,
                                                                      alice: Account) -> None:
    admin = make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")
    carol = make_account(services, clinic="North Clinic", email="carol@north.example", role="clinician")
    researcher = make_account(services, clinic="North Clinic", email="rita@north.example", role="researcher")
    policy = client.put("/api/clinic/policy", json={"two_person_approval": True}, headers=admin.headers)
    assert policy.status_code == 200 and policy.json()["policy"]["two_person_approval"] is True
    assert client.get("/api/clinic/policy", headers=researcher.headers).json()["policy"]["two_person_approval"]
    saved = _save(client, alice, _patient(client, alice), {})
    own = client.post(f"/api/parameter-sets/{saved['id']}/approve", headers=alice.headers)
    assert own.status_code == 409 and "two_person_approval" in own.json()["detail"]
    assert alice.email in own.json()["detail"] and "two people" in own.json()["detail"]
    assert client.post(f"/api/parameter-sets/{saved['id']}/approve", headers=researcher.headers).status_code == 403
    approved = client.post(f"/api/parameter-sets/{saved['id']}/approve", headers=carol.headers)
    assert approved.status_code == 200 and approved.json()["approved_by"]["id"] == carol.user_id


def test_the_policy_is_read_by_members_changed_by_admins_and_checked(client: TestClient, services: Services,
                                                                     alice: Account, bob: Account) -> None:
    admin = make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")
    assert client.get("/api/clinic/policy", headers=alice.headers).json() == {
        "policy": ClinicPolicy().model_dump(), "updated_by": None, "updated_at": None}
    refused = client.put("/api/clinic/policy", json={"two_person_approval": True}, headers=alice.headers)
    assert refused.status_code == 403 and refused.json()["permission"] == "manage_policy"
    bad = client.put("/api/clinic/policy", json={"swing_duration_min_s": 0.8}, headers=admin.headers)
    assert bad.status_code == 422 and "swing_duration_max_s" in bad.json()["detail"]
    assert client.put("/api/clinic/policy", json={"two_person_approval": True}, headers=admin.headers).json()[
        "updated_by"] == {"id": admin.user_id, "email": admin.email}
    assert client.get("/api/clinic/policy", headers=bob.headers).json()["policy"]["two_person_approval"] is False


# --- the audit trail --------------------------------------------------------------------


def test_every_action_leaves_an_audit_event_newest_first_for_the_clinics_admins(
        client: TestClient, services: Services, alice: Account, bob: Account) -> None:
    admin = make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")
    patient_id = _patient(client, alice)
    saved = _save(client, alice, patient_id, CHANGED)
    approved = client.post(f"/api/parameter-sets/{saved['id']}/approve", headers=alice.headers).json()
    export = client.get(f"/api/parameter-sets/{saved['id']}/device-export", headers=alice.headers).json()
    imported = client.post(f"/api/patients/{patient_id}/parameter-sets/import", json=export,
                           headers=alice.headers).json()
    client.put("/api/clinic/policy", json={"two_person_approval": True}, headers=admin.headers)
    refused = client.post(f"/api/patients/{patient_id}/parameter-sets", headers=alice.headers,
                          json={"label": "x", "parameters": {"axial_force_f0_n": 1.0}})
    assert refused.status_code == 422  # a refused action leaves no event

    trail = _audit(client, admin)
    events = trail["events"]
    assert trail["total"] == 5 == len(events)
    assert [(e["action"], e["object_id"]) for e in events] == [
        ("clinic_policy.update", alice.clinic_id), ("parameter_set.import", imported["id"]),
        ("parameter_set.export", saved["id"]), ("parameter_set.approve", saved["id"]),
        ("parameter_set.create", saved["id"])]
    assert [e["actor_email"] for e in events] == [admin.email] + [alice.email] * 4
    policy, imported_event, exported, approval, created = events
    assert created["before"] is None and created["after"]["parameters"] == saved["parameters"]
    assert created["after"]["status"] == "draft" and imported_event["after"]["imported_from"] == saved["id"]
    assert approval["before"] == {"status": "draft"} and approval["after"]["status"] == "approved"
    assert approval["after"]["approval_checks"] == approved["approval_checks"]
    assert exported["after"]["checksum_sha256"] == export["checksum_sha256"]
    assert policy["before"]["two_person_approval"] is False and policy["after"]["two_person_approval"] is True
    assert [e["id"] for e in events] == sorted((e["id"] for e in events), reverse=True)

    page = _audit(client, admin, limit=2, offset=1)
    assert [e["id"] for e in page["events"]] == [e["id"] for e in events[1:3]] and page["total"] == 5
    assert client.get("/api/audit", headers=alice.headers).status_code == 403  # clinicians do not see it
    bob_admin = make_account(services, clinic="South Clinic", email="admin@south.example", role="admin")
    assert _audit(client, bob_admin) == {"events": [], "total": 0, "limit": 50, "offset": 0}


def test_the_audit_trail_cannot_be_rewritten(client: TestClient, services: Services, alice: Account) -> None:
    _save(client, alice, _patient(client, alice), {})
    with services.session_factory() as session:
        event = session.scalars(select(AuditEvent)).one()
        event.action = "nothing happened"
        with pytest.raises(AuditTrailIsAppendOnly):
            session.flush()
        session.rollback()
        with pytest.raises(AuditTrailIsAppendOnly):
            session.delete(session.scalars(select(AuditEvent)).one())
            session.flush()


def test_two_saves_of_one_revision_number_or_two_approvals_at_once_leave_one(
        client: TestClient, services: Services, alice: Account, monkeypatch: pytest.MonkeyPatch) -> None:
    from regenlab_api import revisions
    from regenlab_api.auth_cache import AuthenticatedUser
    from regenlab_api.models import Role

    patient_id = _patient(client, alice)
    first = _save(client, alice, patient_id, {})
    monkeypatch.setattr(revisions, "next_revision_number", lambda _session, *, patient_id: 1)  # a save that raced
    taken = client.post(f"/api/patients/{patient_id}/parameter-sets", json={"label": "x", "parameters": CHANGED},
                        headers=alice.headers)
    assert taken.status_code == 409 and taken.json()["code"] == "revision_taken"
    monkeypatch.undo()
    assert [item["id"] for item in client.get(f"/api/patients/{patient_id}/parameter-sets",
                                              headers=alice.headers).json()] == [first["id"]]
    with services.session_factory() as session:
        stale = session.get(ParameterSet, first["id"])  # read while still a draft
        assert stale is not None and stale.status == "draft"
        assert client.post(f"/api/parameter-sets/{first['id']}/approve", headers=alice.headers).status_code == 200
        approver = AuthenticatedUser(id=alice.user_id, clinic_id=alice.clinic_id, email=alice.email,
                                     role=Role.clinician)
        with pytest.raises(Exception) as refused:
            revisions.mark_approved(session, row=stale, approver=approver, checks=[])
        assert getattr(refused.value, "code", None) == "already_approved"
    with services.session_factory() as session:
        events = session.scalars(select(AuditEvent.action)).all()
    assert sorted(events) == ["parameter_set.approve", "parameter_set.create"]


@pytest.mark.parametrize("statement", ["UPDATE audit_events SET action = 'nothing happened'",
                                       "DELETE FROM audit_events"])
def test_the_database_refuses_to_rewrite_the_audit_trail(client: TestClient, services: Services, alice: Account,
                                                         statement: str) -> None:
    from sqlalchemy import text
    from sqlalchemy.exc import DBAPIError

    _save(client, alice, _patient(client, alice), {})
    with pytest.raises(DBAPIError, match="append-only"), services.engine.begin() as connection:
        connection.execute(text(statement))
    with services.session_factory() as session:
        assert session.scalars(select(AuditEvent.action)).all() == ["parameter_set.create"]


def test_an_imported_files_text_loses_invisible_characters(client: TestClient, alice: Account) -> None:
    from test_clinic_isolation import device_export_of

    patient_id = _patient(client, alice)
    document = device_export_of(ControllerParams()) | {"label": "knee\x00 \u202eset", "revision_id": "ab\x00cd"}
    imported = client.post(f"/api/patients/{patient_id}/parameter-sets/import", json=document, headers=alice.headers)
    assert imported.status_code == 201, imported.text
    assert imported.json()["label"] == "knee set" and imported.json()["imported_from"] == "abcd"
