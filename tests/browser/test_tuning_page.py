"""In headless Chromium: the tuning page of a patient with a generated 20-stride trial.  Moving
γ1 up redraws the prediction (the plotted peaks, the summary and the swing regeneration are the
API's for the same parameters, exactly) and lowers every stride's peak flexion; a narrowed
window brings the API's warnings; a saved revision shows in the history with the API's diff
against its parent; a value outside its range shows the server's message beside its control.
The round trip of a change (input to drawn) is measured and printed."""

from __future__ import annotations

import json
import re
import statistics
import time
from pathlib import Path
from typing import Any

import pytest

from regenlab_api import crud
from regenlab_api.config import Settings
from regenlab_api.db import make_engine, make_session_factory
from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client

JOB_TIMEOUT_MS = 180_000
PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1000}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=20, switch_every=20, configurations=("optimized_swing",), seed=31)
GAMMA1 = "flexion_gamma1_nms_rad_per_m_s"
DELTA_M = "extension_delta_m_nms_rad_per_m_s"
ROUND_TRIPS = 10
#: A bound for a change's round trip that holds on a loaded two-core machine (the target is 150 ms).
ROUND_TRIP_MEDIAN_BOUND_MS = 1500.0


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "twenty_strides.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def _patient_with_trial(page, context, server: LiveServer, log: Path) -> tuple[str, str]:
    with session_client(context, server) as api:
        patient = api.post("/api/patients", json={"code": "TUNE-01", "body_mass_kg": 80.0, "side": "left"})
        assert patient.status_code == 201, patient.text
        patient_id = patient.json()["id"]
        accepted = api.post("/api/trials", data={"patient_id": patient_id},
                            files={"file": (log.name, log.read_bytes(), "application/octet-stream")})
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    page.goto(f"{server.base_url}/trials/{trial_id}")
    page.locator('[data-testid="trial-status"][data-status="analyzed"]').wait_for(timeout=JOB_TIMEOUT_MS)
    return patient_id, trial_id


def _answered(page, after: int) -> int:
    """Wait until the page has drawn the answer to its newest request, later than `after`; its number."""
    page.wait_for_function(
        """after => { const s = document.querySelector('[data-testid="tuning-status"]');
             return s && s.dataset.state !== 'loading' && Number(s.dataset.generation) > after
               && s.dataset.answered === s.dataset.generation; }""", arg=after, timeout=PAGE_TIMEOUT_MS)
    return int(page.get_by_test_id("tuning-status").get_attribute("data-generation"))


def _page_parameters(page, names: list[str]) -> dict[str, float]:
    return {name: float(page.get_by_test_id(f"param-{name}").input_value()) for name in names}


def _page_limits(page) -> dict[str, float]:
    names = ("peak_flexion_min_rad", "peak_flexion_max_rad", "terminal_velocity_max_rad_s")
    return {name: float(page.get_by_test_id(f"limit-{name}").input_value()) for name in names}


def _api_prediction(api, trial_id: str, parameters: dict[str, float], limits: dict[str, float]) -> dict[str, Any]:
    response = api.post(f"/api/trials/{trial_id}/predict", json={"parameters": parameters, "limits": limits})
    assert response.status_code == 200, response.text
    return response.json()


def _plotted(page) -> dict[str, Any]:
    knee, damping = page.get_by_test_id("tuning-knee"), page.get_by_test_id("tuning-damping")
    regeneration = page.get_by_test_id("tuning-regeneration")
    return {
        "peaks": json.loads(knee.get_attribute("data-peak-knee-angle-rad")),
        "knee_damping": json.loads(damping.get_attribute("data-peak-knee-damping-nms-rad")),
        "motor_damping": json.loads(damping.get_attribute("data-peak-motor-damping-nms-rad")),
        "mean_peak": float(page.get_by_test_id("tuning-mean-peak-flexion").get_attribute("data-value")),
        "mean_electrical": float(page.get_by_test_id("tuning-mean-electrical").get_attribute("data-value")),
        "flexion_j": float(regeneration.get_attribute("data-swing-flexion-predicted-j")),
        "extension_j": float(regeneration.get_attribute("data-swing-extension-predicted-j")),
        "warnings": page.locator('[data-testid="tuning-warnings"] li').all_inner_texts(),
    }


def _expected(prediction: dict[str, Any]) -> dict[str, Any]:
    strides = prediction["strides"]
    return {
        "peaks": [max(s["knee_angle_rad"]) for s in strides],
        "knee_damping": [max(s["damping_knee_nms_rad"]) for s in strides],
        "motor_damping": [max(s["damping_motor_nms_rad"]) for s in strides],
        "mean_peak": prediction["summary"]["mean_peak_flexion_rad"],
        "mean_electrical": prediction["summary"]["mean_electrical_j"],
        "flexion_j": sum(s["phases"]["swing_flexion"]["electrical_j"] for s in strides) / len(strides),
        "extension_j": sum(s["phases"]["swing_extension"]["electrical_j"] for s in strides) / len(strides),
        "warnings": prediction["warnings"],
    }


def test_tuning_page_predicts_saves_and_explains(browser, live_server: LiveServer, trial_log: Path,
                                                 tmp_path: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        patient_id, trial_id = _patient_with_trial(page, context, live_server, trial_log)
        page.get_by_test_id("tuning-link").click()
        page.wait_for_url(re.compile(rf"/patients/{patient_id}/tuning\?trial={trial_id}$"), timeout=PAGE_TIMEOUT_MS)
        generation = _answered(page, 0)
        with session_client(context, live_server) as api:
            schema = api.get("/api/parameter-schema").json()
            names = list(schema["properties"])
            assert page.get_by_test_id("tuning-trial").input_value() == trial_id
            # one control per parameter, with its unit and clinical range from the schema
            for name, field in schema["properties"].items():
                low, high = field["x-clinical-range"]
                slider = page.get_by_test_id(f"param-slider-{name}")
                assert (float(slider.get_attribute("min")), float(slider.get_attribute("max"))) == (low, high)
                assert float(page.get_by_test_id(f"param-{name}").input_value()) == field["default"]
                assert f"[{field['x-unit']}]" in page.get_by_test_id(f"param-row-{name}").inner_text()

            limits = _page_limits(page)
            assert limits == api.get("/api/clinic/policy").json()["policy"]["prediction_limits"]
            before = _api_prediction(api, trial_id, _page_parameters(page, names), limits)
            assert len(before["strides"]) >= 19
            assert _plotted(page) == _expected(before)
            assert page.get_by_test_id("tuning-no-warnings").is_visible()

            # γ1 up by 40 slider steps: every change re-requested, the superseded ones aborted
            slider = page.get_by_test_id(f"param-slider-{GAMMA1}")
            slider.focus()
            for _ in range(40):
                slider.press("ArrowRight")
            generation = _answered(page, generation)
            raised = _page_parameters(page, names)
            assert raised[GAMMA1] > schema["properties"][GAMMA1]["default"] + 0.25
            after = _api_prediction(api, trial_id, raised, limits)
            shown = _plotted(page)
            assert shown == _expected(after)
            assert all(high < low for high, low in zip(shown["peaks"], _expected(before)["peaks"], strict=True))
            print(f"40 slider steps: {page.get_by_test_id('tuning-status').get_attribute('data-aborted')} requests aborted")

            # a window narrowed above every predicted peak: the API's warnings, one per stride
            floor = max(shown["peaks"]) + 0.01
            page.get_by_test_id("limit-peak_flexion_min_rad").fill(repr(floor))
            generation = _answered(page, generation)
            narrowed = _api_prediction(api, trial_id, raised, _page_limits(page))
            assert _plotted(page)["warnings"] == narrowed["warnings"]
            assert len(narrowed["warnings"]) >= len(narrowed["strides"])
            page.get_by_test_id("limit-peak_flexion_min_rad").fill(repr(limits["peak_flexion_min_rad"]))
            generation = _answered(page, generation)

            # the round trip of a change, input to drawn, on the 20-stride trial
            round_trips = []
            for k in range(ROUND_TRIPS):
                page.get_by_test_id(f"param-{GAMMA1}").fill(repr(round(0.95 + 0.05 * k, 4)))
                generation = _answered(page, generation)
                round_trips.append(float(page.get_by_test_id("tuning-status").get_attribute("data-round-trip-ms")))
            median = statistics.median(round_trips)
            print(f"tuning round trip over {ROUND_TRIPS} changes of a {len(after['strides'])}-stride trial: median "
                  f"{median:.0f} ms, min {min(round_trips):.0f} ms, max {max(round_trips):.0f} ms (target 150 ms)")
            assert median < ROUND_TRIP_MEDIAN_BOUND_MS
            server_ms = []
            for k in range(ROUND_TRIPS):
                started = time.perf_counter()
                _api_prediction(api, trial_id, {**raised, GAMMA1: 0.95 + 0.05 * k}, limits)
                server_ms.append(1000 * (time.perf_counter() - started))
            print(f"the same requests from the test's HTTP client: median {statistics.median(server_ms):.0f} ms, "
                  f"max {max(server_ms):.0f} ms")

            # save: revision 1 (no parent), then revision 2 changing δ_M only, diffed against 1
            page.get_by_test_id(f"param-{GAMMA1}").fill("1.2")
            generation = _answered(page, generation)
            page.get_by_test_id("revision-label").fill("γ1 up")
            page.get_by_test_id("revision-comment").fill("less swing flexion")
            page.get_by_test_id("revision-save").click()
            page.locator('[data-testid="revision-saved"]').wait_for(timeout=PAGE_TIMEOUT_MS)
            first_id = page.get_by_test_id("revision-saved").get_attribute("data-id")
            assert page.get_by_test_id("revision-diff-none").is_visible()
            page.get_by_test_id(f"param-{DELTA_M}").fill("0.5")
            generation = _answered(page, generation)
            page.get_by_test_id("revision-label").fill("δ_M halved")
            page.get_by_test_id("revision-save").click()
            page.locator(f'[data-testid="revision-saved"]:not([data-id="{first_id}"])').wait_for(timeout=PAGE_TIMEOUT_MS)
            second_id = page.get_by_test_id("revision-saved").get_attribute("data-id")
            history = api.get(f"/api/patients/{patient_id}/parameter-sets").json()
            assert [row["id"] for row in history] == [second_id, first_id]
            assert history[0]["parent_id"] == first_id and history[1]["parameters"][GAMMA1] == 1.2
            items = page.locator('[data-testid="revision-history"] > li')
            assert [items.nth(k).get_attribute("data-id") for k in range(items.count())] == [second_id, first_id]
            assert "δ_M halved" in items.nth(0).inner_text() and "less swing flexion" in items.nth(1).inner_text()
            diff = api.get(f"/api/parameter-sets/{second_id}/diff").json()
            assert diff["changed"] == {DELTA_M: {"from": 1.0, "to": 0.5}}
            table = page.get_by_test_id("revision-diff")
            table.wait_for(timeout=PAGE_TIMEOUT_MS)
            assert int(table.get_attribute("data-changed")) == 1
            row = page.get_by_test_id(f"diff-row-{DELTA_M}")
            assert (float(row.get_attribute("data-from")), float(row.get_attribute("data-to"))) == (1.0, 0.5)
            # any revision against any other: revision 1 against revision 2
            page.get_by_test_id("diff-against").select_option(second_id)
            page.get_by_test_id("revision-diff-1").click()
            page.locator(f'[data-testid="revision-diff"][data-id="{first_id}"][data-against="{second_id}"]').wait_for(
                timeout=PAGE_TIMEOUT_MS)
            backwards = api.get(f"/api/parameter-sets/{first_id}/diff", params={"against": second_id}).json()
            assert backwards["changed"] == {DELTA_M: {"from": 0.5, "to": 1.0}}
            row = page.get_by_test_id(f"diff-row-{DELTA_M}")
            assert (float(row.get_attribute("data-from")), float(row.get_attribute("data-to"))) == (0.5, 1.0)

            # outside the physical bounds: the prediction's 422, beside γ1
            page.get_by_test_id(f"param-{GAMMA1}").fill("500")
            generation = _answered(page, generation)
            refused = api.post(f"/api/trials/{trial_id}/predict", json={"parameters": {GAMMA1: 500}})  # as the page sends it
            assert refused.status_code == 422
            message = page.get_by_test_id(f"param-error-{GAMMA1}")
            assert message.is_visible() and refused.json()["errors"][0]["message"] in message.inner_text()
            assert GAMMA1 in message.inner_text()
            assert page.get_by_test_id("tuning-status").get_attribute("data-state") == "error"
            # inside them but outside the clinical range: predicted, but the save's 422 beside γ1
            high = schema["properties"][GAMMA1]["x-clinical-range"][1]
            page.get_by_test_id(f"param-{GAMMA1}").fill(repr(high + 0.1))
            generation = _answered(page, generation)
            assert not message.is_visible()
            page.get_by_test_id("revision-label").fill("too much")
            page.get_by_test_id("revision-save").click()
            page.get_by_test_id("revision-save-error").wait_for(timeout=PAGE_TIMEOUT_MS)
            message.wait_for(state="visible", timeout=PAGE_TIMEOUT_MS)
            assert "outside the clinical range" in message.inner_text()
            assert len(api.get(f"/api/patients/{patient_id}/parameter-sets").json()) == 2
        page.screenshot(path=str(tmp_path / "tuning_page.png"), full_page=True)
    finally:
        context.close()


def _researcher(server: LiveServer) -> str:
    """A researcher of the clinician's clinic, written to the server's database."""
    email = "researcher@browser.test"
    engine = make_engine(Settings(regenlab_data_dir=server.data_dir, database_url=""))
    try:
        with make_session_factory(engine)() as session:
            clinician = crud.find_user(session, email=server.email)
            assert clinician is not None
            crud.create_user(session, clinic=crud.clinic_of(session, clinician.clinic_id), email=email,
                             password=server.password, role="researcher")
            session.commit()
    finally:
        engine.dispose()
    return email


def test_a_researcher_sees_why_saving_is_disabled(browser, live_server: LiveServer) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        with session_client(context, live_server) as api:
            patient = api.post("/api/patients", json={"code": "TUNE-02", "body_mass_kg": 70.0, "side": "right"})
        assert patient.status_code == 201, patient.text
        page.get_by_test_id("logout").click()
        page.wait_for_url(re.compile(r"/login"), timeout=PAGE_TIMEOUT_MS)
        email = _researcher(live_server)
        log_in(page, live_server, email)
        page.goto(f"{live_server.base_url}/patients/{patient.json()['id']}/tuning")
        page.get_by_test_id("revision-save-reason").wait_for(timeout=PAGE_TIMEOUT_MS)
        assert page.get_by_test_id("revision-save").is_disabled()
        assert "researcher" in page.get_by_test_id("revision-save-reason").inner_text()
        assert "no analysed trial" in page.get_by_test_id("tuning-status").inner_text()
        assert page.get_by_test_id("revision-none").is_visible()
    finally:
        context.close()
