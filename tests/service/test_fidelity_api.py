"""`GET /api/fidelity`: the core's fidelity report with the defaults, documented, cached, behind
the read permission."""

from __future__ import annotations

import orjson
from fastapi.testclient import TestClient

from regenlab_api.api.routes import fidelity as fidelity_routes
from regenlab_api.fidelity_schemas import FidelityReportOut
from regenlab_api.services import Services
from regenlab_core.fidelity import FIGURE_IDS, fidelity_report
from service_support import Account, make_account


def test_the_route_sends_the_cores_report_with_the_defaults(client: TestClient, alice: Account) -> None:
    response = client.get("/api/fidelity", headers=alice.headers)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body == orjson.loads(orjson.dumps(fidelity_report().to_dict()))
    assert [figure["id"] for figure in body["figures"]] == list(FIGURE_IDS)
    assert body["profile"]["friction_frame"] == "lead_screw"  # the default profile, the calibrated reading
    assert body["failed"] == [figure["id"] for figure in body["figures"] if not figure["ok"]]
    # exactly the documented record: every field required, no other allowed
    assert FidelityReportOut.model_validate(body).model_dump(mode="json") == body


def test_the_report_is_computed_once_per_process(client: TestClient, alice: Account, services: Services,
                                                 monkeypatch) -> None:
    first = client.get("/api/fidelity", headers=alice.headers).content
    monkeypatch.setattr(fidelity_routes, "report_body", lambda: b"recomputed")
    assert client.get("/api/fidelity", headers=alice.headers).content == first
    assert services.response_cache.get(fidelity_routes.CACHE_KEY) == first


def test_any_role_may_read_it_and_nobody_without_credentials(client: TestClient, services: Services) -> None:
    researcher = make_account(services, clinic="South Clinic", email="rita@south.example", role="researcher")
    assert client.get("/api/fidelity", headers=researcher.headers).status_code == 200
    refused = client.get("/api/fidelity")
    assert refused.status_code == 401 and refused.headers["www-authenticate"] == "Bearer"


def test_the_document_names_the_response_and_its_permission(client: TestClient) -> None:
    operation = client.app.openapi()["paths"]["/api/fidelity"]["get"]
    assert operation["x-regenlab-permission"] == "read"
    schema = operation["responses"]["200"]["content"]["application/json"]["schema"]
    assert schema == {"$ref": "#/components/schemas/FidelityReportOut"}
