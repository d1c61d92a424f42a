"""In headless Chromium: the trial page opens the 3D replay of the average stride in a frame
(viser's client through the backend, under the viewer route's own CSP), the leg is drawn (the
canvas is not blank and changes when the stride plays), and one time cursor is shared both
ways: moving the page's cursor moves the leg and draws the cursor on the overlaid plots,
and moving the viewer's own slider moves the page's cursor."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client

JOB_TIMEOUT_MS = 180_000
PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1100}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=6, switch_every=3, seed=23)


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "viewer-walk.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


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

        page.get_by_test_id("viewer-open").click()
        panel = page.get_by_test_id("viewer")
        page.locator('[data-testid="viewer"][data-session]').wait_for(timeout=PAGE_TIMEOUT_MS)
        session_id = panel.get_attribute("data-session")
        duration_s = float(panel.get_attribute("data-duration-s"))
        frame = page.frame_locator('[data-testid="viewer-frame"]')
        canvas = frame.locator("canvas").first
        canvas.wait_for(timeout=PAGE_TIMEOUT_MS)
        frame.get_by_text("Gait phase").first.wait_for(timeout=PAGE_TIMEOUT_MS)  # the scene's GUI arrived
        viewer = page.get_by_test_id("viewer-frame")
        still = _pixels(viewer.screenshot())
        assert still.std() > 5.0, "the 3D view is blank"

        # The page's cursor moves the leg (the viewer's cursor, and what it draws) and the plots' cursor.
        cursor_url = f"/api/viewer-sessions/{session_id}/cursor"
        page.get_by_test_id("plot-cursor").fill("60")
        with session_client(context, live_server) as api:
            moved = _wait_cursor(page, api, cursor_url, lambda s: abs(s - 0.6 * duration_s) < 0.02)
        assert moved == pytest.approx(0.6 * duration_s, abs=0.02)
        page.wait_for_function("() => document.querySelector('[data-testid=\"viewer\"]').dataset.cursorPercent === '60.0'")
        at_60 = _pixels(_settled_screenshot(page, viewer))
        assert np.abs(at_60 - still).mean() > 0.05, "moving the plot cursor did not move the leg"

        # The viewer's slider moves the page's cursor (arrow keys on its slider thumb, as a user would).
        thumb = frame.get_by_role("slider").first
        thumb.focus()
        for _ in range(20):
            thumb.press("ArrowLeft")
        page.wait_for_function("() => Number(document.querySelector('[data-testid=\"plot-cursor\"]').value) < 59.0",
                               timeout=PAGE_TIMEOUT_MS)
        percent = float(page.get_by_test_id("plot-cursor").input_value())
        with session_client(context, live_server) as api:
            viewer_s = api.get(cursor_url).json()["cursor_s"]
        assert percent == pytest.approx(100 * viewer_s / duration_s, abs=0.2)
    finally:
        context.close()


def _wait_cursor(page, api, url: str, done) -> float:
    for _ in range(200):
        cursor_s = api.get(url).json()["cursor_s"]
        if done(cursor_s):
            return cursor_s
        page.wait_for_timeout(50)  # poll interval of the deadline loop, not a synchronisation
    raise AssertionError("the viewer's cursor did not follow the page's")


def _settled_screenshot(page, viewer) -> bytes:
    """A screenshot once two in a row agree (the viewer has drawn the frame it was sent)."""
    previous = viewer.screenshot()
    for _ in range(40):
        page.wait_for_timeout(100)  # between comparisons of frames, not a synchronisation
        current = viewer.screenshot()
        if current == previous:
            return current
        previous = current
    return previous
