"""In headless Chromium: the fidelity page, reached from the navigation bar, shows the API's
report: one row per figure with the API's value, residual and verdict, angles in degrees."""

from __future__ import annotations

import math
import re

from browser_support import LiveServer, log_in, session_client

PAGE_TIMEOUT_MS = 120_000
VIEWPORT = {"width": 1400, "height": 1000}


def test_fidelity_page_shows_the_apis_figures(browser, live_server: LiveServer) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        page.get_by_test_id("nav-fidelity").click()
        page.wait_for_url(re.compile(r"/fidelity$"), timeout=PAGE_TIMEOUT_MS)
        page.get_by_test_id("fidelity-table").wait_for(timeout=PAGE_TIMEOUT_MS)
        with session_client(context, live_server) as api:
            response = api.get("/api/fidelity")
        assert response.status_code == 200, response.text
        report = response.json()

        summary = page.get_by_test_id("fidelity-summary")
        within = sum(1 for figure in report["figures"] if figure["ok"])
        assert summary.inner_text() == f"{within} of {len(report['figures'])} figures within tolerance"
        assert summary.get_attribute("data-passed") == str(report["passed"]).lower()
        rows = page.locator('[data-testid^="fidelity-row-"]')
        assert rows.count() == len(report["figures"])
        for index, figure in enumerate(report["figures"]):
            row = rows.nth(index)
            assert row.get_attribute("data-testid") == f"fidelity-row-{figure['id']}"
            assert row.get_attribute("data-ok") == str(figure["ok"]).lower()
            for cell, field in (("regenlab", "regenlab"), ("residual", "residual")):
                shown = row.get_by_test_id(cell).get_attribute("data-value")
                assert (float(shown) if shown else None) == figure[field], (figure["id"], cell)
            assert row.get_by_test_id("ok").inner_text() == ("ok" if figure["ok"] else "outside")
        peak = next(figure for figure in report["figures"] if figure["id"].startswith("ch5.swing.peak_flexion."))
        peak_row = page.get_by_test_id(f"fidelity-row-{peak['id']}")
        assert peak_row.get_by_test_id("regenlab").inner_text() == f"{math.degrees(peak['regenlab']):.1f}"
        assert peak_row.get_by_test_id("dissertation").inner_text() == "55.0–70.0"
        b_max = page.get_by_test_id("fidelity-row-ch4.b_max")
        assert b_max.get_by_test_id("dissertation").inner_text() == "1.930 ± 0.005"
        assert page.locator(".fidelity-scale circle").count() == len(report["figures"])
    finally:
        context.close()
