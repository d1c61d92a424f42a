"""The `regenlab` command as a real process: generate-trial, analyze, simulate, errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mcap_bombs import FIRST_CHUNK_BYTE, declared_bomb
from regenlab_core.logio.limits import DEFAULT_MAX_CHUNK_BYTES

PHASES = {"stance_support", "stance_flexion", "swing_flexion", "swing_extension"}
STRIDE_KEYS = {
    "index", "t_start_s", "t_end_s", "duration_s", "swing_duration_s", "walking_speed_m_s", "peak_flexion_rad",
    "controller", "joint_mech_j", "motor_mech_j", "electrical_j", "battery_j", "regen_efficiency", "phases",
}


def regenlab(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "regenlab_core.cli", *args], capture_output=True, text=True, timeout=300, check=False
    )


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "trial.mcap"
    done = regenlab("generate-trial", "--out", str(out), "--speeds", "0.8,1.2", "--strides", "3", "--seed", "4")
    assert done.returncode == 0, done.stderr
    return out


def test_analyze_json_matches_the_generators_truth(generated: Path) -> None:
    done = regenlab("analyze", str(generated), "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    truth = json.loads(generated.with_name("trial.truth.json").read_text())["strides"]
    assert set(report) == {"strides", "summary", "warnings"}
    assert len(report["strides"]) == len(truth) == 6
    for stride, expected in zip(report["strides"], truth, strict=True):
        assert STRIDE_KEYS <= set(stride)
        assert set(stride["phases"]) == PHASES
        for phase in stride["phases"].values():
            assert {"duration_s", "joint_mech_j", "motor_mech_j", "electrical_j"} <= set(phase)
        phase_sum = sum(phase["electrical_j"] for phase in stride["phases"].values())
        assert phase_sum == pytest.approx(stride["electrical_j"], rel=1e-9, abs=1e-12)
        assert stride["electrical_j"] == pytest.approx(expected["electrical_j"], rel=0.01)


def test_analyze_table_lists_every_stride(generated: Path) -> None:
    done = regenlab("analyze", str(generated))
    assert done.returncode == 0, done.stderr
    assert "6 strides" in done.stdout
    assert "E_E [J]" in done.stdout


def test_simulate_json_reports_each_configuration() -> None:
    done = regenlab("simulate", "--speeds", "1.0", "--configurations", "baseline,optimized_swing", "--json")
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)["simulations"]
    assert [row["configuration"] for row in rows] == ["baseline", "optimized_swing"]
    assert rows[1]["electrical_j"] < rows[0]["electrical_j"] < 0


def test_simulate_reports_the_friction_reading_lead_screw_by_default_and_knee_on_request(tmp_path: Path) -> None:
    literal = tmp_path / "literal.json"
    literal.write_text('{"drive": {"friction_frame": "knee"}}', encoding="utf-8")
    reports = {}
    for name, extra in (("default", []), ("literal", ["--device", str(literal)])):
        done = regenlab("simulate", "--speeds", "1.0", "--configurations", "baseline", "--json", *extra)
        assert done.returncode == 0, done.stderr
        reports[name] = json.loads(done.stdout)
    assert reports["default"]["device"]["drive"]["friction_frame"] == "lead_screw"
    assert reports["literal"]["device"]["drive"]["friction_frame"] == "knee"
    assert reports["literal"]["device"]["leg"] == reports["default"]["device"]["leg"]  # it names its frame: today's leg
    reverse_drive = {name: sum(phase["motor_mech_j"] for phase in report["simulations"][0]["phases"].values())
                     / report["simulations"][0]["joint_mech_j"] for name, report in reports.items()}
    assert reverse_drive["literal"] > 0.85 and 0.28 <= reverse_drive["default"] <= 0.42  # E_M/E_K
    table = regenlab("simulate", "--speeds", "1.0", "--configurations", "baseline", "--device", str(literal)).stdout
    assert table.startswith("Table 5.2 friction literally at the knee, friction_frame 'knee'; leg m = 3 kg, I = 0.3")


def test_bad_log_is_an_error_on_stderr_with_nonzero_exit(tmp_path: Path) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_bytes(b"this is not a log at all\n")
    done = regenlab("analyze", str(bad), "--json")
    assert done.returncode == 2
    assert done.stdout == ""
    assert "notes.mcap" in done.stderr


def test_a_decompression_bomb_is_refused_at_the_core_limits(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(declared_bomb("zstd", 4 << 30))
    done = regenlab("analyze", str(bomb), "--json")
    assert done.returncode == 2 and done.stdout == ""
    assert f"chunk 0 at byte {FIRST_CHUNK_BYTE} declares {4 << 30} bytes uncompressed; at most " \
           f"{DEFAULT_MAX_CHUNK_BYTES} are allowed per chunk" in done.stderr


def test_bad_device_profile_names_the_field(generated: Path, tmp_path: Path) -> None:
    device = tmp_path / "device.json"
    device.write_text(json.dumps({"drive": {"winding_resistance_ohm": -1}}))
    done = regenlab("analyze", str(generated), "--device", str(device))
    assert done.returncode == 2
    assert "drive.winding_resistance_ohm" in done.stderr
