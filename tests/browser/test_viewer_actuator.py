"""In headless Chromium: the actuator designer replays its crank-slider design in 3D.  The leg
is drawn (the frame is not blank), the page's cursor moves the leg and draws the cursor on the
tracking plot at the replayed time [s], the viewer's own slider moves the page's cursor, a
design evaluated anew re-opens the replay on it (a new session, the old one ended), and an
infeasible one ends it with the reason until a feasible one opens it again."""

from __future__ import annotations

import pytest

from browser_support import LiveServer, log_in, session_client
from viewer_support import (PAGE_TIMEOUT_MS, chart_x, cursor_url, drawn_session, open_viewer, seek_from_page,
                            slide_in_viewer, wait_session_gone)

VIEWPORT = {"width": 1400, "height": 1400}


def test_the_actuator_page_replays_its_design_in_3d(browser, live_server: LiveServer) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        page.get_by_test_id("nav-actuator").click()
        page.locator('[data-testid="actuator-results"][data-state="ready"]').wait_for(timeout=PAGE_TIMEOUT_MS)
        opened = open_viewer(page)
        assert opened.duration_s == pytest.approx(0.987, abs=0.01)  # Winter's fast-cadence stride
        seek_from_page(page, context, live_server, opened, 60.0)
        assert chart_x(page) == pytest.approx(0.6 * opened.duration_s, abs=1e-9)  # the tracking plot's x: time [s]
        shown, x = slide_in_viewer(page, context, live_server, opened, 60.0)
        assert x == pytest.approx(shown / 100 * opened.duration_s, abs=1e-3)

        page.get_by_test_id("design-d_m").fill("0.28")
        page.get_by_test_id("actuator-evaluate").click()
        reopened = drawn_session(page, previous=opened.session_id)
        with session_client(context, live_server) as api:
            assert api.get(cursor_url(reopened.session_id)).status_code == 200
            wait_session_gone(page, api, opened.session_id)

        page.get_by_test_id("design-phi_l_rad").fill("3.0")  # the crank passes a dead centre
        page.get_by_test_id("actuator-evaluate").click()
        note = page.get_by_test_id("viewer-note")
        note.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert "infeasible" in note.inner_text() and "dead centre" in note.inner_text()
        assert page.get_by_test_id("viewer-open").is_disabled()
        with session_client(context, live_server) as api:
            wait_session_gone(page, api, reopened.session_id)  # the replay of a design the form no longer has
        page.get_by_test_id("design-phi_l_rad").fill("1.17")
        page.get_by_test_id("actuator-evaluate").click()
        drawn_session(page, previous=reopened.session_id)  # the replay the user opened comes back by itself
    finally:
        context.close()
