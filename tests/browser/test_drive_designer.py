"""In headless Chromium: the drive designer page shows the API's numbers for the chosen parameter
set, follows edits (and the URL carries them), shows the server's message naming a bad field,
and downloads the feedforward table the API builds."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import httpx

from browser_support import LiveServer

PAGE_TIMEOUT_MS = 30_000
COMPUTE_TIMEOUT_MS = 120_000
VIEWPORT = {"width": 1400, "height": 1000}
CSRF = {"X-Requested-With": "regenlab"}
SECTIONS = ("surface", "torque-velocity", "metrics", "emulation", "lookup")

WAIT_FOR_VALUE = """([testid, expected]) => {
  const node = document.querySelector(`[data-testid="${testid}"]`);
  return node !== null && node.dataset.value !== "" && Number(node.dataset.value) === expected;
}"""


def _log_in_at_drive(page, server: LiveServer) -> None:
    page.goto(f"{server.base_url}/drive")
    page.wait_for_url(re.compile(r"/login\?next=%2Fdrive$"), timeout=PAGE_TIMEOUT_MS)
    page.get_by_test_id("login-email").fill(server.email)
    page.get_by_test_id("login-password").fill(server.password)
    page.get_by_test_id("login-submit").click()
    page.wait_for_url(re.compile(r"/drive\?preset="), timeout=PAGE_TIMEOUT_MS)


def _wait_until_done(page) -> None:
    for section in SECTIONS:
        page.locator(f'[data-testid="{section}-status"][data-state="done"]').wait_for(timeout=COMPUTE_TIMEOUT_MS)


def _value(page, testid: str) -> float:
    return float(page.get_by_test_id(testid).get_attribute("data-value"))


def _post(context, server: LiveServer, path: str, body: dict[str, Any]) -> httpx.Response:
    """The API's own answer, on a fresh connection with the page's session cookie."""
    cookies = {cookie["name"]: cookie["value"] for cookie in context.cookies()}
    return httpx.post(f"{server.base_url}/api/drive/{path}", json=body, headers=CSRF, cookies=cookies, timeout=120)


def _api(context, server: LiveServer, path: str, body: dict[str, Any]) -> httpx.Response:
    response = _post(context, server, path, body)
    assert response.status_code == 200, response.text
    return response


def _emulation_body(presets: dict[str, Any], drive: dict[str, Any]) -> dict[str, Any]:
    case = next(case for case in presets["emulation_cases"] if case["id"] == "fig4.5")
    return {"drive": drive, "rig": presets["rig"], "controller_preset": case["controller_preset"],
            "scenario": case["scenario"], "max_points": 2000, "locus_points": 400}


def test_drive_designer_shows_the_apis_numbers(browser, live_server: LiveServer, tmp_path: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
    page = context.new_page()
    try:
        _log_in_at_drive(page, live_server)
        cookies = {cookie["name"]: cookie["value"] for cookie in context.cookies()}
        presets = httpx.get(f"{live_server.base_url}/api/drive/presets", cookies=cookies).json()
        table_4_1 = next(item["params"] for item in presets["drives"] if item["id"] == "table4.1")

        page.get_by_test_id("drive-preset").select_option("table4.1")
        page.wait_for_url(re.compile(r"/drive\?preset=table4\.1$"), timeout=PAGE_TIMEOUT_MS)
        _wait_until_done(page)
        surface = _api(context, live_server, "surface", {"drive": table_4_1}).json()
        emulation = _api(context, live_server, "emulation", _emulation_body(presets, table_4_1)).json()
        metrics = _api(context, live_server, "metrics", {"drive": table_4_1, "omega_design_rad_s": 700}).json()
        assert _value(page, "short-circuit-damping") == surface["surface"]["short_circuit_damping_nms_rad"]
        assert _value(page, "omega-max") == surface["surface"]["max_speed_rad_s"]
        assert _value(page, "output-short-circuit-damping") == \
            surface["torque_velocity"]["output_short_circuit_damping_nms_rad"]
        assert _value(page, "b-crit") == emulation["b_crit_nms_rad"]
        assert _value(page, "b-max") == emulation["b_max_nms_rad"]
        assert _value(page, "emulation-passive-peak_velocity_final_rad_s") == \
            emulation["passive"]["summary"]["peak_velocity_final_rad_s"]
        assert _value(page, "metric-linearity") == metrics["design"]["linearity_score"]
        for testid in ("drive-heatmap", "drive-damping-curves", "drive-metrics-voltage", "drive-metrics-frequency",
                       "drive-torque-velocity", "drive-emulation-torque", "drive-emulation-power-plane",
                       "drive-emulation-velocity", "drive-root-locus", "drive-stability"):
            box = page.get_by_test_id(testid).bounding_box()
            assert box is not None and box["height"] > 200, testid
        page.screenshot(path=str(tmp_path / "drive_table4.1.png"), full_page=True)

        # A new supply voltage: ω_MAX follows, and the URL carries the edit.
        page.get_by_test_id("drive-supply_voltage_v").fill("20")
        at_20_v = {**table_4_1, "supply_voltage_v": 20.0, "name": "table4.1-custom"}
        expected = _api(context, live_server, "surface", {"drive": at_20_v}).json()["surface"]["max_speed_rad_s"]
        assert expected != surface["surface"]["max_speed_rad_s"]
        page.wait_for_function(WAIT_FOR_VALUE, arg=["omega-max", expected], timeout=COMPUTE_TIMEOUT_MS)
        assert page.url.endswith("/drive?preset=table4.1&supply_voltage_v=20")
        page.reload()
        page.wait_for_function(WAIT_FOR_VALUE, arg=["omega-max", expected], timeout=COMPUTE_TIMEOUT_MS)
        assert page.get_by_test_id("drive-supply_voltage_v").input_value() == "20"
        assert page.get_by_test_id("drive-preset").input_value() == "table4.1"

        # An impossible inductance: the server's message, naming the field, next to the form.
        page.get_by_test_id("drive-inductance_h").fill("-5")
        problem = _post(context, live_server, "surface", {"drive": {**at_20_v, "inductance_h": -5e-6}})
        assert problem.status_code == 422
        error = page.get_by_test_id("drive-error")
        error.wait_for(timeout=COMPUTE_TIMEOUT_MS)
        assert error.inner_text() == problem.json()["detail"]
        assert "drive.inductance_h" in error.inner_text()
        assert page.get_by_test_id("drive-inductance_h").get_attribute("aria-invalid") == "true"
        assert page.get_by_test_id("surface-status").get_attribute("data-state") == "error"

        # Back to the preset's inductance: the error goes, the table downloads.
        page.get_by_test_id("drive-inductance_h").fill("50.3")
        _wait_until_done(page)
        assert page.get_by_test_id("drive-error").count() == 0
        table_body = {"drive": at_20_v, "resolution": {"current_max_a": 2, "n_current": 400,
                                                       "velocity_max_rad_s": 1200, "n_velocity": 130}}
        with page.expect_download(timeout=COMPUTE_TIMEOUT_MS) as header_download:
            page.get_by_test_id("download-c").click()
        header_file = header_download.value
        assert header_file.suggested_filename == "regenlab-feedforward-table4.1-custom.h"
        header = Path(header_file.path()).read_text()
        assert "#define REGENLAB_FF_N_CURRENT 400\n" in header and "#define REGENLAB_FF_N_VELOCITY 130\n" in header
        assert header == _api(context, live_server, "lookup-table?format=c", table_body).text

        with page.expect_download(timeout=COMPUTE_TIMEOUT_MS) as json_download:
            page.get_by_test_id("download-json").click()
        table = json.loads(Path(json_download.value.path()).read_text())
        assert len(table["duty"]) == 400 and {len(row) for row in table["duty"]} == {130}
        assert table == _api(context, live_server, "lookup-table?format=json", table_body).json()
        for region in ("table", "plane"):
            for field in ("max_abs_current_error_a", "rms_current_error_a"):
                assert _value(page, f"report-{region}-{field}") == table["report"][region][field]
        dims = page.get_by_test_id("table-dims")
        assert (dims.get_attribute("data-rows"), dims.get_attribute("data-columns")) == ("400", "130")
        shot = tmp_path / "drive_designer.png"
        page.screenshot(path=str(shot), full_page=True)
        print(f"screenshot: {shot}")
    finally:
        context.close()
