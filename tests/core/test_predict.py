"""Prediction on recorded strides, judged by counterfactual trials: two trials generated with the
same seed under two parameter sets are the same walk under two controllers, so predicting the
first under the second's parameters must give what the second trial's analysis measures."""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from regenlab_core import drive as drive_model
from regenlab_core.analysis import analyze
from regenlab_core.cli import main
from regenlab_core.errors import LogFormatError, ParameterError
from regenlab_core.logio import McapLayout, read_trial, write_mcap
from regenlab_core.predict import predict_basis, predict_trial, prediction_basis
from regenlab_core.samples import TrialSamples
from regenlab_core.simulate import simulate_swing_reference
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import ControllerParams
from regenlab_schema.prediction import PredictionLimits, PredictionRecord

TABLE_5_3 = ControllerParams()
# Every configuration at every speed: two strides of each, in turn
SPEC = TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=6, switch_every=2, seed=11)
CHANGES = {
    "gamma1 +30 %": {"flexion_gamma1_nms_rad_per_m_s": TABLE_5_3.flexion_gamma1_nms_rad_per_m_s * 1.3},
    "gamma1 -30 %": {"flexion_gamma1_nms_rad_per_m_s": TABLE_5_3.flexion_gamma1_nms_rad_per_m_s * 0.7},
    "delta_M x 0.5": {"extension_delta_m_nms_rad_per_m_s": TABLE_5_3.extension_delta_m_nms_rad_per_m_s * 0.5},
}


def _changed(name: str) -> ControllerParams:
    return TABLE_5_3.model_copy(update=CHANGES[name])


@lru_cache(maxsize=None)
def _trial_log(change: str | None, encoding: str, folder: Path) -> Path:
    params = TABLE_5_3 if change is None else _changed(change)
    path = folder / f"{change or 'table5.3'}-{encoding}.mcap".replace(" ", "_")
    write_mcap(path, generate_trial(SPEC, params=params).samples, McapLayout(encoding=encoding))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("counterfactual")


def _swing_electrical_j(stride) -> float:
    return stride.phases["swing_flexion"].electrical_j + stride.phases["swing_extension"].electrical_j


@pytest.mark.parametrize("encoding", ["per_sample", "block"])
@pytest.mark.parametrize("change", sorted(CHANGES))
def test_prediction_is_what_the_counterfactual_trial_measures(folder: Path, change: str, encoding: str) -> None:
    recorded = read_trial(_trial_log(None, encoding, folder))
    walked = analyze(read_trial(_trial_log(change, encoding, folder)))
    predicted = predict_trial(recorded, _changed(change))
    assert [s["index"] for s in predicted["strides"]] == [s.index for s in walked.strides] == list(range(18))
    speeds = set()
    for mine, theirs in zip(predicted["strides"], walked.strides):
        assert mine["configuration"] == theirs.controller
        measured = _swing_electrical_j(theirs)
        assert mine["electrical_j"] == pytest.approx(measured, rel=0.05), (change, theirs.index)
        assert abs(math.degrees(mine["peak_flexion_rad"] - theirs.peak_flexion_rad)) <= 1.0, (change, theirs.index)
        speeds.add(round(theirs.walking_speed_m_s, 1))
    assert speeds == {0.8, 1.0, 1.2}
    # the change matters: the recorded trial's own strides are not already the prediction
    unchanged = predict_trial(recorded, TABLE_5_3)
    moved = [abs(a["electrical_j"] - b["electrical_j"]) for a, b in zip(predicted["strides"], unchanged["strides"])]
    assert max(moved) > 0.01


def test_the_recorded_parameters_predict_the_recorded_trial(folder: Path) -> None:
    recorded = read_trial(_trial_log(None, "block", folder))
    predicted, measured = predict_trial(recorded, TABLE_5_3), analyze(recorded)
    for mine, theirs in zip(predicted["strides"], measured.strides):
        assert mine["electrical_j"] == pytest.approx(_swing_electrical_j(theirs), rel=0.05)
    summary = predicted["summary"]
    assert summary["n_strides"] == 18
    assert summary["recorded_mean_electrical_j"] == pytest.approx(np.mean([_swing_electrical_j(s) for s in measured.strides]))


def test_more_swing_flexion_damping_lowers_peak_flexion_on_every_stride(folder: Path) -> None:
    recorded = read_trial(_trial_log(None, "block", folder))
    softer = predict_trial(recorded, TABLE_5_3, configuration="baseline")
    stiffer = predict_trial(recorded, TABLE_5_3.model_copy(update={"flexion_gamma0_nms_rad": 0.0}),
                            configuration="baseline")
    for a, b in zip(softer["strides"], stiffer["strides"]):
        assert b["peak_flexion_rad"] < a["peak_flexion_rad"] - math.radians(0.5), a["index"]
        assert b["configuration"] == "baseline"


def test_saturation_is_reported_where_the_command_exceeds_the_short_circuit_limit(folder: Path) -> None:
    recorded = read_trial(_trial_log(None, "block", folder))
    heavy = TABLE_5_3.model_copy(update={"flexion_gamma0_nms_rad": 3.0})
    predicted = predict_trial(recorded, heavy, configuration="baseline")
    saturated = [s for s in predicted["strides"] if s["saturated_samples"]]
    assert saturated, "a flexion damping of 3 N·m·s/rad exceeds (k·n)²/R"
    for stride in predicted["strides"]:
        knee = np.array(stride["knee_angle_rad"])
        over = np.array(stride["commanded_damping_nms_rad"]) > drive_model.short_circuit_damping_knee(knee, recorded.device.drive)
        assert bool(stride["saturated_samples"]) == bool(over.any()), stride["index"]
        named = [w for w in predicted["warnings"] if w.startswith(f"stride {stride['index']}: the commanded damping")]
        assert len(named) == int(bool(stride["saturated_samples"]))
        applied = np.array(stride["damping_knee_nms_rad"])
        assert np.all(applied <= drive_model.short_circuit_damping_knee(knee, recorded.device.drive) * (1 + 1e-12))
        # the same damping at the motor, b_M = b_K / n(θ_K)² (5.2): reflected back it is the knee's
        n = drive_model.transmission_ratio(knee, recorded.device.drive)
        motor = np.array(stride["damping_motor_nms_rad"])
        assert motor.shape == applied.shape and np.all(n > 1.0)
        np.testing.assert_allclose(motor * n**2, applied, rtol=1e-12, atol=1e-15)


def test_kinematic_limits_are_warnings_naming_stride_and_value(folder: Path) -> None:
    recorded = read_trial(_trial_log(None, "block", folder))
    strict = PredictionLimits(peak_flexion_min_rad=math.radians(80.0), peak_flexion_max_rad=math.radians(90.0),
                              terminal_velocity_max_rad_s=1e-3)
    predicted = predict_trial(recorded, TABLE_5_3, limits=strict)
    for stride in predicted["strides"]:
        peak = f"stride {stride['index']}: predicted peak flexion {math.degrees(stride['peak_flexion_rad']):.1f}° is outside 80–90°"
        assert peak in predicted["warnings"]
        assert any(w.startswith(f"stride {stride['index']}: predicted terminal extension velocity") for w in predicted["warnings"])
    relaxed = predict_trial(recorded, TABLE_5_3, limits=PredictionLimits(
        peak_flexion_min_rad=0.1, peak_flexion_max_rad=3.0, terminal_velocity_max_rad_s=100.0))
    assert not [w for w in relaxed["warnings"] if "peak flexion" in w or "terminal" in w]
    with pytest.raises(ValueError, match="peak_flexion_min_rad"):
        PredictionLimits(peak_flexion_min_rad=1.2, peak_flexion_max_rad=1.0)


def test_a_stride_of_an_unknown_controller_needs_a_configuration(folder: Path) -> None:
    samples = read_trial(_trial_log(None, "block", folder))
    signals = dict(samples.signals)
    signals["controller"] = np.full(len(samples), "firmware_v7", dtype=object)
    relabelled = TrialSamples(t_s=samples.t_s, signals=signals, device=samples.device)
    with pytest.raises(ParameterError, match=r"stride 0 .* 'firmware_v7'.*give a configuration"):
        predict_trial(relabelled, TABLE_5_3)
    assert {s["configuration"] for s in predict_trial(relabelled, TABLE_5_3, configuration="optimized_swing")["strides"]} \
        == {"optimized_swing"}
    with pytest.raises(ParameterError, match="unknown controller configuration 'fast'"):
        predict_trial(samples, TABLE_5_3, configuration="fast")


def test_a_log_without_strides_is_an_error_naming_why(folder: Path) -> None:
    samples = read_trial(_trial_log(None, "block", folder))
    signals = dict(samples.signals)
    signals["axial_force_n"] = np.zeros(len(samples))
    standing = TrialSamples(t_s=samples.t_s, signals=signals, device=samples.device)
    with pytest.raises(LogFormatError, match="no complete stride"):
        predict_trial(standing, TABLE_5_3)


def test_predict_json_is_the_cores_prediction(folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = _trial_log(None, "block", folder)
    parameters = tmp_path / "gamma1.json"
    parameters.write_text(json.dumps(CHANGES["gamma1 +30 %"]))
    assert main(["predict", str(log), "--parameters", str(parameters), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    expected = predict_trial(read_trial(log), _changed("gamma1 +30 %"))
    assert set(printed) == {"strides", "summary", "warnings"}
    assert [s["electrical_j"] for s in printed["strides"]] == [s["electrical_j"] for s in expected["strides"]]
    assert {"index", "peak_flexion_rad", "terminal_velocity_rad_s", "swing_duration_s", "phases", "knee_angle_rad",
            "damping_knee_nms_rad", "t_s"} <= set(printed["strides"][0])
    assert set(printed["strides"][0]["phases"]) == {"swing_flexion", "swing_extension"}
    assert PredictionRecord.model_validate(printed, strict=True).model_dump() == printed
    assert main(["predict", str(log), "--parameters", str(parameters)]) == 0
    table = capsys.readouterr().out
    assert "18 strides; swing electrical energy predicted" in table


@pytest.mark.parametrize("command", ["predict", "simulate", "generate-trial"])
def test_a_parameters_file_with_an_unknown_name_is_refused_naming_it(folder: Path, tmp_path: Path, command: str,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    parameters = tmp_path / "typo.json"
    parameters.write_text(json.dumps({"flexion_gamma9": 1.0}))
    args = {"predict": [str(_trial_log(None, "block", folder))], "simulate": [],
            "generate-trial": ["--out", str(tmp_path / "x.mcap")]}[command]
    assert main([command, *args, "--parameters", str(parameters)]) == 2
    assert f"parameters file {parameters}: field flexion_gamma9: Extra inputs are not permitted" in capsys.readouterr().err


def test_simulate_and_generate_take_a_partial_parameters_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parameters = tmp_path / "delta.json"
    parameters.write_text(json.dumps(CHANGES["delta_M x 0.5"]))
    assert main(["simulate", "--speeds", "1.0", "--configurations", "optimized_swing", "--parameters", str(parameters),
                 "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["simulations"][0]
    expected = simulate_swing_reference(1.0, "optimized_swing", params=_changed("delta_M x 0.5"))
    assert row["peak_flexion_rad"] == pytest.approx(float(expected.peak_flexion_rad[0]), rel=1e-12)
    out = tmp_path / "delta.mcap"
    spec = ["--speeds", "1.0", "--strides", "3", "--seed", "4"]
    assert main(["generate-trial", "--out", str(out), *spec, "--parameters", str(parameters)]) == 0
    truth = json.loads(out.with_name("delta.truth.json").read_text())
    assert truth["params"]["extension_delta_m_nms_rad_per_m_s"] == pytest.approx(0.5 * TABLE_5_3.extension_delta_m_nms_rad_per_m_s)


def test_the_basis_of_stored_records_predicts_what_predict_trial_does(folder: Path) -> None:
    """The service's seam: the stride records as stored (JSON) and the log's numeric columns give
    the same swings, bit for bit, as the samples and their analysis."""
    recorded = read_trial(_trial_log(None, "per_sample", folder))
    stored = json.loads(json.dumps(analyze(recorded).to_dict()["strides"]))
    numeric = {"t_s": recorded.t_s, **{name: column for name, column in recorded.signals.items()
                                        if column.dtype.kind == "f"}}
    basis = prediction_basis(numeric, stored, recorded.device)
    assert [swing.index for swing in basis.swings] == list(range(18))
    changed = _changed("gamma1 +30 %")
    for configuration in (None, "optimized_swing"):
        assert predict_basis(basis, changed, configuration=configuration) == predict_trial(
            recorded, changed, configuration=configuration)
    with pytest.raises(LogFormatError, match="no complete stride"):
        prediction_basis(numeric, [], recorded.device)
