"""In headless Chromium, the actuator designer /actuator: Table IV's evaluation shows the API's
figures and energy breakdown, the tracking and energy plots are drawn, the mechanism's drawing
at the slider's knee angle is the API's geometry, a bad value is shown beside its field and an
infeasible design with its reason; a BBO run on the worker pool goes behind a progress bar to its
convergence and best designs, and "use this design" fills the form and evaluates it."""

from __future__ import annotations

import json
import math

from browser_support import LiveServer, log_in, session_client

JOB_TIMEOUT_MS = 180_000
PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1100}
DESIGN_KEYS = ("capacitance_f", "spring_nm_rad", "a_m", "d_m", "gamma_rad", "phi_l_rad", "lead_mm_per_rev", "charge0_c")
FIGURES = ("delta_charge_c", "delta_energy_j", "human_energy_j", "rms_tracking_rad", "peak_axial_force_n", "u_max")


def _inked(page, testid: str) -> int:
    return page.evaluate("""(testid) => {
        const canvas = document.querySelector(`[data-testid="${testid}"] canvas`);
        const pixels = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
        let inked = 0;
        for (let k = 3; k < pixels.length; k += 4) if (pixels[k] > 0) inked++;
        return inked;
    }""", testid)


def _ready(page) -> None:
    page.locator('[data-testid="actuator-results"][data-state="ready"]').wait_for(timeout=PAGE_TIMEOUT_MS)


def _evaluate_through_the_form(page) -> None:
    page.evaluate("document.querySelector('[data-testid=actuator-results]').dataset.state = 'stale'")
    page.get_by_test_id("actuator-evaluate").click()


def test_the_actuator_designer(browser, live_server: LiveServer) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        page.get_by_test_id("nav-actuator").click()
        _ready(page)
        with session_client(context, live_server) as api:
            expected = api.post("/api/actuator/evaluate", json={"model": "basic"}).json()
        evaluation = expected["evaluation"]
        for key in FIGURES:
            assert float(page.get_by_test_id(f"figure-{key}").get_attribute("data-value")) == evaluation[key]
        assert 0.3932 * 0.95 < evaluation["delta_charge_c"] < 0.3932 * 1.05  # Table IV
        shown = json.loads(page.get_by_test_id("energy-values").get_attribute("data-values"))
        assert shown == [evaluation["energy_j"][key] for key in
                         ("human_j", "spring_j", "inertia_j", "resistance_j", "friction_j", "capacitor_j")]
        assert _inked(page, "energy-chart") > 2000 and _inked(page, "tracking-chart") > 2000

        # the drawing at the last sampled knee angle is the API's geometry, b the length the API gives
        geometry = expected["geometry"]
        last = len(geometry["knee_angle_rad"]) - 1
        page.get_by_test_id("knee-angle-slider").fill(str(last))
        svg = page.get_by_test_id("mechanism-svg")
        assert float(svg.get_attribute("data-knee-angle-rad")) == geometry["knee_angle_rad"][last]
        screw = page.locator('[data-testid="mechanism-svg"] [data-testid="screw-b"]')
        start, end = json.loads(screw.get_attribute("data-from")), json.loads(screw.get_attribute("data-to"))
        assert start == geometry["offset_end_m"][last] and end == geometry["crank_end_m"][last]
        assert abs(math.dist(start, end) - geometry["screw_length_m"][last]) < 1e-12
        degrees = math.degrees(geometry["knee_angle_rad"][last])
        assert f"{degrees:.1f}°" in page.get_by_test_id("knee-angle-label").inner_text()
        first_crank = json.loads(page.locator('[data-testid="mechanism-svg"] [data-testid="link-a"]').get_attribute("data-to"))
        page.get_by_test_id("knee-angle-slider").fill("0")
        assert json.loads(page.locator('[data-testid="mechanism-svg"] [data-testid="link-a"]').get_attribute(
            "data-to")) == geometry["crank_end_m"][0] != first_crank

        # a value outside its range: the API's 422 beside the field, nothing else changes
        page.get_by_test_id("design-a_m").fill("-0.1")
        page.get_by_test_id("actuator-evaluate").click()
        error = page.get_by_test_id("error-design.a_m")
        error.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert error.inner_text() == "-0.1 is outside the allowed range (0, 1] m"  # the API's message
        assert page.get_by_test_id("design-a_m").get_attribute("aria-invalid") == "true"

        # an infeasible design: its reason, no plots
        page.get_by_test_id("design-a_m").fill("0.055")
        page.get_by_test_id("design-phi_l_rad").fill("3.0")
        _evaluate_through_the_form(page)
        _ready(page)
        assert page.get_by_test_id("error-design.a_m").is_hidden()
        assert "dead centre" in page.get_by_test_id("actuator-infeasible").inner_text()
        assert page.get_by_test_id("tracking-chart").count() == 0
        page.get_by_test_id("design-phi_l_rad").fill("1.17")

        # BBO on the worker pool: progress, convergence, best designs, "use this design"
        page.get_by_test_id("bbo-population").fill("40")
        page.get_by_test_id("bbo-generations").fill("20")
        page.get_by_test_id("bbo-seed").fill("5")
        assert page.get_by_test_id("bbo-selection").input_value() == "generational"  # Table I's reading by default
        assert page.get_by_test_id("bbo-mutation").input_value() == "per_habitat"
        page.get_by_test_id("bbo-selection").select_option("greedy")
        page.get_by_test_id("bbo-mutation").select_option("per_variable")
        page.get_by_test_id("bbo-run").click()
        page.get_by_test_id("bbo-progress").wait_for(timeout=PAGE_TIMEOUT_MS)
        page.get_by_test_id("bbo-summary").wait_for(timeout=JOB_TIMEOUT_MS)
        run_id = page.get_by_test_id("bbo-result").get_attribute("data-run-id")
        with session_client(context, live_server) as api:
            run = api.get(f"/api/actuator/optimizations/{run_id}").json()
        record = run["result"]
        assert run["state"] == "succeeded" and run["params"]["population"] == 40 and run["params"]["seed"] == 5
        assert run["params"]["selection"] == "greedy" and run["params"]["mutation"] == "per_variable"
        assert record["settings"]["selection"] == "greedy" and "selection greedy, mutation per_variable" in (
            page.get_by_test_id("bbo-summary").inner_text())
        assert run["progress"] == 100.0 and run["error"] is None
        assert float(page.get_by_test_id("bbo-summary").get_attribute("data-value")) == record["best_cost_c"]
        assert json.loads(page.get_by_test_id("bbo-result").get_attribute("data-history")) == record["cost_history_c"]
        assert len(record["cost_history_c"]) == 21 and _inked(page, "bbo-convergence") > 2000
        rows = page.locator('[data-testid="bbo-top-designs"] tbody tr')
        assert rows.count() == len(record["top_designs"]) >= 1
        page.locator('[data-testid="bbo-run-row"]').first.wait_for(timeout=PAGE_TIMEOUT_MS)

        _evaluate_through_the_form(page)  # marks the results stale; "use this design" evaluates again
        _ready(page)
        page.evaluate("document.querySelector('[data-testid=actuator-results]').dataset.state = 'stale'")
        page.get_by_test_id("use-design-0").click()
        _ready(page)
        best = record["top_designs"][0]["design"]
        for key in DESIGN_KEYS:
            assert float(page.get_by_test_id(f"design-{key}").input_value()) == best[key]
        assert float(page.get_by_test_id("figure-delta_charge_c").get_attribute("data-value")) == record[
            "evaluation"]["delta_charge_c"]
    finally:
        context.close()
