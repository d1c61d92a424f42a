"""In headless Chromium: on an analysed trial's page, "Identify the drive" runs the identification
job on the worker pool behind a progress bar, then shows the values the API gives (identified,
the profile's, 95 % intervals, R², residual RMS, strides), draws modelled vs implied torque with
labelled axes, and "Adopt as device profile" makes the device the API then lists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client

JOB_TIMEOUT_MS = 180_000
PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1000}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=8, switch_every=4, seed=17)


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "identify-walk.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def test_identify_the_drive_from_the_trial_page(browser, live_server: LiveServer, trial_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        with session_client(context, live_server) as api:
            accepted = api.post("/api/trials", files={"file": (trial_log.name, trial_log.read_bytes(),
                                                               "application/octet-stream")})
        assert accepted.status_code == 202, accepted.text
        trial_id = accepted.json()["trial_id"]
        page.goto(f"{live_server.base_url}/trials/{trial_id}")
        page.locator('[data-testid="trial-status"][data-status="analyzed"]').wait_for(timeout=JOB_TIMEOUT_MS)

        page.get_by_test_id("identify-drive").click()
        page.get_by_test_id("identification-progress").wait_for(timeout=PAGE_TIMEOUT_MS)
        page.locator('[data-testid="identification"][data-loaded="true"]').wait_for(timeout=JOB_TIMEOUT_MS)
        assert page.get_by_test_id("identification-progress").count() == 0  # replaced by the result
        identification_id = page.get_by_test_id("identification").get_attribute("data-identification-id")
        with session_client(context, live_server) as api:
            found = api.get(f"/api/identifications/{identification_id}").json()
        assert found["state"] == "succeeded" and found["trial_id"] == trial_id
        record = found["result"]

        for field, estimate in record["estimates"].items():
            cell = page.get_by_test_id(f"identified-value-{field}")
            assert float(cell.get_attribute("data-value")) == estimate
            lo, hi = record["ci95"][field]
            interval = page.get_by_test_id(f"ci95-{field}")
            assert float(interval.get_attribute("data-lo")) == lo and float(interval.get_attribute("data-hi")) == hi
            profile = float(page.get_by_test_id(f"profile-value-{field}").get_attribute("data-value"))
            assert profile == record["profile"]["drive"][field]
            row = page.get_by_test_id(f"identified-{field}").inner_text()
            assert re.search(r"\[[^\]]+\]", row), row  # the parameter names its unit
        assert set(record["estimates"]) == {"coulomb_friction_nm", "viscous_friction_nms_rad",
                                            "friction_current_sensitivity_nm_per_a"}
        assert float(page.get_by_test_id("quality-r2").get_attribute("data-value")) == record["r2"]
        assert float(page.get_by_test_id("quality-rms").get_attribute("data-value")) == record["rms_residual_nm"]
        assert int(page.get_by_test_id("quality-strides-used").get_attribute("data-value")) == record["strides_used"]
        assert int(page.get_by_test_id("quality-strides-rejected").get_attribute("data-value")) == len(
            record["strides_rejected"])

        scatter = page.get_by_test_id("identification-scatter")
        scatter.wait_for(timeout=PAGE_TIMEOUT_MS)
        drawn = page.evaluate("""() => {
            const canvas = document.querySelector('[data-testid="identification-scatter"] canvas');
            const context = canvas.getContext('2d');
            const pixels = context.getImageData(0, 0, canvas.width, canvas.height).data;
            let inked = 0;
            for (let k = 3; k < pixels.length; k += 4) if (pixels[k] > 0) inked++;
            return {width: canvas.width, height: canvas.height, inked};
        }""")
        assert drawn["width"] > 200 and drawn["height"] > 200
        assert drawn["inked"] > 0.02 * drawn["width"] * drawn["height"], drawn  # points, line and axes drawn
        assert int(scatter.get_attribute("data-points")) == len(record["torque"]["t_s"]) > 100
        assert scatter.get_attribute("data-x-title").endswith("[N·m]")
        assert scatter.get_attribute("data-y-title").endswith("[N·m]")
        assert "implied" in scatter.get_attribute("data-x-title")
        assert "modelled" in scatter.get_attribute("data-y-title")

        page.get_by_test_id("adopt-identification").click()
        status = page.get_by_test_id("adopt-status")
        status.locator("xpath=self::*[@data-device-id]").wait_for(timeout=PAGE_TIMEOUT_MS)
        device_id = status.get_attribute("data-device-id")
        with session_client(context, live_server) as api:
            device = api.get(f"/api/devices/{device_id}").json()
            again = api.get(f"/api/identifications/{identification_id}").json()
        assert device["name"] in status.inner_text()
        assert device["name"] == f"the log's own profile (identified from {trial_log.name})"
        assert device["profile"] == record["device"] and device["provenance"]["identification_id"] == identification_id
        assert again["adopted_device_id"] == device_id
        assert page.get_by_test_id("adopt-identification").is_disabled()
    finally:
        context.close()
