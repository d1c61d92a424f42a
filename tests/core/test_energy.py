"""Energy identities, closed-form integrals and the per-stride / per-phase accounting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core.energy import cumulative_trapezoid, power_integrals, power_signals
from regenlab_core.gait import PHASES, GaitParams, segment_strides
from regenlab_core.strides import efficiency, stride_records
from regenlab_schema import DeviceProfile, DriveParams
from signals import (
    BATTERY_BASE_A,
    BATTERY_PERIOD_S,
    BATTERY_V,
    BATTERY_WAVE_A,
    CARRIER_A,
    PEAK_RAD,
    RING_A,
    fall_rate_rad_s,
    gait_trial,
    replace_signal,
)

DRIVE = DriveParams()
KNEE = DriveParams(friction_frame="knee")  # Table 5.2 read literally at the knee: the closed forms below
EPS = np.finfo(np.float64).eps


def _random_signals(seed: int, n: int = 4000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.0, math.radians(90.0), n)
    velocity = rng.normal(0.0, 4.0, n)
    current = rng.normal(0.0, 3.0, n)
    return theta, velocity, current


@pytest.mark.parametrize("drive", [KNEE, DRIVE], ids=["knee", "lead_screw"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_power_identities_hold_sample_by_sample(seed: int, drive: DriveParams) -> None:
    theta, velocity, current = _random_signals(seed)
    p = power_signals(theta, velocity, current, drive)
    # friction reaches the knee scaled by r = 1 (knee frame) or n(θ)/5.4 (lead screw), b by r²
    n = drive.transmission_alpha0 + theta * (drive.transmission_alpha1_per_rad + theta * drive.transmission_alpha2_per_rad2)
    r = np.ones_like(theta) if drive.friction_frame == "knee" else n / drive.low_gear_stage_ratio
    friction = -r**2 * drive.viscous_friction_nms_rad * velocity**2 - r * (
        drive.coulomb_friction_nm + drive.friction_current_sensitivity_nm_per_a * np.abs(current)
    ) * np.abs(velocity)
    scale = np.abs(p.motor_w) + np.abs(friction) + 1.0
    np.testing.assert_array_less(np.abs((p.joint_w - p.motor_w) - friction), 8 * EPS * scale)
    resistive = drive.winding_resistance_ohm * current**2
    np.testing.assert_array_less(np.abs((p.electrical_w - p.motor_w) - resistive), 8 * EPS * (np.abs(p.motor_w) + resistive + 1.0))


@pytest.mark.parametrize("seed", [3, 4])
def test_cumulative_integral_matches_power_integrals_on_every_segment(seed: int) -> None:
    theta, velocity, current = _random_signals(seed)
    t = np.cumsum(np.random.default_rng(seed).uniform(0.001, 0.003, theta.size))
    p = power_signals(theta, velocity, current, DRIVE)
    running = cumulative_trapezoid(p.electrical_w, t)
    for first, last in [(0, theta.size - 1), (17, 900), (1000, 1001), (2500, 3999)]:
        whole = power_integrals(
            t[first : last + 1], theta[first : last + 1], velocity[first : last + 1], current[first : last + 1], DRIVE
        )
        assert running[last] - running[first] == pytest.approx(whole.electrical_j, rel=1e-11, abs=1e-11)


def test_a_quarter_wave_is_integrated_to_its_closed_form() -> None:
    # θ̇ = A sin ωt, θ = (A/ω)(1 − cos ωt), i = C cos ωt on [0, π/(2ω)], 500 Hz
    amp, omega, c_amp, duration = 2.0, math.pi, -2.5, 0.5
    t = np.linspace(0.0, duration, 251)
    velocity = amp * np.sin(omega * t)
    theta = amp / omega * (1 - np.cos(omega * t))
    current = c_amp * np.cos(omega * t)
    d = KNEE
    k, a0, a1, a2 = d.torque_constant_nm_per_a, d.transmission_alpha0, d.transmission_alpha1_per_rad, d.transmission_alpha2_per_rad2
    # E_M = k·C ∫ n(θ)(1 − ωθ/A) dθ over θ ∈ [0, A/ω] (substituting dθ = θ̇ dt, cos ωt = 1 − ωθ/A)
    big, s = amp / omega, omega / amp
    e_motor = k * c_amp * (a0 * big + (a1 - s * a0) * big**2 / 2 + (a2 - s * a1) * big**3 / 3 - s * a2 * big**4 / 4)
    e_electrical = e_motor + d.winding_resistance_ohm * c_amp**2 * math.pi / (4 * omega)
    e_joint = (
        e_motor
        - d.viscous_friction_nms_rad * amp**2 * math.pi / (4 * omega)
        - d.coulomb_friction_nm * amp / omega
        - d.friction_current_sensitivity_nm_per_a * abs(c_amp) * amp / (2 * omega)
    )
    whole = power_integrals(t, theta, velocity, current, d)
    assert whole.motor_mech_j == pytest.approx(e_motor, rel=1e-3)
    assert whole.electrical_j == pytest.approx(e_electrical, rel=1e-3)
    assert whole.joint_mech_j == pytest.approx(e_joint, rel=1e-3)
    p = power_signals(theta, velocity, current, d)
    assert cumulative_trapezoid(p.joint_w, t)[-1] == pytest.approx(e_joint, rel=1e-3)


def _noisy_trial(seed: int):
    samples, truth = gait_trial([1.1, 1.0, 1.2, 1.05], with_clutch=True)
    rng = np.random.default_rng(seed)
    current = samples["motor_current_a"] + rng.normal(0.0, 0.5, len(samples))
    velocity = samples["knee_velocity_rad_s"] + rng.normal(0.0, 0.05, len(samples))
    samples = replace_signal(replace_signal(samples, "motor_current_a", current), "knee_velocity_rad_s", velocity)
    return samples, truth


@pytest.mark.parametrize("seed", [5, 6])
def test_phase_energies_sum_to_the_stride_energy(seed: int) -> None:
    samples, _ = _noisy_trial(seed)
    records = stride_records(samples, segment_strides(samples))
    assert len(records) == 4
    for record in records:
        for name in ("duration_s", "joint_mech_j", "motor_mech_j", "electrical_j", "battery_j"):
            total = getattr(record, name)
            parts = sum(getattr(record.phases[phase], name) for phase in PHASES)
            assert parts == pytest.approx(total, rel=1e-12, abs=1e-12)


def test_stride_energies_equal_power_integrals_over_the_stride() -> None:
    samples, _ = _noisy_trial(8)
    seg = segment_strides(samples)
    records = stride_records(samples, seg)
    assert len(records) == len(seg.start_idx) == 4
    for record, first, last in zip(records, seg.start_idx, seg.end_idx, strict=True):
        cut = slice(first, last + 1)
        whole = power_integrals(
            samples.t_s[cut],
            samples["knee_angle_rad"][cut],
            samples["knee_velocity_rad_s"][cut],
            samples["motor_current_a"][cut],
            samples.device.drive,
        )
        assert record.joint_mech_j == pytest.approx(whole.joint_mech_j, rel=1e-10)
        assert record.motor_mech_j == pytest.approx(whole.motor_mech_j, rel=1e-10)
        assert record.electrical_j == pytest.approx(whole.electrical_j, rel=1e-10)


def test_battery_embedded_and_clutch_energies_match_their_closed_forms() -> None:
    device = DeviceProfile(drive=DriveParams(embedded_power_w=1.5))
    samples, truth = gait_trial([1.1, 1.0, 1.2], with_clutch=True, device=device)
    seg = segment_strides(samples)
    records = stride_records(samples, seg)
    t = samples.t_s
    a, b = t[seg.start_idx], t[seg.end_idx]
    w = 2 * math.pi / BATTERY_PERIOD_S
    battery = BATTERY_V * (BATTERY_BASE_A * (b - a) + BATTERY_WAVE_A / w * (np.cos(w * a) - np.cos(w * b)))
    clutch = BATTERY_V * (CARRIER_A * (truth.heel_strike_s[1:] - truth.onset_s) + RING_A * (truth.peak_s - truth.onset_s))
    dt = t[1] - t[0]
    assert len(records) == 3
    for j, record in enumerate(records):
        assert record.battery_j == pytest.approx(battery[j], rel=1e-5)
        assert record.embedded_j == pytest.approx(1.5 * (b[j] - a[j]), rel=1e-12)
        # the clutch currents are steps: each edge is off by at most one sample of V·I
        assert abs(record.clutch_j - clutch[j]) <= 2 * BATTERY_V * (CARRIER_A + RING_A) * dt


def test_missing_clutch_columns_count_as_zero() -> None:
    samples, _ = gait_trial([1.1, 1.0])
    records = stride_records(samples, segment_strides(samples))
    assert len(records) == 2 and all(record.clutch_j == 0.0 for record in records)


def test_efficiencies_are_the_energy_ratios_of_the_stride() -> None:
    samples, _ = gait_trial([1.1, 1.0, 1.2])
    records = stride_records(samples, segment_strides(samples))
    assert len(records) == 3
    for record in records:
        assert record.joint_mech_j < record.motor_mech_j < 0  # friction absorbs part of the joint energy
        assert record.regen_efficiency == pytest.approx(record.electrical_j / record.joint_mech_j, rel=1e-12)
        assert record.reverse_drive_efficiency == pytest.approx(record.motor_mech_j / record.joint_mech_j, rel=1e-12)
        assert record.motor_efficiency == pytest.approx(record.electrical_j / record.motor_mech_j, rel=1e-12)
        # E_E/E_K = (E_M/E_K)·(E_E/E_M)
        assert record.regen_efficiency == pytest.approx(record.reverse_drive_efficiency * record.motor_efficiency, rel=1e-12)


@pytest.mark.parametrize("denominator", [0.0, 5e-4, -5e-4, 2.0])
def test_efficiency_is_undefined_unless_the_denominator_absorbs_energy(denominator: float) -> None:
    assert efficiency(-1.0, denominator, GaitParams().efficiency_min_energy_j) is None


def test_terminal_swing_velocity_is_the_impact_velocity() -> None:
    samples, truth = gait_trial([1.1, 1.0, 1.2])
    seg = segment_strides(samples)
    t = samples.t_s
    records = stride_records(samples, seg)
    assert len(records) == len(truth.peak_s) == 3
    for record, peak, heel, period in zip(records, truth.peak_s, truth.heel_strike_s[1:], [1.1, 1.0, 1.2], strict=True):
        # closed form of the quarter-cosine extension at its last sample before full extension
        w = fall_rate_rad_s(period)
        last = t[np.searchsorted(t, heel - 1e-9) - 1]
        expected = -PEAK_RAD * w * math.sin(w * (last - peak))
        assert record.terminal_swing_velocity_rad_s == pytest.approx(expected, rel=1e-9)
        assert expected < -0.99 * PEAK_RAD * w


def test_terminal_swing_velocity_without_an_impact_is_the_last_swing_sample() -> None:
    samples, _ = gait_trial([1.1, 1.0, 1.2])
    seg = segment_strides(samples)
    velocity = samples["knee_velocity_rad_s"].copy()
    for last in seg.end_idx:
        velocity[last - 100 : last] = -0.01  # the knee has crept to a stop 0.2 s before heel strike
    samples = replace_signal(samples, "knee_velocity_rad_s", velocity)
    records = stride_records(samples, seg)
    assert len(records) == len(seg.end_idx) == 3
    for record, last in zip(records, seg.end_idx, strict=True):
        assert record.terminal_swing_velocity_rad_s == velocity[last - 1]
