"""In headless Chromium: the optimal-regeneration page, reached from the navigation bar, shows the
API's Appendix I solution for its inputs, follows an edit (the URL carries it), and shows the
server's message naming a bad field."""

from __future__ import annotations

from browser_support import LiveServer, log_in, session_client

PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1000}
START = {"inertia_kg_m2": "0.0002", "friction_nms_rad": "0.0001", "torque_constant_nm_per_a": "0.0105",
         "resistance_ohm": "0.61", "horizon_s": "3", "velocity0_rad_s": "300"}
DONE = '[data-testid="servo-status"][data-state="done"]'
WAIT_FOR_VALUE = """([testid, expected]) => {
  const node = document.querySelector(`[data-testid="${testid}"]`);
  return node !== null && node.dataset.value !== "" && Number(node.dataset.value) === expected;
}"""


def _shown(page, testid: str) -> float:
    return float(page.get_by_test_id(testid).get_attribute("data-value"))


def _assert_shows(page, solution: dict) -> None:
    assert _shown(page, "servo-b-mpt") == solution["b_mpt"]
    assert _shown(page, "servo-b-eff") == solution["b_eff"]
    assert _shown(page, "servo-b-start") == solution["damping_nms_rad"][0]
    assert _shown(page, "servo-b-end") == solution["damping_nms_rad"][-1]
    assert _shown(page, "servo-energy") == solution["energy_j"]
    assert _shown(page, "servo-cost") == solution["cost_j"]


def test_optimal_page_shows_the_apis_solution_and_follows_edits(browser, live_server: LiveServer) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        page.get_by_test_id("nav-optimal").click()
        page.locator(DONE).wait_for(timeout=PAGE_TIMEOUT_MS)
        with session_client(context, live_server) as api:
            homogeneous = api.get("/api/optimal/servo", params=START).json()
            assisted = api.get("/api/optimal/servo", params={**START, "torque_nm": "0.02"}).json()
            problem = api.get("/api/optimal/servo", params={**START, "horizon_s": "-1"})
        _assert_shows(page, homogeneous)
        for testid in ("servo-damping", "servo-motion"):
            box = page.get_by_test_id(testid).bounding_box()
            assert box is not None and box["height"] > 200, testid

        # An assisting torque (Fig 5.15): a lower start, the URL carries it, a reload keeps it.
        page.get_by_test_id("servo-torque_nm").fill("0.02")
        page.wait_for_function(WAIT_FOR_VALUE, arg=["servo-b-start", assisted["damping_nms_rad"][0]],
                               timeout=PAGE_TIMEOUT_MS)
        _assert_shows(page, assisted)
        assert assisted["damping_nms_rad"][0] < homogeneous["damping_nms_rad"][0]
        assert "torque_nm=0.02" in page.url
        page.reload()
        page.locator(DONE).wait_for(timeout=PAGE_TIMEOUT_MS)
        _assert_shows(page, assisted)

        # An impossible horizon: the server's 422 next to the form, the field marked.
        assert problem.status_code == 422
        page.get_by_test_id("servo-horizon_s").fill("-1")
        error = page.get_by_test_id("servo-error")
        error.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert "horizon_s" in error.inner_text() and "-1" in error.inner_text()
        assert page.get_by_test_id("servo-horizon_s").get_attribute("aria-invalid") == "true"
        assert page.get_by_test_id("servo-torque_nm").get_attribute("aria-invalid") == "false"
    finally:
        context.close()
