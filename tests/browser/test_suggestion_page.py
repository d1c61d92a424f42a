"""In headless Chromium: a patient's suggestion page starts a suggestion on the patient's analysed
trial, follows its job on the worker pool behind a progress bar, then shows the API's record (every
parameter current/fitted/suggested with those the unconstrained fit put outside their clinical range flagged, the figures per phase), draws the
optimal swing's four plots (knee angle and velocity against the nominal ones, the optimal current,
the motor damping with the regenerating band) with units on every axis, and links to the draft
revision, which the tuning page opens with the suggested values in its controls."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client

JOB_TIMEOUT_MS = 240_000
PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1200}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=6, switch_every=3, seed=23)
PLOTS = {"optimum-angle": "[°]", "optimum-velocity": "[°/s]", "optimum-current": "[A]",
         "optimum-impedance": "[N·m·s/rad]"}


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "suggest-walk.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def _inked_fraction(page, testid: str) -> float:
    return page.evaluate("""(testid) => {
        const canvas = document.querySelector(`[data-testid="${testid}"] canvas`);
        const pixels = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
        let inked = 0;
        for (let k = 3; k < pixels.length; k += 4) if (pixels[k] > 0) inked++;
        return inked / (canvas.width * canvas.height);
    }""", testid)


def test_suggest_parameters_from_the_patients_trial(browser, live_server: LiveServer, trial_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        with session_client(context, live_server) as api:
            patient_id = api.post("/api/patients", json={"code": "SUG-01", "body_mass_kg": 80.0,
                                                         "side": "left"}).json()["id"]
            tuned = api.post(f"/api/patients/{patient_id}/parameter-sets",
                             json={"label": "tuned", "parameters": {"flexion_gamma1_nms_rad_per_m_s": 1.1}}).json()
            accepted = api.post("/api/trials", data={"patient_id": patient_id},
                                files={"file": (trial_log.name, trial_log.read_bytes(), "application/octet-stream")})
        assert accepted.status_code == 202, accepted.text
        trial_id = accepted.json()["trial_id"]
        page.goto(f"{live_server.base_url}/trials/{trial_id}")
        page.locator('[data-testid="trial-status"][data-status="analyzed"]').wait_for(timeout=JOB_TIMEOUT_MS)

        page.goto(f"{live_server.base_url}/patients/{patient_id}/tuning")
        page.get_by_test_id("tuning-suggestions-link").click()
        page.wait_for_url(re.compile(rf"/patients/{patient_id}/suggestions$"), timeout=PAGE_TIMEOUT_MS)
        page.get_by_test_id("suggestion-none").wait_for(timeout=PAGE_TIMEOUT_MS)
        assert page.get_by_test_id(f"suggest-trial-{trial_id}").is_checked()
        assert page.get_by_test_id("suggest-source-trials").is_checked()

        page.get_by_test_id("suggest-start").click()
        page.get_by_test_id("suggestion-progress").wait_for(timeout=PAGE_TIMEOUT_MS)
        page.locator('[data-testid="suggestion-result"][data-loaded]').wait_for(timeout=JOB_TIMEOUT_MS)
        suggestion_id = page.get_by_test_id("suggestion-result").get_attribute("data-loaded")
        with session_client(context, live_server) as api:
            found = api.get(f"/api/suggestions/{suggestion_id}").json()
            job = api.get(f"/api/jobs/{suggestion_id}").json()
        assert found["state"] == "succeeded" and found["trial_ids"] == [trial_id]
        assert found["parent_revision_id"] == tuned["id"] and job["kind"] == "suggest"
        record = found["result"]
        assert record["source"] == "trials" and record["cases_solved"] >= 1

        constrained = {item["name"] for item in record["constrained"]}
        for name, value in record["parameters"]["suggested"].items():
            assert float(page.get_by_test_id(f"suggested-value-{name}").get_attribute("data-value")) == value
            row = page.get_by_test_id(f"suggested-{name}")
            assert re.search(r"\[[^\]]+\]", row.inner_text()), name  # the parameter names its unit
            assert ("flagged" in (row.get_attribute("class") or "")) == (name in constrained)
            assert (page.get_by_test_id(f"constrained-{name}").inner_text() != "") == (name in constrained)
        figures = record["figures"][0]
        assert figures["n_strides"] == 6
        for key, value in figures["suggested"].items():
            assert float(page.get_by_test_id(f"figure-0-{key}-suggested").get_attribute("data-value")) == value
        assert page.get_by_test_id("figure-0-peak_flexion_rad").inner_text().startswith("peak flexion")

        plots = page.get_by_test_id("optimum-plots")
        assert plots.get_attribute("data-case") == record["optima"][0]["case"]
        assert int(plots.get_attribute("data-points")) == sum(len(p["t_s"]) for p in record["optima"][0]["phases"])
        for testid, unit in PLOTS.items():
            box = page.get_by_test_id(testid)
            box.wait_for(timeout=PAGE_TIMEOUT_MS)
            assert box.get_attribute("data-x-title") == "time since toe-off t [s]"
            assert box.get_attribute("data-y-title").endswith(unit)
            assert _inked_fraction(page, testid) > 0.01, testid
        assert page.get_by_test_id("optimum-impedance").get_attribute("data-series") == "2"  # B*/n² and the band

        listed = page.get_by_test_id(f"suggestion-{suggestion_id}")
        assert listed.get_attribute("data-state") == "succeeded"

        link = page.get_by_test_id("suggestion-revision-link")
        assert link.get_attribute("data-id") == record["revision_id"]
        link.click()
        page.wait_for_url(re.compile(rf"/patients/{patient_id}/tuning\?revision={record['revision_id']}$"),
                          timeout=PAGE_TIMEOUT_MS)
        page.get_by_test_id("tuning-form").wait_for(timeout=PAGE_TIMEOUT_MS)
        for name in ("flexion_gamma0_nms_rad", "extension_delta_m_nms_rad_per_m_s"):
            shown = float(page.get_by_test_id(f"param-{name}").input_value())
            assert shown == pytest.approx(record["parameters"]["suggested"][name], rel=1e-6)
        with session_client(context, live_server) as api:
            revision = api.get(f"/api/parameter-sets/{record['revision_id']}").json()
        assert revision["status"] == "draft" and revision["parameters"] == record["parameters"]["suggested"]
        assert page.get_by_test_id(f"revision-{revision['revision']}").get_attribute("data-status") == "draft"
    finally:
        context.close()
