"""In headless Chromium: the 3D replay on the tuning and comparison pages.  The tuning page
replays its first predicted stride as predicted (the recorded one translucent), its cursor on
the swing plots at the time since toe-off; a new prediction opens a new session at the same
cursor and the old one ends once its frame has let go.  The comparison page replays A's average
stride with B's as the translucent leg, its cursor on Fig 5.8's plots in % of stride.  On both the
frame is drawn, the page's cursor moves the leg and the viewer's slider moves the page's cursor."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client
from viewer_support import (PAGE_TIMEOUT_MS, chart_x, cursor_url, drawn_session, open_viewer, seek_from_page,
                            slide_in_viewer)

JOB_TIMEOUT_MS = 180_000
VIEWPORT = {"width": 1400, "height": 1100}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=8, switch_every=4, seed=29)
GAMMA1 = "flexion_gamma1_nms_rad_per_m_s"
SWING_PERCENT = 85.0  # well inside the swing of every generated stride
REAP_WAIT_MS = 30_000  # the viewer ends a session 5 s after its last connection closes


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "viewer-pages.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def _analysed(page, context, server: LiveServer, log: Path, patient_id: str | None = None) -> str:
    with session_client(context, server) as api:
        accepted = api.post("/api/trials", data={"patient_id": patient_id} if patient_id else {},
                            files={"file": (log.name, log.read_bytes(), "application/octet-stream")})
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    page.goto(f"{server.base_url}/trials/{trial_id}")
    page.locator('[data-testid="trial-status"][data-status="analyzed"]').wait_for(timeout=JOB_TIMEOUT_MS)
    return trial_id


def _settled_prediction(page) -> None:
    page.wait_for_function("""() => { const s = document.querySelector('[data-testid="tuning-status"]');
        return s && s.dataset.state === 'done' && s.dataset.answered === s.dataset.generation; }""",
                           timeout=PAGE_TIMEOUT_MS)


def test_the_tuning_page_replays_the_predicted_stride(browser, live_server: LiveServer, trial_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        with session_client(context, live_server) as api:
            patient = api.post("/api/patients", json={"code": "VIEW-01", "body_mass_kg": 75.0, "side": "left"})
        patient_id = patient.json()["id"]
        trial_id = _analysed(page, context, live_server, trial_log, patient_id)
        page.goto(f"{live_server.base_url}/patients/{patient_id}/tuning?trial={trial_id}")
        _settled_prediction(page)

        opened = open_viewer(page)
        seek_from_page(page, context, live_server, opened, SWING_PERCENT)
        with session_client(context, live_server) as api:
            strides = {s["index"]: s for s in api.get(f"/api/trials/{trial_id}/strides").json()["strides"]}
            parameters = {GAMMA1: float(page.get_by_test_id(f"param-{GAMMA1}").input_value())}
            predicted = api.post(f"/api/trials/{trial_id}/predict", json={"parameters": parameters}).json()["strides"][0]
        start_s, toe_off_s = strides[predicted["index"]]["t_start_s"], predicted["t_s"][0]
        # the swing plots' x is the replayed stride's time since its toe-off
        assert chart_x(page) == pytest.approx(start_s + SWING_PERCENT / 100 * opened.duration_s - toe_off_s, abs=1e-6)
        assert 0.0 < chart_x(page) < predicted["t_s"][-1] - toe_off_s
        shown, x = slide_in_viewer(page, context, live_server, opened, SWING_PERCENT)
        expected_x = start_s + shown / 100 * opened.duration_s - toe_off_s
        assert (x is None) if expected_x < 0 else (x == pytest.approx(expected_x, abs=0.01))

        # a new prediction re-opens the replay on it, at the same cursor; the old session ends
        page.get_by_test_id(f"param-{GAMMA1}").fill(repr(parameters[GAMMA1] + 0.4))
        _settled_prediction(page)
        reopened = drawn_session(page, previous=opened.session_id)
        with session_client(context, live_server) as api:
            again_s = api.get(cursor_url(reopened.session_id)).json()["cursor_s"]
            assert 100 * again_s / reopened.duration_s == pytest.approx(shown, abs=0.2)
            _wait_gone(page, api, cursor_url(opened.session_id))
        seek_from_page(page, context, live_server, reopened, SWING_PERCENT)
    finally:
        context.close()


def _wait_gone(page, api, url: str) -> None:
    for _ in range(REAP_WAIT_MS // 100):
        if api.get(url).status_code == 404:
            return
        page.wait_for_timeout(100)  # poll interval of the deadline loop, not a synchronisation
    raise AssertionError(f"the replaced viewer session was not ended within {REAP_WAIT_MS} ms")


def test_the_comparison_page_replays_a_beside_b(browser, live_server: LiveServer, trial_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        trial_id = _analysed(page, context, live_server, trial_log)
        page.goto(f"{live_server.base_url}/compare?a={trial_id}&ac=baseline&b={trial_id}&bc=optimized_swing"
                  "&discard=1&bin=0.1&base=stride")
        page.wait_for_url(re.compile(r"/compare\?a="), timeout=PAGE_TIMEOUT_MS)
        page.locator('[data-testid="compare-status"][data-state="done"]').wait_for(timeout=PAGE_TIMEOUT_MS)
        caption = page.get_by_test_id("viewer").inner_text()
        assert "B's" in caption and "translucent leg" in caption and "left out" not in caption

        opened = open_viewer(page)
        seek_from_page(page, context, live_server, opened, 40.0)
        assert chart_x(page) == pytest.approx(40.0, abs=1e-9)  # Fig 5.8's x is % of stride
        shown, x = slide_in_viewer(page, context, live_server, opened, 40.0)
        assert x == pytest.approx(shown, abs=0.06)
    finally:
        context.close()
