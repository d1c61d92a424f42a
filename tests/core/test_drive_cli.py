"""`regenlab drive damping|invert|table`: the JSON contract, identities of the averaged model
(3.15)/(3.16), input errors (exit status 2 naming the field), and one real process."""

from __future__ import annotations

import subprocess
from pathlib import Path

import orjson
import pytest

from regenlab_core.cli import EXIT_INPUT_ERROR, main
from regenlab_core.pwm.averaged import max_speed_rad_s
from regenlab_core.pwm.cli import CLI_MAX_ITERATIONS
from regenlab_core.pwm.lookup import lookup, table_from_dict
from regenlab_schema import PWM_DRIVE_PRESETS

ROOT = Path(__file__).resolve().parents[2]
TABLE_3_2 = PWM_DRIVE_PRESETS["table3.2"]


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main(list(argv)) == 0
    return orjson.loads(capsys.readouterr().out)


def _short_circuit(params) -> float:
    return params.torque_constant_nm_per_a**2 / (params.winding_resistance_ohm + 2 * params.switch_on_resistance_ohm)


def test_damping_json_contract_and_short_circuit_identity(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, "drive", "damping", "--u", "1", "--omega", "300", "--json")
    assert set(out) == {"damping_nms_rad", "regime", "avg_current_a", "regenerated_power_w"}
    # u = 1 shorts the leads every period: z = k²/(R_W + 2R_ON), i = kω/(R_W + 2R_ON), no power out
    assert out["damping_nms_rad"] == pytest.approx(_short_circuit(TABLE_3_2), rel=1e-12)
    assert out["avg_current_a"] == pytest.approx(out["damping_nms_rad"] * 300 / TABLE_3_2.torque_constant_nm_per_a)
    assert out["regime"] == "continuous" and out["regenerated_power_w"] == pytest.approx(0.0, abs=1e-12)


def test_damping_regimes_and_signs(capsys: pytest.CaptureFixture[str]) -> None:
    below = 0.5 * max_speed_rad_s(TABLE_3_2)
    open_leads = _json(capsys, "drive", "damping", "--u", "0", "--omega", str(below), "--json")
    assert open_leads == {"damping_nms_rad": 0.0, "regime": "open", "avg_current_a": 0.0, "regenerated_power_w": 0.0}
    low_duty = _json(capsys, "drive", "damping", "--u", "0.05", "--omega", "200", "--json")
    assert low_duty["regime"] == "discontinuous"
    assert low_duty["damping_nms_rad"] > 0.0 and low_duty["regenerated_power_w"] > 0.0
    # magnitudes: the direction of motion does not matter
    reverse = _json(capsys, "drive", "damping", "--u", "0.05", "--omega", "-200", "--json")
    assert reverse == low_duty


def test_damping_with_table_4_1_motor(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json(capsys, "drive", "damping", "--u", "1", "--omega", "500", "--motor", "table4.1", "--json")
    assert out["damping_nms_rad"] == pytest.approx(_short_circuit(PWM_DRIVE_PRESETS["table4.1"]), rel=1e-12)


def test_invert_round_trips_through_damping(capsys: pytest.CaptureFixture[str]) -> None:
    target = 0.4 * _short_circuit(TABLE_3_2)
    inverse = _json(capsys, "drive", "invert", "--damping", repr(target), "--omega", "400", "--json")
    assert set(inverse) == {"u", "achievable", "iterations"}
    assert inverse["achievable"] is True and 0.0 <= inverse["u"] <= 1.0
    assert 1 <= inverse["iterations"] <= CLI_MAX_ITERATIONS
    forward = _json(capsys, "drive", "damping", "--u", repr(inverse["u"]), "--omega", "400", "--json")
    assert forward["damping_nms_rad"] == pytest.approx(target, rel=1e-3)  # the dissertation's 0.1 %


def test_invert_unachievable_saturates(capsys: pytest.CaptureFixture[str]) -> None:
    target = 2.0 * _short_circuit(TABLE_3_2)
    out = _json(capsys, "drive", "invert", "--damping", repr(target), "--omega", "400", "--json")
    assert out["u"] == 1.0 and out["achievable"] is False


def test_readable_lines(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["drive", "damping", "--u", "0.5", "--omega", "300"]) == 0
    line = capsys.readouterr().out
    assert "table3.2" in line and "N·m·s/rad" in line and line.count("\n") == 1
    assert main(["drive", "invert", "--damping", "1e-4", "--omega", "300"]) == 0
    assert "u = " in capsys.readouterr().out


def test_table_json_and_c_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ff.json"
    summary = _json(capsys, "drive", "table", "--out", str(out), "--motor", "table4.1", "--n-current", "100",
                    "--n-velocity", "50", "--json")
    assert summary["shape"] == [100, 50] and summary["report"]["table"]["points"] > 0
    table = table_from_dict(orjson.loads(out.read_bytes()))
    assert table.duty.shape == (100, 50) and table.params.name == "table4.1"
    assert 0.0 <= float(lookup(table, 0.5, 300.0)) <= 1.0
    header = tmp_path / "ff.h"
    assert main(["drive", "table", "--out", str(header), "--n-current", "20", "--n-velocity", "10"]) == 0
    printed = capsys.readouterr().out
    assert "table:" in printed and "plane:" in printed
    assert "static const int16_t REGENLAB_FF_DUTY" in header.read_text(encoding="utf-8")


def test_motor_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    custom = TABLE_3_2.model_copy(update={"name": "bench", "winding_resistance_ohm": 0.5})
    path = tmp_path / "motor.json"
    path.write_text(custom.model_dump_json(), encoding="utf-8")
    out = _json(capsys, "drive", "damping", "--u", "1", "--omega", "300", "--motor", str(path), "--json")
    assert out["damping_nms_rad"] == pytest.approx(_short_circuit(custom), rel=1e-12)


@pytest.mark.parametrize(
    ("content", "field"),
    [('{"inductance_h": -1}', "inductance_h"), ('{"torque_constant": 0.01}', "torque_constant"),
     ('{"schema_version": 7}', "(top level)")],
)
def test_invalid_motor_file_names_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str,
                                            field: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(content, encoding="utf-8")
    assert main(["drive", "damping", "--u", "0.5", "--omega", "100", "--motor", str(path)]) == EXIT_INPUT_ERROR
    message = capsys.readouterr().err
    assert field in message and str(path) in message


def test_missing_motor_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.json"
    assert main(["drive", "invert", "--damping", "1e-4", "--omega", "100", "--motor", str(missing)]) == EXIT_INPUT_ERROR
    assert "cannot read" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "field"),
    [(["damping", "--u", "1.5", "--omega", "100"], "--u"),
     (["damping", "--u", "0.5", "--omega", "nan"], "--omega"),
     (["invert", "--damping=-1e-4", "--omega", "100"], "--damping"),
     (["table", "--out", "x.json", "--n-current", "1"], "--n-current"),
     (["table", "--out", "x.json", "--velocity-max", "-5"], "--velocity-max")],
)
def test_invalid_values_exit_2_naming_the_field(capsys: pytest.CaptureFixture[str], argv: list[str], field: str) -> None:
    assert main(["drive", *argv]) == EXIT_INPUT_ERROR
    assert field in capsys.readouterr().err


def test_unparsable_number_is_an_argparse_error() -> None:
    with pytest.raises(SystemExit) as caught:
        main(["drive", "damping", "--u", "half", "--omega", "100"])
    assert caught.value.code == 2


def test_real_process() -> None:
    done = subprocess.run([str(ROOT / ".venv" / "bin" / "regenlab"), "drive", "damping", "--u", "1", "--omega", "300",
                           "--motor", "table4.1", "--json"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    out = orjson.loads(done.stdout)
    assert out["damping_nms_rad"] == pytest.approx(_short_circuit(PWM_DRIVE_PRESETS["table4.1"]), rel=1e-12)
    bad = subprocess.run([str(ROOT / ".venv" / "bin" / "regenlab"), "drive", "damping", "--u", "2", "--omega", "300"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert bad.returncode == 2 and "--u" in bad.stderr
