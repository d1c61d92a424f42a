"""In headless Chromium: the trial page opens the 3D replay of the average stride in a frame
(viser's client through the backend, under the viewer route's own CSP), the leg is drawn (the
canvas is not blank and changes when the cursor moves), and one time cursor is shared both
ways: moving the page's cursor moves the leg and draws the cursor on the overlaid plots
(x in % of stride), and moving the viewer's own slider moves the page's cursor."""

from __future__ import annotations

from pathlib import Path

import pytest

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client
from viewer_support import PAGE_TIMEOUT_MS, chart_x, open_viewer, seek_from_page, slide_in_viewer

JOB_TIMEOUT_MS = 180_000
VIEWPORT = {"width": 1400, "height": 1100}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=6, switch_every=3, seed=23)


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "viewer-walk.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def test_the_trial_page_replays_the_stride_in_3d_with_a_shared_cursor(browser, live_server: LiveServer,
                                                                       trial_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        with session_client(context, live_server) as api:
            accepted = api.post("/api/trials", files={"file": (trial_log.name, trial_log.read_bytes(),
                                                               "application/octet-stream")})
        trial_id = accepted.json()["trial_id"]
        page.goto(f"{live_server.base_url}/trials/{trial_id}")
        page.locator('[data-testid="trial-status"][data-status="analyzed"]').wait_for(timeout=JOB_TIMEOUT_MS)
        page.locator('[data-testid="overlay-status"][data-state="done"]').wait_for(timeout=PAGE_TIMEOUT_MS)

        opened = open_viewer(page)
        seek_from_page(page, context, live_server, opened, 60.0)
        assert chart_x(page) == pytest.approx(60.0, abs=1e-9)  # the overlays' x is % of stride
        shown, x = slide_in_viewer(page, context, live_server, opened, 60.0)
        assert x == pytest.approx(shown, abs=0.06)
    finally:
        context.close()
