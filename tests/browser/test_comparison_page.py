"""In headless Chromium: the comparison page of a generated three-controller trial shows the
API's group means and differences; its CSV, PNG and SVG downloads are non-empty and parse (the
CSVs carry the API's numbers, every figure's axes name their units); its report prints, with
Chromium's print to PDF, on one A4 page."""

from __future__ import annotations

import csv
import io
import re
import struct
import xml.etree.ElementTree as ElementTree
import zlib
from pathlib import Path
from typing import Any

import pytest

from regenlab_core.comparison import compared_fields
from regenlab_core.logio import write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial

from browser_support import LiveServer, log_in, session_client

JOB_TIMEOUT_MS = 180_000
PAGE_TIMEOUT_MS = 60_000
VIEWPORT = {"width": 1400, "height": 1000}
SPEC = TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=45, switch_every=15, seed=12)
SVG = "{http://www.w3.org/2000/svg}"
UNIT = re.compile(r"\[[^\]]+\]")


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "three_controllers.mcap"
    write_mcap(path, generate_trial(SPEC).samples)
    return path


def _analysed_trial(page, context, server: LiveServer, log: Path) -> str:
    with session_client(context, server) as api:
        accepted = api.post("/api/trials", files={"file": (log.name, log.read_bytes(), "application/octet-stream")})
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    page.goto(f"{server.base_url}/trials/{trial_id}")  # the trial page follows the analysis job live
    page.locator('[data-testid="trial-status"][data-status="analyzed"]').wait_for(timeout=JOB_TIMEOUT_MS)
    return trial_id


#: Chromium drops a download that follows ten others within a few seconds, so past the first few
#: real downloads the SVG buttons' files are taken where `saveFile` hands them to the browser:
#: the hidden link's click records its file name and the blob's bytes instead of downloading.
_CAPTURE_SAVES = """() => {
  window.__saves = [];
  const blobs = new Map();
  const createObjectURL = URL.createObjectURL.bind(URL);
  URL.createObjectURL = (blob) => { const url = createObjectURL(blob); blobs.set(url, blob); return url; };
  HTMLAnchorElement.prototype.click = function () {
    const blob = blobs.get(this.href);
    if (this.download && blob) window.__saves.push(blob.text().then((text) => [this.download, text]));
  };
}"""
REAL_SVG_DOWNLOADS = 2


def _saved(page, testid: str) -> tuple[str, bytes]:
    """The file a download button hands to the browser, after `_CAPTURE_SAVES`."""
    page.evaluate("() => { window.__saves = []; }")
    page.get_by_test_id(testid).click()
    saves = page.evaluate("() => Promise.all(window.__saves)")
    assert len(saves) == 1, (testid, len(saves))
    name, text = saves[0]
    return name, text.encode()


def _download(page, testid: str) -> tuple[str, bytes]:
    with page.expect_download(timeout=PAGE_TIMEOUT_MS) as info:
        page.get_by_test_id(testid).click()
    download = info.value
    path = download.path()
    assert path is not None, testid
    return download.suggested_filename, Path(path).read_bytes()


def _png_size(content: bytes) -> tuple[int, int]:
    """Width and height of a PNG, after checking its signature, every chunk's CRC and that the
    image data inflates to one filter byte plus the pixels of each row."""
    assert content[:8] == b"\x89PNG\r\n\x1a\n"
    at, chunks = 8, []
    while at < len(content):
        (length,) = struct.unpack(">I", content[at:at + 4])
        kind, data = content[at + 4:at + 8], content[at + 8:at + 8 + length]
        (crc,) = struct.unpack(">I", content[at + 8 + length:at + 12 + length])
        assert zlib.crc32(kind + data) == crc, kind
        chunks.append((kind, data))
        at += 12 + length
    assert chunks[0][0] == b"IHDR" and chunks[-1][0] == b"IEND"
    width, height, depth, colour = struct.unpack(">IIBB", chunks[0][1][:10])
    channels = {2: 3, 6: 4}[colour]
    pixels = zlib.decompress(b"".join(data for kind, data in chunks if kind == b"IDAT"))
    assert depth == 8 and len(pixels) == height * (1 + width * channels)
    return width, height


def _pdf_pages(content: bytes) -> int:
    assert content.startswith(b"%PDF-")
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", content))


def _api_comparison(context, server: LiveServer, trial_id: str) -> dict[str, Any]:
    body = {"a": {"trial_ids": [trial_id], "controller": "baseline"},
            "b": {"trial_ids": [trial_id], "controller": "optimized_swing"}}
    with session_client(context, server) as api:
        response = api.post("/api/comparisons", json=body)
    assert response.status_code == 200, response.text
    return response.json()


def test_comparison_page_downloads_and_one_page_report(browser, live_server: LiveServer, trial_log: Path,
                                                       tmp_path: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
    page = context.new_page()
    try:
        log_in(page, live_server)
        trial_id = _analysed_trial(page, context, live_server, trial_log)
        page.get_by_test_id("nav-compare").click()
        page.wait_for_url(re.compile(r"/compare$"), timeout=PAGE_TIMEOUT_MS)
        page.locator('[data-testid="compare-status"][data-state="idle"]').wait_for(timeout=PAGE_TIMEOUT_MS)
        # the form offers the trial's controllers; the latest trial is chosen, A and B its first two labels
        assert page.get_by_test_id("group-a-controller").input_value() == "baseline"
        assert page.get_by_test_id("group-b-controller").input_value() == "optimized_stance_swing"
        page.get_by_test_id("group-b-controller").select_option("optimized_swing")
        page.get_by_test_id("compare-submit").click()
        page.wait_for_url(re.compile(r"/compare\?a="), timeout=PAGE_TIMEOUT_MS)
        page.locator('[data-testid="compare-status"][data-state="done"]').wait_for(timeout=PAGE_TIMEOUT_MS)
        result = _api_comparison(context, live_server, trial_id)

        # the page's group means and counts are the API's, exactly
        for name in ("a", "b"):
            group = result["groups"][name]
            for key in ("n", "n_selected", "n_discarded_after_switch", "n_flagged"):
                assert int(page.get_by_test_id(f"group-{name}-{key}").get_attribute("data-value")) == group[key]
            for field in compared_fields():
                shown = page.get_by_test_id(f"stats-{field}-{name}-mean").get_attribute("data-value")
                expected = group["overall"]["fields"][field]["mean"]
                assert (float(shown) if shown else None) == expected, (name, field)
        assert (result["groups"]["a"]["n"], result["groups"]["b"]["n"]) == (39, 36)
        electrical = next(row for row in result["differences"] if row["field"] == "electrical_j")
        assert float(page.get_by_test_id("diff-all-electrical_j-mean_diff").get_attribute("data-value")) == \
            electrical["mean_diff"] < 0
        assert float(page.get_by_test_id("diff-all-electrical_j-p").get_attribute("data-value")) == \
            electrical["welch_p"] < 0.05

        # tables as CSV, with the API's numbers
        name, content = _download(page, "download-differences-csv")
        assert name.endswith("-differences.csv")
        rows = list(csv.DictReader(io.StringIO(content.decode())))
        assert len(rows) == len(result["differences"])
        for row, expected in zip(rows, result["differences"], strict=True):
            assert row["field"] == expected["field"]
            assert (float(row["mean_diff"]) if row["mean_diff"] else None) == expected["mean_diff"]
            assert (float(row["welch_p"]) if row["welch_p"] else None) == expected["welch_p"]
        _, content = _download(page, "download-stats-csv")
        stats_rows = list(csv.DictReader(io.StringIO(content.decode())))
        overall_a = {row["field"]: row for row in stats_rows if row["group"] == "A" and row["speed_bin_m_s"] == ""}
        assert float(overall_a["electrical_j"]["mean"]) == result["groups"]["a"]["overall"]["fields"]["electrical_j"]["mean"]
        assert overall_a["peak_flexion_rad"]["unit"] == "rad"

        # every figure as PNG and SVG; every SVG's axes carry their units
        charts = page.eval_on_selector_all(".figure-chart .chart", "boxes => boxes.map(box => box.dataset.testid)")
        assert {"avg-knee_angle_rad", "avg-commanded_damping_nms_rad", "avg-electrical_power_w", "avg-joint_power_w",
                "speed-peak_flexion_rad", "speed-duration_s", "speed-swing_duration_s", "speed-joint_mech_j",
                "speed-motor_mech_j", "speed-electrical_j", "speed-stance_flexion-electrical_j",
                "speed-swing_flexion-electrical_j", "speed-swing_extension-electrical_j", "speed-regen_efficiency",
                "battery-split"} <= set(charts)
        width, height = _png_size(_download(page, "avg-knee_angle_rad-png")[1])
        assert width > 300 and height > 200
        assert _png_size(_download(page, "battery-split-png")[1])[0] > 300
        for k, testid in enumerate(charts):
            if k == REAL_SVG_DOWNLOADS:
                page.evaluate(_CAPTURE_SAVES)
            name, content = (_download if k < REAL_SVG_DOWNLOADS else _saved)(page, f"{testid}-svg")
            assert name.endswith(f"{testid}.svg") and content
            svg = ElementTree.fromstring(content)
            assert svg.tag == f"{SVG}svg"
            texts = ["".join(node.itertext()) for node in svg.iter(f"{SVG}text")]
            assert sum(1 for text in texts if UNIT.search(text)) >= 2, (testid, texts)  # x and y axis titles
            if testid == "speed-electrical_j":
                assert "walking speed [m/s]" in texts and "electrical energy [J]" in texts
                n_points = result["groups"]["a"]["n"] + result["groups"]["b"]["n"]
                assert len(list(svg.iter(f"{SVG}circle"))) == n_points
                assert len(list(svg.iter(f"{SVG}polyline"))) == 2  # the two trend lines
            if testid == "avg-knee_angle_rad":
                assert len(list(svg.iter(f"{SVG}polygon"))) == 2  # the SD bands

        # the report alone in print, and on one A4 page
        page.emulate_media(media="print")
        assert page.get_by_test_id("report").is_visible() and not page.get_by_test_id("groups").is_visible()
        report = page.get_by_test_id("report").inner_text()
        assert "three_controllers.mcap" in report and re.search(r"Report of \d{4}-\d{2}-\d{2}", report)
        assert "Group A: baseline" in report and "Group B: optimized_swing" in report
        assert "39 strides compared of 45 (6 discarded after a controller switch, 0 flagged)" in report
        assert "Parameter revisions:" in report
        assert page.locator(".report-figures img").count() == 6
        pdf = page.pdf(path=str(tmp_path / "comparison-report.pdf"), format="A4", print_background=True)
        assert _pdf_pages(pdf) == 1
        print(f"report: {tmp_path / 'comparison-report.pdf'}, {len(pdf)} bytes, {_pdf_pages(pdf)} page")
        page.emulate_media(media="screen")
        page.screenshot(path=str(tmp_path / "comparison_page.png"), full_page=True)
    finally:
        context.close()


def test_a_bad_group_shows_the_servers_problem(browser, live_server: LiveServer, trial_log: Path) -> None:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    try:
        log_in(page, live_server)
        page.goto(f"{live_server.base_url}/compare?a={'0' * 32}&b={'0' * 32}")
        error = page.get_by_test_id("compare-error")
        error.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert "no trial with id" in error.inner_text()
        assert page.get_by_test_id("compare-status").get_attribute("data-state") == "error"
    finally:
        context.close()
