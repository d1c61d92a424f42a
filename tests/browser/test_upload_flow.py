"""In headless Chromium: log in, upload a generated trial, follow the analysis job through the
UI's progress, and read every stride's energies off the trial page; they must equal the API's."""

from __future__ import annotations

import math
import re
from pathlib import Path

import httpx
import pytest

from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, session_client

JOB_TIMEOUT_MS = 180_000
PAGE_TIMEOUT_MS = 30_000
REL_TOLERANCE = 1e-9
SPEC = TrialSpec(speeds_m_s=(0.8, 1.2), strides_per_speed=6, switch_every=3, seed=11)
VIEWPORT = {"width": 1400, "height": 1000}


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "walk_0p8_1p2.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def _log_in(page, server: LiveServer) -> None:
    page.goto(f"{server.base_url}/trials")
    page.wait_for_url(re.compile(r"/login$"), timeout=PAGE_TIMEOUT_MS)  # no session yet: sent to the login page
    page.get_by_test_id("login-email").fill(server.email)
    page.get_by_test_id("login-password").fill(server.password)
    page.get_by_test_id("login-submit").click()
    page.wait_for_url(re.compile(r"/trials$"), timeout=PAGE_TIMEOUT_MS)
    assert page.get_by_test_id("user-email").inner_text() == server.email


def _page_values(page, field: str) -> dict[int, float]:
    cells = page.eval_on_selector_all(
        f'[data-testid^="stride-"][data-testid$="-{field}"]',
        "cells => cells.map(c => [c.dataset.testid, c.dataset.value])",
    )
    pattern = re.compile(rf"^stride-(\d+)-{field}$")
    return {int(pattern.match(testid).group(1)): float(value) for testid, value in cells}


def test_upload_follow_job_and_read_energies(browser, live_server: LiveServer, trial_log: Path, tmp_path: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        _log_in(page, live_server)
        page.get_by_test_id("upload-file").set_input_files(str(trial_log))
        page.get_by_test_id("upload-submit").click()

        page.locator('[data-testid="job-progress"][data-state="succeeded"]').wait_for(timeout=JOB_TIMEOUT_MS)
        assert page.get_by_test_id("upload-progress-bar").evaluate("bar => bar.value") == 100
        assert page.get_by_test_id("job-progress-bar").evaluate("bar => bar.value") == 100
        page.screenshot(path=str(tmp_path / "trials_page.png"), full_page=True)
        page.get_by_test_id("job-trial-link").click()
        page.wait_for_url(re.compile(r"/trials/[^/]+$"), timeout=PAGE_TIMEOUT_MS)
        trial_id = page.url.rsplit("/", 1)[1]
        page.get_by_test_id("stride-table").wait_for(timeout=PAGE_TIMEOUT_MS)
        page.locator('[data-testid="overlay-status"][data-state="done"]').wait_for(timeout=PAGE_TIMEOUT_MS)
        assert page.get_by_test_id("trial-status").inner_text() == "analyzed"

        with session_client(context, live_server) as api:
            response = api.get(f"/api/trials/{trial_id}/strides")
        assert response.status_code == 200
        api_strides = response.json()["strides"]
        assert len(api_strides) == len(SPEC.speeds_m_s) * SPEC.strides_per_speed
        for field in ("electrical_j", "joint_mech_j"):
            shown = _page_values(page, field)
            assert sorted(shown) == sorted(stride["index"] for stride in api_strides)
            for stride in api_strides:
                assert math.isclose(shown[stride["index"]], stride[field], rel_tol=REL_TOLERANCE, abs_tol=0.0), (
                    field, stride["index"])

        for testid in ("speed-summary", "phase-bars-electrical_j", "phase-bars-joint_mech_j", "overlay-knee-angle"):
            box = page.get_by_test_id(testid).bounding_box()
            assert box is not None and box["height"] > 200, testid
        with session_client(context, live_server) as api:
            csv = api.get(page.get_by_test_id("strides-csv").get_attribute("href"))
        assert csv.status_code == 200 and csv.headers["content-type"].startswith("text/csv")
        shot = tmp_path / "trial_page.png"
        page.screenshot(path=str(shot), full_page=True)
        print(f"screenshot: {shot}")
    finally:
        context.close()


def test_bad_upload_shows_the_server_problem(browser, live_server: LiveServer, trial_log: Path, tmp_path: Path) -> None:
    not_a_log = tmp_path / "cut_short.mcap"
    whole = trial_log.read_bytes()
    not_a_log.write_bytes(whole[: len(whole) // 2])
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        _log_in(page, live_server)
        page.get_by_test_id("upload-file").set_input_files(str(not_a_log))
        page.get_by_test_id("upload-submit").click()
        error = page.get_by_test_id("upload-error")
        error.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert "truncated" in error.inner_text() and "cut_short.mcap" in error.inner_text()
        with session_client(context, live_server) as api:
            trials = api.get("/api/trials").json()
        assert trials == []
    finally:
        context.close()


def test_spa_routes_and_asset_caching(live_server: LiveServer) -> None:
    page = httpx.get(f"{live_server.base_url}/trials/some-id")
    assert page.status_code == 200 and page.headers["cache-control"] == "no-cache"
    assert '<div id="app"' in page.text or 'id="app"' in page.text
    asset = re.search(r'src="(/assets/[^"]+\.js)"', page.text)
    assert asset is not None
    cached = httpx.get(f"{live_server.base_url}{asset.group(1)}")
    assert cached.status_code == 200 and "immutable" in cached.headers["cache-control"]
    missing_api = httpx.get(f"{live_server.base_url}/api/no-such-route")
    assert missing_api.status_code == 404 and missing_api.headers["content-type"].startswith("application/problem+json")
    assert httpx.get(f"{live_server.base_url}/assets/missing.js").status_code == 404
    outside = httpx.get(f"{live_server.base_url}/..%2f..%2fpyproject.toml")
    assert "[project]" not in outside.text  # paths never leave frontend/dist


def test_power_overlays_are_drawn(browser, live_server: LiveServer, trial_log: Path) -> None:
    """Joint and electrical power per stride come from the timeseries route's derived signals."""
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        _log_in(page, live_server)
        with session_client(context, live_server) as api:
            accepted = api.post("/api/trials", files={"file": (trial_log.name, trial_log.read_bytes(),
                                                                "application/octet-stream")})
        assert accepted.status_code == 202, accepted.text
        page.goto(f"{live_server.base_url}/trials/{accepted.json()['trial_id']}")
        page.locator('[data-testid="overlay-status"][data-state="done"]').wait_for(timeout=JOB_TIMEOUT_MS)
        assert "unavailable" not in page.get_by_test_id("overlay-status").inner_text()
        for testid in ("overlay-joint-power", "overlay-electrical-power"):
            box = page.get_by_test_id(testid).bounding_box()
            assert box is not None and box["height"] > 200, testid
    finally:
        context.close()
