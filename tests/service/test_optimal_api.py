"""`GET /api/optimal/servo`: the core's Appendix I solution from the query, its range errors
naming the parameter, behind the compute permission."""

from __future__ import annotations

import orjson
import pytest
from fastapi.testclient import TestClient

from regenlab_api.services import Services
from regenlab_core.optimal.servo import solve_servo
from regenlab_schema.optimal import ServoProblem
from service_support import Account, make_account

QUERY = {"inertia_kg_m2": 2e-4, "friction_nms_rad": 1e-4, "torque_constant_nm_per_a": 0.0105,
         "resistance_ohm": 0.61, "horizon_s": 0.5, "velocity0_rad_s": 300.0}


def test_the_route_answers_the_cores_solution(client: TestClient, alice: Account) -> None:
    query = {**QUERY, "torque_nm": 0.01, "velocity_weight_j_s2_per_rad2": 1e-5, "velocity_goal_rad_s": 250.0, "points": 51}
    response = client.get("/api/optimal/servo", params=query, headers=alice.headers)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body == orjson.loads(orjson.dumps(solve_servo(ServoProblem(**query))))
    assert len(body["t_s"]) == 51 and body["damping_nms_rad"][-1] < body["b_mpt"]  # the velocity goal, Fig 5.16


@pytest.mark.parametrize(("name", "value", "says"), [
    ("horizon_s", "-1", "-1"), ("resistance_ohm", "0", "0"), ("points", "1", "greater than or equal to 2"),
    ("velocity0_rad_s", "fast", "valid number")])
def test_a_bad_parameter_is_a_422_naming_it(client: TestClient, alice: Account, name: str, value: str,
                                            says: str) -> None:
    response = client.get("/api/optimal/servo", params={**QUERY, name: value}, headers=alice.headers)
    assert response.status_code == 422
    assert name in response.text and says in response.text


def test_a_problem_too_stiff_to_solve_is_a_422_naming_the_horizon(client: TestClient, alice: Account) -> None:
    stiffest = {**QUERY, "inertia_kg_m2": 1e-4, "friction_nms_rad": 10.0, "torque_constant_nm_per_a": 10.0,
                "resistance_ohm": 1e-3, "horizon_s": 60.0}
    response = client.get("/api/optimal/servo", params=stiffest, headers=alice.headers)
    assert response.status_code == 422 and "horizon_s" in response.text and "time constants" in response.text


def test_a_missing_or_unknown_parameter_is_a_422_naming_it(client: TestClient, alice: Account) -> None:
    missing = client.get("/api/optimal/servo", params={k: v for k, v in QUERY.items() if k != "inertia_kg_m2"},
                         headers=alice.headers)
    assert missing.status_code == 422 and "inertia_kg_m2" in missing.text
    unknown = client.get("/api/optimal/servo", params={**QUERY, "inertia": 1}, headers=alice.headers)
    assert unknown.status_code == 422 and "inertia" in unknown.text


def test_a_researcher_may_ask_and_nobody_without_credentials(client: TestClient, services: Services) -> None:
    researcher = make_account(services, clinic="South Clinic", email="rita@south.example", role="researcher")
    assert client.get("/api/optimal/servo", params=QUERY, headers=researcher.headers).status_code == 200
    assert client.get("/api/optimal/servo", params=QUERY).status_code == 401
    operation = client.app.openapi()["paths"]["/api/optimal/servo"]["get"]
    assert operation["x-regenlab-permission"] == "compute"
