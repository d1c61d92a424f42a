"""The drive designer routes: every number equals the core's for the same inputs; bad or
oversize inputs are 422 problems naming the field; downloads carry the same table."""

from __future__ import annotations

import json
import re
import threading
from dataclasses import asdict

import numpy as np
import orjson
import pytest
from fastapi.testclient import TestClient

from regenlab_api.api.routes import drive as drive_routes
from regenlab_api.services import Services
from regenlab_core import ParameterError, RegenLabError
from regenlab_core.pwm import lookup, metrics, surfaces
from regenlab_core.pwm.damping_emulation import (
    EMULATION_CONTROLLER_PRESETS,
    DampingRig,
    EmulationController,
    EmulationScenario,
    short_circuit_damping_limit,
)
from regenlab_core.pwm.emulation_linear import default_damping_grid, root_locus, stability_limit
from regenlab_core.pwm.emulation_sim import simulate_conventional, simulate_passive
from regenlab_core.pwm.emulation_summary import summarize_run
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams
from service_support import Account

TABLE_4_1 = PWM_DRIVE_PRESETS["table4.1"]
TABLE_3_2 = PWM_DRIVE_PRESETS["table3.2"]
SHORT_SCENARIO = {"frequency_hz": 5.0, "damping_nms_rad": 0.1, "damping_after_nms_rad": 1.5,
                  "step_time_s": 0.3, "duration_s": 0.6}
SMALL_TABLE = {"current_max_a": 1.5, "n_current": 40, "velocity_max_rad_s": 900.0, "n_velocity": 25}


def _drive(params: PwmDriveParams, **changes: float) -> dict[str, object]:
    return {**params.model_dump(mode="json"), **changes}


def _json(value: object) -> object:
    """What the value looks like after a JSON round trip (non-finite floats become null)."""
    return orjson.loads(orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY))


def _post(client: TestClient, account: Account, path: str, body: dict[str, object]) -> dict[str, object]:
    response = client.post(f"/api/drive/{path}", json=body, headers=account.headers)
    assert response.status_code == 200, response.text
    return response.json()


def _problem(client: TestClient, account: Account, path: str, body: dict[str, object]) -> dict[str, object]:
    response = client.post(f"/api/drive/{path}", json=body, headers=account.headers)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/problem+json"
    return response.json()


def test_presets_are_the_core_sets(client: TestClient, alice: Account) -> None:
    body = client.get("/api/drive/presets", headers=alice.headers).json()
    assert {item["id"]: PwmDriveParams.model_validate(item["params"]) for item in body["drives"]} == PWM_DRIVE_PRESETS
    assert body["controllers"] == {name: asdict(gains) for name, gains in EMULATION_CONTROLLER_PRESETS.items()}
    assert body["rig"] == {name: value for name, value in asdict(DampingRig()).items() if name != "lever_arm_m"}
    cases = {case["id"]: case for case in body["emulation_cases"]}
    assert set(cases) == {"fig4.4", "fig4.5"}
    assert EmulationScenario(**cases["fig4.5"]["scenario"]) == EmulationScenario()


def test_surface_equals_the_core(client: TestClient, alice: Account) -> None:
    options = {"omega_max_rad_s": 1500.0, "omega_points": 31, "duty_points": 21, "boundary_points": 17,
               "output_speed_max_rad_s": 20.0, "speed_points": 41, "duty_levels": [0.25, 0.5, 0.75]}
    shown = _post(client, alice, "surface", {"drive": _drive(TABLE_4_1), **options})
    expected_surface = surfaces.damping_surface(TABLE_4_1, omega_max_rad_s=1500.0, omega_points=31, duty_points=21,
                                                boundary_points=17)
    expected_region = surfaces.torque_velocity_region(TABLE_4_1, output_speed_max_rad_s=20.0, speed_points=41,
                                                      duty_levels=[0.25, 0.5, 0.75])
    assert shown["surface"] == _json(expected_surface.to_dict())
    assert shown["torque_velocity"] == _json(expected_region.to_dict())
    assert np.asarray(shown["surface"]["damping_nms_rad"]).shape == (31, 21)


def test_surface_defaults_gzip_and_cache(client: TestClient, alice: Account, monkeypatch: pytest.MonkeyPatch) -> None:
    body = {"drive": _drive(TABLE_3_2)}
    raw = client.post("/api/drive/surface", json=body, headers={**alice.headers, "Accept-Encoding": "identity"})
    assert raw.status_code == 200 and "content-encoding" not in raw.headers
    assert raw.json()["surface"] == _json(surfaces.damping_surface(TABLE_3_2).to_dict())
    assert raw.json()["torque_velocity"] == _json(surfaces.torque_velocity_region(TABLE_3_2).to_dict())
    packed = client.post("/api/drive/surface", json=body, headers={**alice.headers, "Accept-Encoding": "gzip"})
    assert packed.status_code == 200 and packed.headers["content-encoding"] == "gzip"
    assert packed.content == raw.content  # httpx has decoded the gzip body

    def not_again(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the cached body should have been served")

    monkeypatch.setattr(surfaces, "damping_surface", not_again)
    for encoding in ("identity", "gzip"):
        again = client.post("/api/drive/surface", json=body, headers={**alice.headers, "Accept-Encoding": encoding})
        assert again.status_code == 200 and again.content == raw.content


def test_metrics_equal_the_core(client: TestClient, alice: Account) -> None:
    drive = TABLE_3_2.model_copy(update={"supply_voltage_v": 18.0, "pwm_frequency_hz": 20e3})
    shown = _post(client, alice, "metrics", {"drive": _drive(drive), "omega_design_rad_s": 500.0})
    assert shown["design"] == _json(metrics.controllability_metrics(drive, 500.0).to_dict())
    voltage = metrics.supply_voltage_sweep(drive, pwm_frequency_hz=20e3, omega_design_rad_s=500.0)
    frequency = metrics.pwm_frequency_sweep(drive, supply_voltage_v=18.0, omega_design_rad_s=500.0)
    assert shown["supply_voltage"] == _json(voltage.to_dict())
    assert shown["pwm_frequency"] == _json(frequency.to_dict())
    assert shown["supply_voltage"]["values"][0] == 1.0 and shown["supply_voltage"]["values"][-1] == 48.0
    assert shown["pwm_frequency"]["values"][0] == 50.0 and shown["pwm_frequency"]["values"][-1] == pytest.approx(200e3)


def _expected_run(run: object, rig: DampingRig, every: int) -> dict[str, object]:
    summary = summarize_run(run, rig)  # type: ignore[arg-type]
    return _json({"trace": run.to_dict(every=every),  # type: ignore[attr-defined]
                  "summary": {**asdict(summary), "final_amplitude_ratio": summary.final_amplitude_ratio}})


def test_emulation_equals_the_core(client: TestClient, alice: Account) -> None:
    shown = _post(client, alice, "emulation", {"controller_preset": "high", "scenario": SHORT_SCENARIO,
                                               "max_points": 500, "locus_points": 50})
    rig, controller = DampingRig(), EMULATION_CONTROLLER_PRESETS["high"]
    scenario = EmulationScenario(**SHORT_SCENARIO)
    every = drive_routes.decimation(scenario.duration_s, scenario.output_step_s, 500)
    assert shown["decimation"] == every == 7  # 3001 samples -> 429 per trace
    assert len(shown["passive"]["trace"]["time_s"]) <= 500
    conventional = simulate_conventional(TABLE_4_1, rig, controller, scenario)
    assert shown["conventional"] == _expected_run(conventional, rig, every)
    assert shown["passive"] == _expected_run(simulate_passive(TABLE_4_1, rig, controller, scenario), rig, every)
    locus = root_locus(default_damping_grid(TABLE_4_1, 50), TABLE_4_1, rig, controller)
    assert shown["root_locus"] == _json(locus.to_dict())
    assert shown["b_crit_nms_rad"] == stability_limit(TABLE_4_1, rig, controller)
    assert shown["b_max_nms_rad"] == short_circuit_damping_limit(TABLE_4_1)
    assert shown["b_max_nms_rad"] == TABLE_4_1.output_short_circuit_damping_nms_rad
    assert shown["controller"] == asdict(controller)
    assert 1.0 < shown["b_crit_nms_rad"] < shown["b_max_nms_rad"]  # section 4.3.2: unstable below B_MAX


def test_emulation_with_explicit_values(client: TestClient, alice: Account) -> None:
    gains = {"proportional_gain_per_a": 0.01, "integral_gain_per_a_s": 30.0, "velocity_filter_time_constant_s": 4e-3,
             "reference_delay_s": 0.0, "duty_delay_s": 0.0}
    rig_values = {"inertia_kg_m2": 0.003, "damping_nms_rad": 0.02, "coulomb_friction_nm": 0.01}
    scenario_values = {**SHORT_SCENARIO, "step_time_s": None, "include_coulomb_friction": True}
    shown = _post(client, alice, "emulation", {"drive": _drive(TABLE_4_1, supply_voltage_v=20.0), "rig": rig_values,
                                               "controller": gains, "scenario": scenario_values, "locus_points": 20})
    drive = TABLE_4_1.model_copy(update={"supply_voltage_v": 20.0})
    rig, controller = DampingRig(**rig_values), EmulationController(**gains)
    scenario = EmulationScenario(**scenario_values)
    assert shown["passive"] == _expected_run(simulate_passive(drive, rig, controller, scenario), rig, 2)
    assert shown["conventional"]["summary"] == _expected_run(
        simulate_conventional(drive, rig, controller, scenario), rig, 2)["summary"]
    assert shown["b_crit_nms_rad"] == stability_limit(drive, rig, controller)


def test_lookup_table_json_download(client: TestClient, alice: Account) -> None:
    drive = TABLE_4_1.model_copy(update={"name": "rig knee / v2"})
    response = client.post("/api/drive/lookup-table?format=json",
                           json={"drive": _drive(drive), "resolution": SMALL_TABLE}, headers=alice.headers)
    assert response.status_code == 200 and response.headers["content-type"] == "application/json"
    assert response.headers["content-disposition"] == 'attachment; filename="regenlab-feedforward-rig-knee-v2.json"'
    table = lookup.build_table(drive, lookup.TableAxes(**SMALL_TABLE))
    shown = response.json()
    assert shown == _json(lookup.table_to_dict(table))
    assert np.asarray(shown["duty"]).shape == (40, 25)
    assert shown["report"]["table"]["max_abs_current_error_a"] == table.report.table.max_abs_current_error_a
    parsed = lookup.table_from_dict(shown)
    assert np.array_equal(lookup.quantised_duty(parsed), lookup.quantised_duty(table))


def test_lookup_table_c_header(client: TestClient, alice: Account) -> None:
    response = client.post("/api/drive/lookup-table?format=c",
                           json={"drive": _drive(TABLE_3_2), "resolution": SMALL_TABLE}, headers=alice.headers)
    assert response.status_code == 200 and response.headers["content-type"].startswith("text/x-c")
    assert response.headers["content-disposition"] == 'attachment; filename="regenlab-feedforward-table3.2.h"'
    header = response.text
    table = lookup.build_table(TABLE_3_2, lookup.TableAxes(**SMALL_TABLE))
    assert header == lookup.to_c_header(table)
    assert "#define REGENLAB_FF_N_CURRENT 40\n" in header and "#define REGENLAB_FF_N_VELOCITY 25\n" in header
    body = re.search(r"REGENLAB_FF_DUTY\[REGENLAB_FF_N_CURRENT\]\[REGENLAB_FF_N_VELOCITY\] = \{(.*?)\n\};",
                     header, re.S)
    assert body is not None
    rows = [json.loads("[" + row + "]") for row in re.findall(r"\{([-0-9,]+)\}", body.group(1))]
    assert np.array_equal(np.asarray(rows), lookup.quantised_duty(table))
    report = table.report
    assert f"table cells max |di| {report.table.max_abs_current_error_a:.3g} A" in header


def test_every_drive_route_needs_credentials(client: TestClient) -> None:
    assert client.get("/api/drive/presets").status_code == 401
    for path in ("surface", "metrics", "emulation", "lookup-table?format=c"):
        response = client.post(f"/api/drive/{path}", json={})
        assert response.status_code == 401, path
        assert response.headers["content-type"] == "application/problem+json"


@pytest.mark.parametrize(("path", "body", "field"), [
    ("surface", {"drive": {"inductance_h": -1e-6}}, "drive.inductance_h"),
    ("surface", {"drive": {"inductance": 1e-6}}, "drive.inductance"),
    ("metrics", {"drive": {"supply_voltage_v": "lots"}}, "drive.supply_voltage_v"),
    ("metrics", {"omega_design_rad_s": 0}, "omega_design_rad_s"),
    ("emulation", {"drive": {"winding_resistance_ohm": 0}}, "drive.winding_resistance_ohm"),
    ("emulation", {"controller_preset": "sporty"}, "controller_preset"),
    ("emulation", {"controller_preset": "high", "controller": {}}, "controller"),
    ("emulation", {"controller": {"proportional_gain_per_a": 5.0}}, "controller.proportional_gain_per_a"),
    ("lookup-table", {"resolution": {"current_max_a": -2}}, "resolution.current_max_a"),
])
def test_bad_inputs_name_the_field(client: TestClient, alice: Account, path: str, body: dict[str, object],
                                   field: str) -> None:
    problem = _problem(client, alice, path, body)
    assert problem["code"] == "invalid_request"
    assert [error["field"] for error in problem["errors"]] == [field]
    assert problem["detail"].startswith(f"{field}: ")


@pytest.mark.parametrize("speed", [5e-324, 1e-200, 0.0])
def test_metrics_with_a_denormal_or_tiny_design_speed_is_a_422(client: TestClient, alice: Account,
                                                               speed: float) -> None:
    # 5e-324 squared is 0: P_E(IDEAL) of (3.25) was zero and S_P a ZeroDivisionError, a 500
    problem = _problem(client, alice, "metrics", {"omega_design_rad_s": speed})
    assert problem["errors"] == [{"field": "omega_design_rad_s",
                                  "message": f"{speed!r} is outside the allowed range [0.01, 100000] rad/s"}]


@pytest.mark.parametrize(("error", "expected"), [
    (RegenLabError("the solver gave up"), {"code": "computation_failed", "detail": "the solver gave up"}),
    (ParameterError("nodes", "too few"), {"code": "invalid_request", "detail": "nodes: too few", "field": "nodes"}),
])
def test_every_core_error_is_a_422_problem(client: TestClient, alice: Account, monkeypatch: pytest.MonkeyPatch,
                                           error: RegenLabError, expected: dict[str, str]) -> None:
    def fail(*_args: object, **_kwargs: object) -> None:
        raise error

    monkeypatch.setattr(drive_routes.pwm_metrics, "controllability_metrics", fail)
    problem = _problem(client, alice, "metrics", {"omega_design_rad_s": 701.0})
    assert {key: problem[key] for key in expected} == expected


def test_errors_found_by_the_core_name_the_field(client: TestClient, alice: Account) -> None:
    problem = _problem(client, alice, "emulation", {"scenario": {"duration_s": 1.0, "step_time_s": 2.0}})
    assert problem["field"] == "scenario.step_time_s" and problem["errors"][0]["field"] == "scenario.step_time_s"
    assert problem["detail"].startswith("scenario.step_time_s: 2.0 is outside the allowed range")
    problem = _problem(client, alice, "surface", {"duty_levels": [0.5, 1.5]})
    assert [error["field"] for error in problem["errors"]] == ["duty_levels.1"]
    assert problem["detail"] == "duty_levels.1: 1.5 is outside the allowed range [0, 1]"


@pytest.mark.parametrize(("path", "body", "field"), [
    ("surface", {"omega_points": 202}, "omega_points"),
    ("surface", {"duty_points": 10_000}, "duty_points"),
    ("surface", {"duty_levels": [0.5] * 20}, "duty_levels"),
    ("emulation", {"scenario": {"duration_s": 30.0}}, "scenario.duration_s"),
    ("emulation", {"scenario": {"frequency_hz": 500.0}}, "scenario.frequency_hz"),
    ("emulation", {"max_points": 1_000_000}, "max_points"),
    ("lookup-table", {"resolution": {"n_current": 4096}}, "resolution.n_current"),
    ("lookup-table", {"resolution": {"n_current": 1024, "n_velocity": 512}}, "resolution.n_velocity"),
    ("lookup-table", {"resolution": {"n_current": 1024}}, "resolution.n_velocity"),
])
def test_oversize_requests_are_refused(client: TestClient, alice: Account, path: str, body: dict[str, object],
                                       field: str) -> None:
    problem = _problem(client, alice, path, body)
    assert [error["field"] for error in problem["errors"]] == [field]


def test_busy_when_every_compute_slot_is_taken(client: TestClient, alice: Account, services: Services,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(drive_routes, "COMPUTE_WAIT_S", 0.0)
    slots = services.extras.setdefault(drive_routes.COMPUTE_SLOTS_KEY,
                                       threading.BoundedSemaphore(drive_routes.COMPUTE_SLOTS))
    assert isinstance(slots, threading.BoundedSemaphore)
    for _ in range(drive_routes.COMPUTE_SLOTS):
        assert slots.acquire(blocking=False)
    try:
        response = client.post("/api/drive/metrics", json={}, headers=alice.headers)
        assert response.status_code == 503 and response.json()["code"] == "drive_busy"
    finally:
        for _ in range(drive_routes.COMPUTE_SLOTS):
            slots.release()
    assert client.post("/api/drive/metrics", json={}, headers=alice.headers).status_code == 200
