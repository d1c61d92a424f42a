"""Friction (and leg) identification from swing phases: (5.4) against (5.1).

Generated trials carry friction drawn within ±50 % of Table 5.2 and the generator's sensor
noise, but their logs are written with the default friction in `regenlab.device`, so the
identification cannot read the truth. Profiles are built explicitly (frame, leg), so the tests
hold whatever the default profile is.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import orjson
import pytest

from regenlab_core import drive as drive_model
from regenlab_core.cli import EXIT_INPUT_ERROR, main
from regenlab_core.errors import LogFormatError, ParameterError
from regenlab_core.identify import (
    FRICTION_FIELDS,
    IdentifyOptions,
    SwingSamples,
    balance_terms,
    fit_balance,
    identify,
    unbiased_current_magnitude,
)
from regenlab_core.leg import shank_acceleration
from regenlab_core.logio import McapLayout, read_trial, write_csv, write_mcap
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import DeviceProfile, DriveParams, LegParams

LEG = LegParams(shank_foot_mass_kg=3.0, inertia_about_knee_kg_m2=0.25, com_distance_m=0.25)
DEFAULT_FRICTION = {name: DriveParams.model_fields[name].default for name in FRICTION_FIELDS}
SPEC = TrialSpec(speeds_m_s=(0.9, 1.1), strides_per_speed=10, switch_every=5)


def _drawn_leg(rng: np.random.Generator) -> LegParams:
    """m, I and l each within ±50 % of the default leg, drawn again until I ≥ m·l² (a real body)."""
    default = LegParams()
    while True:
        mass, inertia, distance = (value * rng.uniform(0.5, 1.5) for value in (
            default.shank_foot_mass_kg, default.inertia_about_knee_kg_m2, default.com_distance_m))
        if inertia >= mass * distance**2:
            return LegParams(shank_foot_mass_kg=mass, inertia_about_knee_kg_m2=inertia, com_distance_m=distance)


def _drawn_device(seed: int, frame: str) -> DeviceProfile:
    """Friction within ±50 % of Table 5.2 and, in the lead-screw frame, a leg within ±50 % of the default."""
    rng = np.random.default_rng(1000 + seed)
    friction = {name: value * rng.uniform(0.5, 1.5) for name, value in DEFAULT_FRICTION.items()}
    leg = _drawn_leg(rng) if frame == "lead_screw" else LEG
    return DeviceProfile(drive=DriveParams(friction_frame=frame, **friction), leg=leg)


def _nominal(device: DeviceProfile) -> DeviceProfile:
    """What the log says: the device with Table 5.2's friction, not the drawn one (and its leg: with
    a braking-only drive the leg cannot be identified with the friction)."""
    return device.model_copy(update={"drive": device.drive.model_copy(update=DEFAULT_FRICTION)})


_CASES: dict[tuple[int, str], tuple[DeviceProfile, Path]] = {}


def _case(seed: int, frame: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[DeviceProfile, Path]:
    """A generated trial of a drawn device, written (per-sample or block) with the nominal profile."""
    if (seed, frame) not in _CASES:
        truth = _drawn_device(seed, frame)
        trial = generate_trial(dataclasses.replace(SPEC, seed=seed), device=truth)
        path = tmp_path_factory.mktemp("identify") / f"{frame}-{seed}.mcap"
        encoding = "per_sample" if seed % 2 else "block"
        write_mcap(path, dataclasses.replace(trial.samples, device=_nominal(truth)), McapLayout(encoding=encoding))
        _CASES[(seed, frame)] = truth, path
    return _CASES[(seed, frame)]


def _identified(seed: int, frame: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, bool], dict[str, bool]]:
    truth, path = _case(seed, frame, tmp_path_factory)
    samples = read_trial(path)
    assert {name: getattr(samples.device.drive, name) for name in FRICTION_FIELDS} == DEFAULT_FRICTION
    assert samples.device.drive.friction_frame == frame
    result = identify(samples)
    assert result.device.drive.friction_frame == frame
    within, inside = {}, {}
    for name in FRICTION_FIELDS:
        true_value = getattr(truth.drive, name)
        estimate = result.fit.values[name]
        lo, hi = result.fit.ci95[name]
        within[name] = abs(estimate - true_value) <= 0.1 * true_value
        inside[name] = lo <= true_value <= hi
    assert result.strides_used == len(SPEC.speeds_m_s) * SPEC.strides_per_speed
    # the implied friction's variance explained: noise weighs ~10x more against the knee frame's friction
    # (0.53 with the re-tuned baseline ramp, whose short extension leaves fewer fast samples); the drawn
    # legs' I scales the differentiated shank velocity's noise (0.979 the lowest of the ten)
    assert {"lead_screw": 0.97, "knee": 0.45}[frame] < result.fit.r2 <= 1.0
    return within, inside


def test_lead_screw_friction_is_identified_within_10_percent_and_its_interval(
        tmp_path_factory: pytest.TempPathFactory) -> None:
    outcomes = [_identified(seed, "lead_screw", tmp_path_factory) for seed in range(10)]
    for name in FRICTION_FIELDS:
        assert sum(within[name] for within, _ in outcomes) >= 9, name
        # 10 of 10 each today (tools/identification_coverage.py: 30 seeds, mean error within 0.1 half-widths)
        assert sum(inside[name] for _, inside in outcomes) >= 9, name


def test_knee_frame_friction_is_inside_its_interval_and_beta_within_10_percent(
        tmp_path_factory: pytest.TempPathFactory) -> None:
    # Table 5.2 read at the knee is ~10x smaller than on the lead screw against the same sensor
    # noise: b and τ_C are not determined to 10 % by 20 strides, but their intervals say so.
    outcomes = [_identified(seed, "knee", tmp_path_factory) for seed in range(4)]
    assert sum(within["friction_current_sensitivity_nm_per_a"] for within, _ in outcomes) >= 3
    for name in FRICTION_FIELDS:
        assert sum(inside[name] for _, inside in outcomes) >= 3, name


def test_the_current_magnitude_is_unbiased_by_sensor_noise() -> None:
    """|i + e| overstates |i| by about 0.8·σ where the current is zero (the unbraked start of swing
    extension), which loads on β and τ_C; the neighbours' sign keeps the noise linear."""
    rng = np.random.default_rng(7)
    noise_a = 0.01 * rng.standard_normal(200_000)
    zero, braking = noise_a, -2.0 + noise_a
    assert np.mean(np.abs(zero)) == pytest.approx(0.01 * np.sqrt(2.0 / np.pi), rel=0.01)
    assert abs(np.mean(unbiased_current_magnitude(zero))) < 2e-5
    assert np.mean(unbiased_current_magnitude(braking)) == pytest.approx(2.0, abs=1e-4)
    assert np.array_equal(unbiased_current_magnitude(braking), 2.0 - noise_a)


def _exact_swing(frame: str, seed: int) -> tuple[SwingSamples, DeviceProfile]:
    """Samples made from (5.1) and (5.4) directly: θ̈_S of (5.4) under τ_K of (5.1), with a current
    of either sign (motoring too, so the leg is determined)."""
    rng = np.random.default_rng(seed)
    device = DeviceProfile(drive=DriveParams(friction_frame=frame, coulomb_friction_nm=0.041,
                                             viscous_friction_nms_rad=0.0031,
                                             friction_current_sensitivity_nm_per_a=0.047),
                           leg=LegParams(shank_foot_mass_kg=3.2, inertia_about_knee_kg_m2=0.27, com_distance_m=0.23))
    n = 2000
    knee = rng.uniform(0.1, 1.2, n)
    velocity = rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 5.0, n)
    current = rng.normal(0.0, 2.0, n)
    shank = rng.uniform(-0.5, 0.8, n)
    ax, ay = rng.normal(0.0, 5.0, n), rng.normal(0.0, 5.0, n)
    torque = drive_model.joint_torque(knee, velocity, current, device.drive)
    accel = shank_acceleration(shank, torque, ax, ay, device.leg)
    swing = SwingSamples(stride=np.arange(n) // 100, knee_angle_rad=knee, knee_velocity_rad_s=velocity,
                         motor_current_a=current, shank_angle_rad=shank, shank_accel_rad_s2=accel,
                         knee_accel_x_m_s2=ax, knee_accel_y_m_s2=ay)
    return swing, device


@pytest.mark.parametrize("frame", ["knee", "lead_screw"])
def test_noise_free_balance_returns_the_parameters(frame: str) -> None:
    swing, device = _exact_swing(frame, seed=3)
    terms = balance_terms(swing, device.drive)
    known_leg = fit_balance(terms, swing.stride, device.leg)
    unknown_leg = fit_balance(terms, swing.stride, None)
    for name in FRICTION_FIELDS:
        assert known_leg.values[name] == pytest.approx(getattr(device.drive, name), rel=1e-9)
        assert unknown_leg.values[name] == pytest.approx(getattr(device.drive, name), rel=1e-9)
    assert unknown_leg.values["inertia_about_knee_kg_m2"] == pytest.approx(0.27, rel=1e-9)
    assert unknown_leg.values["mass_com_distance_kg_m"] == pytest.approx(3.2 * 0.23, rel=1e-9)
    assert known_leg.r2 == pytest.approx(1.0, abs=1e-12)
    assert known_leg.rms_residual_nm < 1e-12


def test_the_leg_is_refused_when_the_drive_only_brakes(tmp_path_factory: pytest.TempPathFactory) -> None:
    _, path = _case(0, "lead_screw", tmp_path_factory)
    with pytest.raises(ParameterError, match="proportional to the β regressor"):
        identify(read_trial(path), options=IdentifyOptions(identify_leg=True))


def test_a_log_without_swing_is_a_clear_error(tmp_path_factory: pytest.TempPathFactory) -> None:
    _, path = _case(1, "lead_screw", tmp_path_factory)
    samples = read_trial(path)
    standing = dataclasses.replace(samples, signals=samples.signals | {"axial_force_n": np.full(len(samples), 700.0)})
    with pytest.raises(LogFormatError, match="no swing phase") as error:
        identify(standing)
    assert error.value.code == "no_swing"


@pytest.mark.parametrize("channel", ["motor_current_a", "shank_velocity_rad_s"])
def test_a_missing_channel_is_named(channel: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    _, path = _case(1, "lead_screw", tmp_path_factory)
    samples = read_trial(path)
    lacking = dataclasses.replace(samples, signals={k: v for k, v in samples.signals.items() if k != channel})
    with pytest.raises(LogFormatError, match=channel) as error:
        identify(lacking)
    assert error.value.where["field"] == channel


def test_cli_prints_the_profile_in_the_given_frame(tmp_path_factory: pytest.TempPathFactory, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    truth, path = _case(1, "lead_screw", tmp_path_factory)
    device_file = tmp_path / "device.json"
    device_file.write_text(_nominal(truth).model_dump_json())
    assert main(["identify", str(path), "--device", str(device_file), "--json"]) == 0
    report = orjson.loads(capsys.readouterr().out)
    assert {"drive", "ci95", "r2", "rms_residual_nm", "strides_used"} <= set(report)
    assert "leg" not in report
    assert set(report["drive"]) == set(DriveParams.model_fields)
    assert report["drive"]["friction_frame"] == "lead_screw"
    assert set(report["ci95"]) == set(FRICTION_FIELDS)
    beta = report["drive"]["friction_current_sensitivity_nm_per_a"]
    assert beta == pytest.approx(truth.drive.friction_current_sensitivity_nm_per_a, rel=0.1)
    assert report["strides_used"] == 20
    assert main(["identify", str(path)]) == 0
    assert "friction_current_sensitivity_nm_per_a" in capsys.readouterr().out


def test_cli_exits_2_naming_a_missing_channel(tmp_path_factory: pytest.TempPathFactory, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    _, path = _case(1, "lead_screw", tmp_path_factory)
    samples = read_trial(path)
    csv = tmp_path / "no_current.csv"
    write_csv(csv, dataclasses.replace(samples, signals={k: v for k, v in samples.signals.items()
                                                         if k != "motor_current_a"}))
    assert main(["identify", str(csv)]) == EXIT_INPUT_ERROR
    assert "motor_current_a" in capsys.readouterr().err
