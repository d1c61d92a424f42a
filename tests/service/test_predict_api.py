"""`POST /api/trials/{trial_id}/predict` on SQLite and PostgreSQL with real uploaded, analysed
trials: the route's strides are `predict_trial`'s on the same log number for number, a partial
parameters object keeps Table 5.3's other values, bad parameters are 422s naming them, another
clinic's trial is 404 and an unanalysed one 409, more swing-flexion damping lowers peak flexion
on every stride, narrowed limits warn, and a second request re-simulates only."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from regenlab_api.api.routes import predictions as prediction_routes
from regenlab_api.prediction_cache import PredictionBases
from regenlab_api.services import Services
from regenlab_core.logio import McapLayout, read_trial, write_mcap
from regenlab_core.predict import PredictionBasis, predict_trial
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import PWM_DRIVE_PRESETS, ControllerParams
from regenlab_schema.prediction import PredictionLimits, PredictionRecord
from regenlab_schema.quantities import DampingOffsetNmsRad, bounds_of
from service_support import Account, analyze_into_db, make_account, upload

# Every configuration at every speed: one stride of each, in turn
SPEC = TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=3, switch_every=1, seed=21)
GAMMA1 = {"flexion_gamma1_nms_rad_per_m_s": 1.17}


@pytest.fixture(scope="module", params=["per_sample", "block"])
def walk_log(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / f"walk-{request.param}.mcap"
    write_mcap(path, generate_trial(SPEC).samples, McapLayout(encoding=request.param))
    return path


def _analysed(client: TestClient, services: Services, account: Account, log: Path) -> str:
    accepted = upload(client, account, log.read_bytes(), filename=log.name)
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    analyze_into_db(services, trial_id)
    return trial_id


@pytest.fixture
def walk(client: TestClient, services: Services, alice: Account, walk_log: Path) -> str:
    return _analysed(client, services, alice, walk_log)


def _predict(client: TestClient, account: Account, trial_id: str, body: dict[str, Any]) -> Any:
    return client.post(f"/api/trials/{trial_id}/predict", json=body, headers=account.headers)


def _ok(client: TestClient, account: Account, trial_id: str, body: dict[str, Any]) -> dict[str, Any]:
    response = _predict(client, account, trial_id, body)
    assert response.status_code == 200, response.text
    result = response.json()
    assert PredictionRecord.model_validate(result, strict=True).model_dump() == result
    return result


@pytest.mark.parametrize("body", [
    {"parameters": GAMMA1},
    {"parameters": GAMMA1, "configuration": "optimized_swing"},
    {"parameters": {"extension_delta_m_nms_rad_per_m_s": 0.5}, "drive": "table3.2"},
    {},
])
def test_the_routes_strides_are_predict_trials_number_for_number(client: TestClient, alice: Account, walk: str,
                                                                 walk_log: Path, body: dict[str, Any]) -> None:
    result = _ok(client, alice, walk, body)
    drive = PWM_DRIVE_PRESETS.get(body.get("drive", "ideal"))
    expected = predict_trial(read_trial(walk_log), ControllerParams(**body.get("parameters", {})),
                             configuration=body.get("configuration"), drive_model=drive)
    assert len(result["strides"]) == SPEC.strides_per_speed * len(SPEC.speeds_m_s)
    assert result == expected  # every number, the trajectories included, through JSON and back
    assert {"index", "peak_flexion_rad", "terminal_velocity_rad_s", "swing_duration_s", "phases", "knee_angle_rad",
            "damping_knee_nms_rad", "t_s"} <= set(result["strides"][0])


def test_a_partial_parameters_object_keeps_the_other_defaults(client: TestClient, alice: Account, walk: str,
                                                              walk_log: Path) -> None:
    partial = _ok(client, alice, walk, {"parameters": GAMMA1})
    full = _ok(client, alice, walk, {"parameters": ControllerParams(**GAMMA1).model_dump()})
    default = _ok(client, alice, walk, {"parameters": {}})
    assert partial == full
    assert default == _ok(client, alice, walk, {"parameters": ControllerParams().model_dump()})
    assert partial["summary"]["mean_electrical_j"] != default["summary"]["mean_electrical_j"]


def test_a_second_request_re_simulates_only(client: TestClient, services: Services, alice: Account, walk: str,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    built: list[PredictionBasis] = []
    original = prediction_routes.prediction_basis

    def counted(*args: Any, **kwargs: Any) -> PredictionBasis:
        built.append(original(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(prediction_routes, "prediction_basis", counted)
    first = _ok(client, alice, walk, {"parameters": GAMMA1})
    second = _ok(client, alice, walk, {"parameters": {"flexion_gamma1_nms_rad_per_m_s": 0.6}})
    assert len(built) == 1 and len(services.prediction_bases) == 1
    assert first["strides"][0]["peak_flexion_rad"] != second["strides"][0]["peak_flexion_rad"]


def test_the_bases_are_bounded_least_recently_used_first() -> None:
    bases = PredictionBases(max_trials=2)
    made = {key: PredictionBasis(device=None, swings=()) for key in "abc"}  # type: ignore[arg-type]
    for key in ("a", "b"):
        bases.get_or_build(key, lambda key=key: made[key])
    assert bases.get("a") is made["a"]  # a is now the most recently used
    bases.get_or_build("c", lambda: made["c"])
    assert len(bases) == 2 and bases.get("b") is None and bases.get("a") is made["a"]
    assert bases.get_or_build("a", lambda: pytest.fail("a is kept: not rebuilt")) is made["a"]


@pytest.mark.parametrize("parameter", ["flexion_gamma0_nms_rad", "flexion_gamma1_nms_rad_per_m_s"])
def test_more_swing_flexion_damping_lowers_peak_flexion_on_every_stride(client: TestClient, alice: Account, walk: str,
                                                                         parameter: str) -> None:
    default = getattr(ControllerParams(), parameter)
    softer = _ok(client, alice, walk, {"configuration": "baseline"})
    stiffer = _ok(client, alice, walk, {"configuration": "baseline", "parameters": {parameter: default + 0.5}})
    for a, b in zip(softer["strides"], stiffer["strides"], strict=True):
        assert a["index"] == b["index"]
        assert b["peak_flexion_rad"] < a["peak_flexion_rad"] - math.radians(0.5), (parameter, a["index"])


def test_narrowed_limits_warn_on_every_stride(client: TestClient, alice: Account, walk: str) -> None:
    default = _ok(client, alice, walk, {})
    assert not [w for w in default["warnings"] if "peak flexion" in w]
    narrow = PredictionLimits(peak_flexion_min_rad=math.radians(80.0), peak_flexion_max_rad=math.radians(90.0),
                              terminal_velocity_max_rad_s=math.radians(1.0))
    warned = _ok(client, alice, walk, {"limits": narrow.model_dump()})
    for stride in warned["strides"]:
        peak = math.degrees(stride["peak_flexion_rad"])
        assert f"stride {stride['index']}: predicted peak flexion {peak:.1f}° is outside 80–90°" in warned["warnings"]
        assert any(w.startswith(f"stride {stride['index']}: predicted terminal extension velocity")
                   for w in warned["warnings"])


def test_unknown_and_out_of_range_parameters_are_422_naming_them(client: TestClient, alice: Account,
                                                                  walk: str) -> None:
    unknown = _predict(client, alice, walk, {"parameters": {"flexion_gamma9": 1.0}})
    assert unknown.status_code == 422 and unknown.headers["content-type"].startswith("application/problem+json")
    assert [error["field"] for error in unknown.json()["errors"]] == ["parameters.flexion_gamma9"]
    bounds = bounds_of(DampingOffsetNmsRad)
    far = _predict(client, alice, walk, {"parameters": {"flexion_gamma0_nms_rad": 1e3}})
    assert far.status_code == 422
    (error,) = far.json()["errors"]
    assert error["field"] == "parameters.flexion_gamma0_nms_rad"
    assert error["message"] == bounds.message(1e3) and str(bounds) in far.json()["detail"]
    for body, field in (({"drive": "table9"}, "drive"), ({"configuration": "fast_swing"}, "configuration"),
                        ({"limits": {"peak_flexion_min_rad": 1.2, "peak_flexion_max_rad": 1.0}}, "limits"),
                        ({"parameters": {"axial_force_f0_n": 500.0}}, "parameters"), ({"speed": 1.0}, "speed")):
        response = _predict(client, alice, walk, body)
        assert response.status_code == 422, (body, response.text)
        assert [error["field"] for error in response.json()["errors"]] == [field], body


def test_a_drive_with_another_motor_is_refused_naming_both(client: TestClient, alice: Account, walk: str) -> None:
    response = _predict(client, alice, walk, {"drive": "table4.1"})
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["field"] == "drive" and [error["field"] for error in body["errors"]] == ["drive"]
    assert "'table4.1'" in body["detail"] and "the device's motor" in body["detail"]


def test_another_clinics_trial_looks_like_a_missing_one(client: TestClient, services: Services, alice: Account,
                                                        bob: Account, walk_log: Path) -> None:
    theirs = _analysed(client, services, bob, walk_log)
    missing = "0" * 32
    answers = {}
    for trial_id in (theirs, missing):
        response = _predict(client, alice, trial_id, {"parameters": GAMMA1})
        assert response.status_code == 404, response.text
        body = response.json()
        answers[trial_id] = (body["code"], body["title"], body["detail"].replace(trial_id, "<id>"))
    assert answers[theirs] == answers[missing] == ("not_found", "Not found", "no trial with id '<id>'")
    assert _predict(client, bob, theirs, {"parameters": GAMMA1}).status_code == 200


def test_a_trial_not_analysed_yet_is_a_conflict(client: TestClient, alice: Account, walk_log: Path) -> None:
    queued = upload(client, alice, walk_log.read_bytes(), filename="queued.mcap").json()["trial_id"]
    response = _predict(client, alice, queued, {"parameters": GAMMA1})
    assert response.status_code == 409 and response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert body["code"] == "trial_not_analyzed" and body["field"] == "trial_id" and "queued" in body["detail"]


def test_a_researcher_may_predict(client: TestClient, services: Services, walk: str) -> None:
    researcher = make_account(services, clinic="North Clinic", email="rita@north.example", role="researcher")
    assert _ok(client, researcher, walk, {"parameters": GAMMA1})["summary"]["n_strides"] == 9
