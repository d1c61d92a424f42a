"""The 3D replay's checks shared by the trial, tuning and comparison pages' browser tests: the
frame is drawn (screenshot pixels vary), the page's cursor moves the leg (the session's cursor
and the pixels change), the viewer's own slider moves the page's cursor."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
import pytest
from PIL import Image

from browser_support import LiveServer, session_client

PAGE_TIMEOUT_MS = 60_000
CURSOR_TOLERANCE_S = 0.02
SESSION_END_WAIT_MS = 30_000  # the viewer ends a session 5 s after its last connection closes


@dataclass(frozen=True)
class OpenedViewer:
    session_id: str
    duration_s: float


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def open_viewer(page) -> OpenedViewer:
    """Open the page's 3D replay; wait until its scene's GUI arrived and the frame is not blank."""
    page.get_by_test_id("viewer-open").click()
    return drawn_session(page, previous=None)


def next_session(page, previous: str | None) -> OpenedViewer:
    """The panel's session once it differs from `previous` (its frame may still be loading)."""
    page.wait_for_function("""previous => { const panel = document.querySelector('[data-testid="viewer"]');
        return panel && panel.dataset.session && panel.dataset.session !== previous; }""", arg=previous,
                           timeout=PAGE_TIMEOUT_MS)
    panel = page.get_by_test_id("viewer")
    return OpenedViewer(panel.get_attribute("data-session"), float(panel.get_attribute("data-duration-s")))


def drawn_session(page, previous: str | None) -> OpenedViewer:
    """The panel's session once it differs from `previous` and its frame shows the scene."""
    session_id = next_session(page, previous).session_id
    panel = page.get_by_test_id("viewer")
    frame = page.frame_locator('[data-testid="viewer-frame"]')
    frame.locator("canvas").first.wait_for(timeout=PAGE_TIMEOUT_MS)
    frame.get_by_text("Gait phase").first.wait_for(timeout=PAGE_TIMEOUT_MS)  # the scene's GUI arrived
    assert pixels(page.get_by_test_id("viewer-frame").screenshot()).std() > 5.0, "the 3D view is blank"
    return OpenedViewer(session_id, float(panel.get_attribute("data-duration-s")))


def cursor_url(session_id: str) -> str:
    return f"/api/viewer-sessions/{session_id}/cursor"


def seek_from_page(page, context, server: LiveServer, opened: OpenedViewer, percent: float) -> None:
    """Move the page's cursor to `percent`: the session's cursor follows, the leg moves."""
    viewer = page.get_by_test_id("viewer-frame")
    before = pixels(settled_screenshot(page, viewer))
    page.get_by_test_id("plot-cursor").fill(str(percent))
    target_s = percent / 100 * opened.duration_s
    with session_client(context, server) as api:
        moved = wait_cursor(page, api, cursor_url(opened.session_id), lambda s: abs(s - target_s) < CURSOR_TOLERANCE_S)
    assert moved == pytest.approx(target_s, abs=CURSOR_TOLERANCE_S)
    page.wait_for_function("percent => document.querySelector('[data-testid=\"viewer\"]').dataset.cursorPercent === "
                           "percent", arg=f"{percent:.1f}")
    after = pixels(settled_screenshot(page, viewer))
    assert np.abs(after - before).mean() > 0.05, "moving the page's cursor did not move the leg"


def slide_in_viewer(page, context, server: LiveServer, opened: OpenedViewer, percent: float) -> tuple[float, float | None]:
    """Move the viewer's own slider back (arrow keys on its thumb): the page's cursor follows until
    it agrees with the session's; the page's cursor [% of stride] and its plots' x then."""
    thumb = page.frame_locator('[data-testid="viewer-frame"]').get_by_role("slider").first
    thumb.focus()
    for _ in range(20):
        thumb.press("ArrowLeft")
    page.wait_for_function("limit => Number(document.querySelector('[data-testid=\"plot-cursor\"]').value) < limit",
                           arg=percent - 1.0, timeout=PAGE_TIMEOUT_MS)
    with session_client(context, server) as api:
        for _ in range(200):
            viewer_percent = 100 * api.get(cursor_url(opened.session_id)).json()["cursor_s"] / opened.duration_s
            shown, x = page_cursor(page)
            if abs(shown - viewer_percent) <= 0.2:
                return shown, x
            page.wait_for_timeout(50)  # poll interval of the deadline loop, not a synchronisation
    raise AssertionError(f"the page's cursor ({shown} %) did not follow the viewer's ({viewer_percent} %)")


def page_cursor(page) -> tuple[float, float | None]:
    """The page's cursor [% of stride] and where its plots draw it (their x unit, None if off them), read at once."""
    shown, x = page.evaluate("""() => [document.querySelector('[data-testid="plot-cursor"]').value,
        document.querySelector('[data-testid="viewer"]').dataset.chartX]""")
    return float(shown), (float(x) if x else None)


def chart_x(page) -> float | None:
    """Where the panel drew the cursor on the page's plots (their x unit), None if not on them."""
    value = page.get_by_test_id("viewer").get_attribute("data-chart-x")
    return float(value) if value else None


def wait_session_gone(page, api, session_id: str) -> None:
    """Until the session's cursor answers 404: the page ended it (or the viewer reaped it, 5 s
    after its last connection closed)."""
    for _ in range(SESSION_END_WAIT_MS // 100):
        if api.get(cursor_url(session_id)).status_code == 404:
            return
        page.wait_for_timeout(100)  # poll interval of the deadline loop, not a synchronisation
    raise AssertionError(f"the viewer session {session_id} was not ended within {SESSION_END_WAIT_MS} ms")


def wait_cursor(page, api, url: str, done) -> float:
    for _ in range(200):
        cursor_s = api.get(url).json()["cursor_s"]
        if done(cursor_s):
            return cursor_s
        page.wait_for_timeout(50)  # poll interval of the deadline loop, not a synchronisation
    raise AssertionError("the viewer's cursor did not follow the page's")


def settled_screenshot(page, viewer) -> bytes:
    """A screenshot once two in a row agree (the viewer has drawn the frame it was sent)."""
    previous = viewer.screenshot()
    for _ in range(40):
        page.wait_for_timeout(100)  # between comparisons of frames, not a synchronisation
        current = viewer.screenshot()
        if current == previous:
            return current
        previous = current
    return previous
