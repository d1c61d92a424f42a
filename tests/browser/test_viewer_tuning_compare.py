"""In headless Chromium: the 3D replay on the tuning and comparison pages.  The tuning page
replays its first predicted stride as predicted (the recorded one translucent), its cursor on
the swing plots at the time since toe-off; a new prediction opens a new session at the same
cursor and the old one ends once its frame has let go.  The comparison page replays A's average
stride with B's as the translucent leg, its cursor on Fig 5.8's plots in % of stride, at Fig 5.8's
walking speed: picking a speed bin re-opens it on exactly that bin's strides, a bin where A has no
strides ends it, and "all speeds" opens it again on the whole groups.
On both the frame is drawn, the page's cursor moves the leg and the viewer's slider moves the
page's cursor."""

from __future__ import annotations

import re
from pathlib import Path
from statistics import mean
from typing import Any

import pytest

from regenlab_core.logio import write_mcap
from regenlab_core.summary import speed_bin
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client
from viewer_support import (PAGE_TIMEOUT_MS, OpenedViewer, chart_x, cursor_url, drawn_session, next_session,
                            open_viewer, seek_from_page, slide_in_viewer, wait_session_gone)

JOB_TIMEOUT_MS = 180_000
VIEWPORT = {"width": 1400, "height": 1100}
SPEC = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=8, switch_every=4, seed=29)
# two walking speeds, baseline then optimised swing strides at each
RAMP = TrialSpec(speeds_m_s=(0.8, 1.2), strides_per_speed=8, switch_every=4, seed=29)
BIN_M_S = 0.1
GAMMA1 = "flexion_gamma1_nms_rad_per_m_s"
SWING_PERCENT = 85.0  # well inside the swing of every generated stride


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "viewer-pages.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


@pytest.fixture(scope="module")
def ramp_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "viewer-two-speeds.mcap"
    write_mcap(path, generate_trial(RAMP).samples)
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
            wait_session_gone(page, api, opened.session_id)
        seek_from_page(page, context, live_server, reopened, SWING_PERCENT)
    finally:
        context.close()


def _compared(page, server: LiveServer, a: list[str], ac: str, b: list[str], bc: str) -> None:
    page.goto(f"{server.base_url}/compare?a={','.join(a)}&ac={ac}&b={','.join(b)}&bc={bc}&discard=1&bin={BIN_M_S}"
              "&base=stride")
    page.wait_for_url(re.compile(r"/compare\?a="), timeout=PAGE_TIMEOUT_MS)
    page.locator('[data-testid="compare-status"][data-state="done"]').wait_for(timeout=PAGE_TIMEOUT_MS)


def _comparison(api, a: list[str], ac: str, b: list[str], bc: str) -> dict[str, Any]:
    answer = api.post("/api/comparisons", json={"a": {"trial_ids": a, "controller": ac},
                                                "b": {"trial_ids": b, "controller": bc},
                                                "discard_after_switch": 1, "speed_bin_m_s": BIN_M_S,
                                                "time_base": "stride"})
    assert answer.status_code == 200, answer.text
    return answer.json()


def _strides(api, trial_id: str) -> dict[int, dict[str, Any]]:
    return {s["index"]: s for s in api.get(f"/api/trials/{trial_id}/strides").json()["strides"]}


def _in_bin(records: dict[int, dict[str, Any]], group: dict[str, Any], trial_id: str, centre: float | None) -> list[int]:
    """The group's compared strides of the trial whose walking speed is in the bin (all of them for None)."""
    (members,) = [m for m in group["definition"]["trials"] if m["trial_id"] == trial_id]
    return [j for j in members["included"] if centre is None
            or float(speed_bin(records[j]["walking_speed_m_s"], BIN_M_S)) == centre]


def _listed(page, name: str) -> list[int]:
    """A stride list the panel shows on its root (data-strides, data-comparison-strides, ...)."""
    value = page.get_by_test_id("viewer").get_attribute(f"data-{name}")
    return [int(part) for part in value.split(",")] if value else []


def _replaying(page, strides: list[int], comparison: list[int]) -> OpenedViewer:
    """The panel's session once it replays these strides of A and B."""
    page.wait_for_function("""([strides, comparison]) => {
        const panel = document.querySelector('[data-testid="viewer"]');
        return panel && panel.dataset.session && panel.dataset.strides === strides
            && panel.dataset.comparisonStrides === comparison; }""",
                           arg=[",".join(map(str, strides)), ",".join(map(str, comparison))], timeout=PAGE_TIMEOUT_MS)
    return next_session(page, previous=None)


def _pick_speed(page, centre: float | None) -> None:
    page.get_by_test_id("avg-speed-bin").select_option(label="all speeds" if centre is None else f"{centre:.1f} m/s")


def test_the_comparison_page_replays_a_beside_b_at_the_figures_speed(browser, live_server: LiveServer,
                                                                      trial_log: Path, ramp_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        ramp_id = _analysed(page, context, live_server, ramp_log)
        other_id = _analysed(page, context, live_server, trial_log)  # B's strides at 1.0 m/s, where A has none
        groups = ([ramp_id], "baseline", [ramp_id, other_id], "optimized_swing")
        _compared(page, live_server, *groups)
        with session_client(context, live_server) as api:
            result = _comparison(api, *groups)
            records = _strides(api, ramp_id)
        a, b = result["groups"]["a"], result["groups"]["b"]
        whole = (_in_bin(records, a, ramp_id, None), _in_bin(records, b, ramp_id, None))
        elsewhere = b["n"] - len(whole[1])
        assert elsewhere > 0
        caption = page.get_by_test_id("viewer-caption").inner_text()
        assert f"A's {a['n']} strides of {ramp_log.name} at all speeds" in caption
        assert f"B's {len(whole[1])} as the translucent leg" in caption
        assert f"{elsewhere} of B's strides at all speeds (in other trials) left out" in caption
        assert (_listed(page, "requested-strides"), _listed(page, "requested-comparison-strides")) == whole

        opened = open_viewer(page)
        assert (_listed(page, "strides"), _listed(page, "comparison-strides")) == whole
        # the session replays those strides: their mean duration
        assert opened.duration_s == pytest.approx(mean(records[j]["duration_s"] for j in whole[0]), rel=1e-9)
        seek_from_page(page, context, live_server, opened, 40.0)
        assert chart_x(page) == pytest.approx(40.0, abs=1e-9)  # Fig 5.8's x is % of stride
        shown, x = slide_in_viewer(page, context, live_server, opened, 40.0)
        assert x == pytest.approx(shown, abs=0.06)

        # each of A's speed bins asks for exactly its strides; the open replay re-opens on them (on the
        # last bin picked: picks within REOPEN_AFTER_MS open one session), at the same cursor
        centres = [item["speed_bin_m_s"] for item in a["speed_bins"]]
        assert {0.8, 1.2} <= set(centres)
        first = opened
        for centre in centres:
            _pick_speed(page, centre)
            strides, comparison = _in_bin(records, a, ramp_id, centre), _in_bin(records, b, ramp_id, centre)
            assert strides and len(strides) < a["n"] and len(comparison) < len(whole[1])
            for group, listed in ((a, strides), (b, comparison)):  # as the API lists the bin's strides
                item = [item["trials"] for item in group["speed_bins"] if item["speed_bin_m_s"] == centre]
                assert item == ([[{"trial_id": ramp_id, "included": listed}]] if listed else [])
            assert (_listed(page, "requested-strides"), _listed(page, "requested-comparison-strides")) == (
                strides, comparison)
            caption = page.get_by_test_id("viewer-caption").inner_text()
            assert f"A's {len(strides)} strides of {ramp_log.name} at {centre:.1f} m/s" in caption
            assert (f"B's {len(comparison)} as the translucent leg" if comparison else
                    f"B has no strides at {centre:.1f} m/s in that trial") in caption
            assert "left out" not in caption  # B's strides in the other trial are all at 1.0 m/s
        opened = _replaying(page, strides, comparison)
        assert opened.session_id != first.session_id
        assert opened.duration_s == pytest.approx(mean(records[j]["duration_s"] for j in strides), rel=1e-9)
        with session_client(context, live_server) as api:
            cursor_s = api.get(cursor_url(opened.session_id)).json()["cursor_s"]
            assert 100 * cursor_s / opened.duration_s == pytest.approx(shown, abs=0.2)
            wait_session_gone(page, api, first.session_id)

        # at B's speed without A: nothing to replay, the replay ends
        (b_only,) = {item["speed_bin_m_s"] for item in b["speed_bins"]} - set(centres)
        _pick_speed(page, b_only)
        note = page.get_by_test_id("viewer-note")
        note.wait_for(state="visible", timeout=PAGE_TIMEOUT_MS)
        assert note.inner_text() == f"Group A has no strides at {b_only:.1f} m/s to replay."
        assert page.get_by_test_id("viewer-open").is_disabled()
        panel = page.get_by_test_id("viewer")
        assert panel.get_attribute("data-session") is None and panel.get_attribute("data-requested-strides") is None
        assert page.get_by_test_id("viewer-frame").count() == 0
        with session_client(context, live_server) as api:
            wait_session_gone(page, api, opened.session_id)

        # all speeds: the replay opens again by itself, on the whole groups, in the page's frame again
        _pick_speed(page, None)
        again = _replaying(page, *whole)
        assert again.session_id not in {first.session_id, opened.session_id} and note.is_hidden()
        assert page.get_by_test_id("viewer-frame").get_attribute("src") == f"/viewer/{again.session_id}/"
        assert "at all speeds" in page.get_by_test_id("viewer-caption").inner_text()
        assert again.duration_s == pytest.approx(first.duration_s, rel=1e-12)
    finally:
        context.close()
