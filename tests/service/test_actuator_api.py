"""The crank-slider actuator routes on SQLite and PostgreSQL: the evaluation equals the core's
number for number (and reproduces Table IV), the mechanism's drawing closes on (W1), an infeasible
design is a 200 with its reason, bad input is a 422 naming the field, and a BBO run is an
`actuator_optimize` job whose stored record is the core's run with the same seed, with progress
after every generation, listed for its clinic only."""

from __future__ import annotations

import math

import numpy as np
import orjson
import pytest
from fastapi.testclient import TestClient

from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.services import Services
from regenlab_core.crank_slider.bbo import optimization_record
from regenlab_core.crank_slider.design import evaluate_design
from regenlab_core.crank_slider.gait_input import winter_knee_gait
from regenlab_schema import TABLE_IV_DESIGN, BboSettings
from regenlab_schema.jobs import ActuatorOptimizeParams, JobSpec
from regenlab_worker import kinds
from service_support import Account, make_account

#: the basic model with Table IV on the fast cadence, the paper's Table IV (0.3932 C, 11.94 J per stride)
TABLE_IV_CHARGE_C, TABLE_IV_ENERGY_J = 0.3932, 11.94
SMALL_RUN = {"model": "basic", "population": 30, "generations": 12, "seed": 7}
#: Table IV with ϕ_l such that θ_2 = π − ϕ_l − ϕ_k passes 0 during the stride: a dead centre (W3)
DEAD_CENTRE = TABLE_IV_DESIGN.model_dump() | {"phi_l_rad": 3.0}


def _post(client: TestClient, account: Account, path: str, body: dict[str, object], status: int = 200) -> dict:
    response = client.post(f"/api/actuator/{path}", json=body, headers=account.headers)
    assert response.status_code == status, response.text
    return response.json()


def _as_json(value: object) -> object:
    return orjson.loads(orjson.dumps(value))


def test_the_evaluation_is_the_cores_and_reproduces_table_iv(client: TestClient, alice: Account) -> None:
    got = _post(client, alice, "evaluate", {"model": "basic"})
    expected = evaluate_design("basic", TABLE_IV_DESIGN, winter_knee_gait("fast", 75.0)).to_dict()
    assert got["evaluation"] == _as_json(expected)
    evaluation = got["evaluation"]
    assert evaluation["feasible"] is True and evaluation["reason"] == ""
    assert evaluation["delta_charge_c"] == pytest.approx(TABLE_IV_CHARGE_C, rel=0.05)
    assert evaluation["delta_energy_j"] == pytest.approx(TABLE_IV_ENERGY_J, rel=0.05)
    energy = evaluation["energy_j"]
    parts = sum(energy[name] for name in ("spring_j", "inertia_j", "resistance_j", "friction_j", "capacitor_j"))
    assert abs(energy["human_j"] - parts) < 1e-4 * energy["human_j"]
    assert energy["friction_j"] == 0.0  # the basic model has no friction (W5)
    series = got["series"]
    assert len(series["t_s"]) == len(series["simulated_knee_angle_rad"]) == len(series["u"]) > 100
    tracking = np.subtract(series["simulated_knee_angle_rad"], series["reference_knee_angle_rad"])
    assert np.max(np.abs(tracking)) < 1e-4  # the inversion tracks the basic model (W19)
    assert max(abs(u) for u in series["u"]) == pytest.approx(evaluation["u_max"], rel=0.02)


def test_the_mechanism_closes_on_w1_at_every_knee_angle(client: TestClient, alice: Account) -> None:
    design = TABLE_IV_DESIGN.model_dump()
    geometry = _post(client, alice, "evaluate", {"model": "efficiency", "design": design,
                                                  "fixed": {"offset_c_m": 0.02}})["geometry"]
    angles = geometry["knee_angle_rad"]
    assert len(angles) > 10 and angles == sorted(angles) and all(geometry["feasible"])
    for i, knee in enumerate(angles):
        thigh, offset, crank = (np.array(geometry[key][i]) for key in ("thigh_mount_m", "offset_end_m", "crank_end_m"))
        b = geometry["screw_length_m"][i]
        assert np.linalg.norm(thigh) == pytest.approx(design["d_m"])
        assert np.linalg.norm(crank) == pytest.approx(design["a_m"])
        assert np.linalg.norm(offset - thigh) == pytest.approx(0.02)
        assert np.linalg.norm(crank - offset) == pytest.approx(b, rel=1e-9)
        theta2 = math.pi - design["phi_l_rad"] - knee  # (W2)
        assert geometry["crank_angle_rad"][i] == pytest.approx(theta2)
        cosine = np.dot(thigh, crank) / (design["a_m"] * design["d_m"])
        assert cosine == pytest.approx(math.cos(theta2))  # a is turned from d by θ_2
        screw = (crank - offset) / b
        along_c = (offset - thigh) / 0.02
        assert np.dot(screw, along_c) == pytest.approx(math.cos(design["gamma_rad"]))  # b at γ to c


def test_an_infeasible_design_is_an_answer_with_its_reason(client: TestClient, alice: Account) -> None:
    got = _post(client, alice, "evaluate", {"model": "coulomb", "design": DEAD_CENTRE})
    evaluation = got["evaluation"]
    assert evaluation["feasible"] is False and "dead centre" in evaluation["reason"]
    assert evaluation["delta_charge_c"] is None and got["series"] is None
    crank = got["geometry"]["crank_angle_rad"]
    assert min(crank) < 0.0 < max(crank)  # the drawing shows the crank passing θ_2 = 0


@pytest.mark.parametrize(("path", "body", "field"), [
    ("evaluate", {"design": {"a_m": -0.1}}, "design.a_m"),
    ("evaluate", {"design": {"lead_mm": 5.0}}, "design.lead_mm"),
    ("evaluate", {"model": "viscous"}, "model"),
    ("evaluate", {"body_mass_kg": 5.0}, "body_mass_kg"),
    ("evaluate", {"ballscrew": {"force_driven_efficiency": 0.0}}, "ballscrew.force_driven_efficiency"),
    # found by the fuzz test: R so small that the electrical mode outruns the simulation's RK4 step
    ("evaluate", {"fixed": {"armature_resistance_ohm": 0.001}}, "fixed.armature_resistance_ohm"),
    ("optimizations", {"population": 400, "generations": 300}, "generations"),
    ("optimizations", {"population": 10, "elites": 10}, "elites"),
    ("optimizations", {"seed": -1}, "seed"),
    ("optimizations", {"cadence": "brisk"}, "cadence"),
    ("optimizations", {"selection": "elitist"}, "selection"),
    ("optimizations", {"mutation": "per_gene"}, "mutation"),
])
def test_bad_input_is_a_422_naming_the_field(client: TestClient, services: Services, alice: Account, path: str,
                                              body: dict[str, object], field: str) -> None:
    problem = _post(client, alice, path, body, status=422)
    assert [error["field"] for error in problem["errors"]] == [field]
    assert field in problem["detail"]
    listed = client.get("/api/actuator/optimizations", headers=alice.headers).json()
    assert listed == []  # nothing half-stored


def _run(services: Services, job_id: str) -> str:
    claimed = store.claim(services.session_factory, job_id, "actuator-test", lease_s=120.0)
    assert claimed is not None
    return run_in_process(services.session_factory, claimed, services.settings)


def test_a_bbo_run_is_a_job_whose_record_is_the_cores_run(client: TestClient, services: Services,
                                                          alice: Account) -> None:
    queued = _post(client, alice, "optimizations", SMALL_RUN, status=202)
    assert queued["state"] == "queued" and queued["result"] is None and queued["params"]["seed"] == 7
    assert queued["params"]["elites"] == 2 and queued["params"]["cadence"] == "fast"  # Table I / the paper
    assert _run(services, queued["id"]) == "succeeded"

    got = client.get(f"/api/actuator/optimizations/{queued['id']}", headers=alice.headers).json()
    settings = BboSettings(population=30, generations=12, seed=7)
    expected = _as_json(optimization_record("basic", "fast", 75.0, settings))
    assert got["state"] == "succeeded" and got["progress"] == 100.0 and got["error"] is None
    assert got["result"] == expected and got["best_cost_c"] == expected["best_cost_c"]
    history = got["result"]["cost_history_c"]
    assert len(history) == 13 and all(b <= a for a, b in zip(history, history[1:]))
    assert history[-1] == got["best_cost_c"] == got["result"]["top_designs"][0]["cost_c"]
    assert got["result"]["evaluation"]["delta_charge_c"] == pytest.approx(-got["best_cost_c"], rel=1e-3)
    costs = [top["cost_c"] for top in got["result"]["top_designs"]]
    assert costs == sorted(costs) and len({str(top["design"]) for top in got["result"]["top_designs"]}) == len(costs)
    job = client.get(f"/api/jobs/{queued['id']}", headers=alice.headers).json()
    assert job["kind"] == "actuator_optimize" and job["result"] == expected

    again = _post(client, alice, "optimizations", SMALL_RUN, status=202)
    assert _run(services, again["id"]) == "succeeded"
    second = client.get(f"/api/actuator/optimizations/{again['id']}", headers=alice.headers).json()
    assert second["result"] == got["result"]  # seeded: the same run


def test_a_run_with_mealpys_schemes_is_the_cores_run_with_them(client: TestClient, services: Services,
                                                              alice: Account) -> None:
    schemes = {"selection": "greedy", "mutation": "per_variable"}
    queued = _post(client, alice, "optimizations", SMALL_RUN | schemes, status=202)
    assert queued["params"]["selection"] == "greedy" and queued["params"]["mutation"] == "per_variable"
    assert _run(services, queued["id"]) == "succeeded"
    got = client.get(f"/api/actuator/optimizations/{queued['id']}", headers=alice.headers).json()
    expected = _as_json(optimization_record("basic", "fast", 75.0, BboSettings(population=30, generations=12, seed=7,
                                                                               **schemes)))
    assert got["result"] == expected and got["result"]["settings"]["selection"] == "greedy"
    default = _as_json(optimization_record("basic", "fast", 75.0, BboSettings(population=30, generations=12, seed=7)))
    assert expected["cost_history_c"] != default["cost_history_c"]  # the schemes reach the run


def test_runs_are_listed_for_their_clinic_only(client: TestClient, services: Services, alice: Account,
                                               bob: Account) -> None:
    first = _post(client, alice, "optimizations", SMALL_RUN, status=202)
    assert _run(services, first["id"]) == "succeeded"
    second = _post(client, alice, "optimizations", SMALL_RUN | {"model": "efficiency", "seed": 8}, status=202)
    listed = client.get("/api/actuator/optimizations", headers=alice.headers).json()
    assert [run["id"] for run in listed] == [second["id"], first["id"]]
    assert listed[1]["state"] == "succeeded" and listed[1]["best_cost_c"] < 0 and listed[1]["result"] is None
    assert listed[0]["state"] == "queued" and listed[0]["best_cost_c"] is None
    assert client.get("/api/actuator/optimizations", headers=bob.headers).json() == []
    other = client.get(f"/api/actuator/optimizations/{first['id']}", headers=bob.headers)
    assert other.status_code == 404 and first["id"] in other.json()["detail"]
    researcher = make_account(services, clinic="North", email="rita@north.example", role="researcher")
    assert client.post("/api/actuator/optimizations", json=SMALL_RUN, headers=researcher.headers).status_code == 202


def test_progress_after_every_generation_and_cancellation_between_them() -> None:
    spec = JobSpec(job_id="j", kind="actuator_optimize", lease_owner="o",
                   params=ActuatorOptimizeParams(population=20, generations=8, seed=3).model_dump(mode="json"))
    context = kinds.LocalContext(store=None)  # type: ignore[arg-type]  # the kind reads no trial
    outcome = kinds.run(spec, context)
    assert outcome.outcome == "succeeded" and outcome.result is not None
    generations = [message for _, message in context.reported if message.startswith("generation ")]
    assert [message.split(":")[0] for message in generations] == [f"generation {k} of 8" for k in range(9)]
    history = outcome.result["cost_history_c"]
    assert [float(message.split("best cost ")[1].removesuffix(" C")) for message in generations] == pytest.approx(
        history, rel=1e-5)
    percents = [percent for percent, _ in context.reported]
    assert percents == sorted(percents) and percents[-1] < 100

    checks: list[int] = []
    stopping = kinds.LocalContext(store=None, is_cancelled=lambda: checks.append(1) or len(checks) > 3)  # type: ignore[arg-type]
    assert kinds.run(spec, stopping).outcome == "cancelled"
    assert len([m for _, m in stopping.reported if m.startswith("generation ")]) == 3  # stopped at the 4th check
