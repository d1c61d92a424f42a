"""Swing simulator with the passive PWM drive (`pwm.knee_drive`): the limit of an idealised bridge,
the losses and passive limits of the Table 3.2 drive, the feedforward's accuracy, one RK4 step
against numpy, batching, and the `regenlab simulate --drive` command."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from regenlab_core import drive as drive_model
from regenlab_core.energy import power_signals
from regenlab_core.errors import ParameterError
from regenlab_core.leg import shank_acceleration
from regenlab_core.pwm.averaged import bridge_short_circuit_damping_nms_rad, max_speed_rad_s, operating_points
from regenlab_core.pwm.knee_drive import (
    FEEDFORWARD_MAX_ITERATIONS,
    FEEDFORWARD_REL_TOL,
)
from regenlab_core.reference_gait import reference_stride
from regenlab_core.report import simulation_to_dict
from regenlab_core.simulate import (
    PHASE_AT_EXTENSION_STOP,
    PHASE_SWING_EXTENSION,
    PHASE_SWING_FLEXION,
    SMOOTH_COULOMB_VELOCITY_RAD_S,
    SwingInputs,
    SwingResult,
    simulate_swing,
    simulate_swing_reference,
    smooth_sign,
)
from regenlab_schema import PWM_DRIVE_PRESETS, ControllerParams, DeviceProfile, PwmDriveParams

DEVICE = DeviceProfile()
SPEEDS = (0.8, 1.0, 1.2)
CONFIGURATIONS = ("baseline", "optimized_swing")
NOMINAL = PWM_DRIVE_PRESETS["table3.2"]
# The Table 3.2 motor behind a lossless bridge (R_ON = R_D = R_E = 0, v_D = 0) switched at
# 10 MHz, the schema's highest frequency.  What separates the averaged model from an ideal
# damper is then only the current ripple and discontinuous conduction, both of order
# T_PWM/λ_P = T_PWM·R_W/L ≈ 1.1e-3 at the motor's own L (lowering L would raise the ripple,
# Δi ≈ v_E·T_PWM/L, not lower it), and z(1, ω) = k²/R_W is the ideal limit itself.
IDEALISED = PwmDriveParams(
    name="idealised",
    switch_on_resistance_ohm=0.0,
    diode_resistance_ohm=0.0,
    supply_resistance_ohm=0.0,
    diode_forward_voltage_v=0.0,
    pwm_frequency_hz=10e6,
)


#: a baseline ramp to 1.6 N·m·s/rad, above what the bridge can give (the default's 1.1 stays below)
SATURATING_RAMP = ControllerParams(baseline_extension_terminal_damping_nms_rad=1.6)


@lru_cache(maxsize=None)
def _run(speed: float, configuration: str, drive: PwmDriveParams | None, rate_hz: float = 1000.0,
         params: ControllerParams | None = None) -> SwingResult:
    return simulate_swing_reference(speed, configuration, DEVICE, ControllerParams() if params is None else params,
                                    sample_rate_hz=rate_hz, drive_model=drive)


def _moving(r: SwingResult) -> np.ndarray:
    """Samples where the motor turns: z = τ/ω (3.15) is defined only there."""
    return (r.knee_velocity_rad_s[0] != 0.0) & (r.phase[0] != PHASE_AT_EXTENSION_STOP)


def _zoh_bound_rad(ideal: SwingResult) -> float:
    """Worst-case knee-angle deviation caused by holding the duty cycle over a step plus the
    feedforward tolerance.  Holding leaves the motor torque τ_M up to |Δτ_M| of its change over
    each step h behind, so the shank velocity drifts by at most TV(τ_M)·h/(2I) over the swing
    (TV: total variation) and the angle by that times the duration T; a damping within e_% of
    the command errs by e_%·max|τ_M|, i.e. e_%·max|τ_M|·T²/(2I) in angle."""
    torque = drive_model.motor_torque_at_knee(ideal.knee_angle_rad, ideal.motor_current_a, DEVICE.drive)[0]
    h = ideal.t_s[0, 1] - ideal.t_s[0, 0]
    duration = ideal.t_s[0, -1] - ideal.t_s[0, 0]
    inertia = DEVICE.leg.inertia_about_knee_kg_m2
    zoh = np.abs(np.diff(torque)).sum() * h * duration / (2 * inertia)
    return float(zoh + FEEDFORWARD_REL_TOL * np.abs(torque).max() * duration**2 / (2 * inertia))


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_idealised_drive_approaches_the_ideal_damper(speed: float, configuration: str) -> None:
    ideal, pwm = _run(speed, configuration, None), _run(speed, configuration, IDEALISED)
    bound = _zoh_bound_rad(ideal)
    deviation = np.abs(pwm.knee_angle_rad - ideal.knee_angle_rad).max()
    assert deviation <= bound
    # peak flexion is the maximum of θ_K to within θ̈·h² ≈ 1e-5 rad, and |max f − max g| ≤ ‖f − g‖∞
    assert abs(pwm.peak_flexion_rad[0] - ideal.peak_flexion_rad[0]) <= bound
    # The hold is (at least) a first-order effect: twice the sample rate about halves the
    # deviation (more where an event sampled on the grid moves by a sample as well).
    fine_ideal, fine_pwm = _run(speed, configuration, None, 2000.0), _run(speed, configuration, IDEALISED, 2000.0)
    fine = np.abs(fine_pwm.knee_angle_rad - fine_ideal.knee_angle_rad).max()
    assert deviation / fine > 1.7
    # E_E (5.3) = (R/k²·z² − z)·ω² (3.3): a relative damping error ε changes it by
    # ε·|1 − 2z/b_E|/(1 − z/b_E), which grows near the short circuit where baseline extension
    # runs; 0.1 % feedforward tolerance and the O(h) hold stay within 1 % of E_E.
    assert pwm.swing.electrical_j[0] == pytest.approx(ideal.swing.electrical_j[0], rel=1e-2)
    # With R_ON = 0 the ideal limit (k·n)²/R is z(1, ω)·n²: every saturated command is reachable.
    assert pwm.pwm.n_unachievable[0] == 0
    # Only the ripple is lost: variance of i ≤ (Δi)²/4 with Δi ≤ 2·v_E·T_PWM/L (slopes ≤ 2v_E/L below ω_MAX).
    ripple_w = IDEALISED.winding_resistance_ohm * (IDEALISED.supply_voltage_v * IDEALISED.pwm_period_s / IDEALISED.inductance_h) ** 2
    losses = pwm.pwm.swing.losses_j[0]
    assert -1e-12 <= losses <= ripple_w * (pwm.t_s[0, -1] - pwm.t_s[0, 0])


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_supply_receives_less_than_5_3_in_every_phase(speed: float, configuration: str) -> None:
    """Energy balance of the averaged circuit (exact in (3.8)): k·|i_AVG|·|ω| = R_W·mean(i²) +
    bridge and supply losses + P (3.24) ≥ R_W·i_AVG² + P, so P ≤ −P_E of (5.3) at every sample."""
    r = _run(speed, configuration, NOMINAL)
    drive = DEVICE.drive
    p_e = power_signals(r.knee_angle_rad, r.knee_velocity_rad_s, r.motor_current_a, drive).electrical_w
    assert np.all(r.pwm.supply_power_w >= 0.0)
    assert np.all(r.pwm.supply_power_w + p_e <= 1e-12)
    for phase_name in ("swing_flexion", "swing_extension"):
        supply = getattr(r.pwm, phase_name)
        electrical = getattr(r, phase_name).electrical_j[0]
        assert supply.losses_j[0] == pytest.approx(supply.supply_j[0] - electrical, rel=1e-12, abs=1e-15)
        assert supply.losses_j[0] >= 0.0
        assert electrical < supply.supply_j[0] < 0.0  # regenerates, but less than (5.3) says
    assert r.pwm.swing.supply_j[0] == pytest.approx(r.pwm.swing_flexion.supply_j[0] + r.pwm.swing_extension.supply_j[0], rel=1e-12)
    assert r.pwm.swing.losses_j[0] > 0.0


def test_supply_energy_is_the_trapezoid_of_3_24_per_phase() -> None:
    r = _run(1.0, "optimized_swing", NOMINAL)
    t, power, i = r.t_s[0], r.pwm.supply_power_w[0], r.peak_index[0]
    assert r.pwm.swing_flexion.supply_j[0] == pytest.approx(-np.trapezoid(power[: i + 1], t[: i + 1]), rel=1e-12)
    assert r.pwm.swing_extension.supply_j[0] == pytest.approx(-np.trapezoid(power[i:], t[i:]), rel=1e-12)


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_realised_damping_meets_the_command_where_achievable(speed: float, configuration: str) -> None:
    r = _run(speed, configuration, NOMINAL)
    record = r.pwm
    command, realised = record.commanded_motor_damping_nms_rad[0], record.motor_damping_nms_rad[0]
    n = drive_model.transmission_ratio(r.knee_angle_rad[0], DEVICE.drive)
    # z_DES = b/n² of the law's command saturated to 0 ≤ b ≤ (k·n)²/R, as for the ideal damper
    limit = drive_model.short_circuit_damping_knee(r.knee_angle_rad[0], DEVICE.drive)
    np.testing.assert_allclose(command * n**2, np.clip(r.commanded_damping_nms_rad[0], 0.0, limit), rtol=1e-12)
    moving = _moving(r)
    capped = record.feedforward_iterations[0] == FEEDFORWARD_MAX_ITERATIONS
    converged = record.achievable[0] & moving & ~capped
    assert np.all(np.abs(realised - command)[converged] <= FEEDFORWARD_REL_TOL * command[converged])
    # The warm start converges within M even right after a step of the command (peak flexion,
    # extension onset): after open leads (u = 0) the search restarts from u0 = 0.5.  Only a ramp's
    # first sample, when it commands almost nothing (under 1e-3 of the largest command), may take
    # longer from there: it is then met within 1 %.
    missed = record.achievable[0] & moving & capped & (np.abs(realised - command) > FEEDFORWARD_REL_TOL * command)
    onset = np.flatnonzero(missed)
    assert np.all(record.duty[0, onset - 1] == 0.0) and np.all(command[onset] < 1e-3 * command.max())
    assert np.all(np.abs(realised - command)[onset] <= 1e-2 * command[onset])
    # Realisation: i = −sgn(θ̇_K)·|i_AVG|, knee damping n²·|z|, motor term n·k·i = −n²·z·θ̇_K of (5.1).
    v = r.knee_velocity_rad_s[0]
    np.testing.assert_array_equal(r.motor_current_a[0], -np.sign(v) * record.avg_current_a[0])
    np.testing.assert_allclose(r.knee_damping_nms_rad[0], n**2 * realised, rtol=1e-12)
    motor = drive_model.motor_torque_at_knee(r.knee_angle_rad[0], r.motor_current_a[0], DEVICE.drive)
    np.testing.assert_allclose(motor[moving], -(n**2 * realised * v)[moving], rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("speed", SPEEDS)
def test_commands_beyond_the_short_circuit_are_clipped_at_z_of_full_duty(speed: float) -> None:
    """A baseline extension ramp to 1.6 N·m·s/rad commands more than (k·n)²/R; behind the bridge the
    most damping is z(1, ω) = k²/(R_W + 2R_ON), below k²/R_W: those samples get u = 1 and z(1, ω)."""
    r = _run(speed, "baseline", NOMINAL, params=SATURATING_RAMP)
    record = r.pwm
    z_full = NOMINAL.torque_constant_nm_per_a**2 / (NOMINAL.winding_resistance_ohm + 2 * NOMINAL.switch_on_resistance_ohm)
    assert z_full == pytest.approx(bridge_short_circuit_damping_nms_rad(NOMINAL), rel=1e-15)
    assert z_full < NOMINAL.torque_constant_nm_per_a**2 / NOMINAL.winding_resistance_ohm
    command = record.commanded_motor_damping_nms_rad[0]
    beyond = command > z_full * (1 + FEEDFORWARD_REL_TOL)
    # Below ω_MAX = (v_E + 2v_D)/k (3.16), z(0, ω) = 0: the upper limit is the only one.
    motor_speed = r.knee_velocity_rad_s * drive_model.transmission_ratio(r.knee_angle_rad, DEVICE.drive)
    assert np.abs(motor_speed).max() < max_speed_rad_s(NOMINAL)
    np.testing.assert_array_equal(~record.achievable[0], beyond)
    assert record.n_unachievable[0] == beyond.sum() > 0
    # whatever the ideal damper had to saturate at (k·n)²/R is beyond the bridge too
    assert np.all(beyond[r.saturated[0] & (r.commanded_damping_nms_rad[0] > 0)])
    assert np.all(record.duty[0, beyond] == 1.0)
    np.testing.assert_allclose(record.motor_damping_nms_rad[0, beyond], z_full, rtol=1e-12)
    # commands the ideal damper realises but the bridge cannot: between k²/(R_W + 2R_ON) and k²/R_W
    assert (beyond & ~r.saturated[0]).any()


def test_rk4_steps_hold_the_sampled_duty_cycle() -> None:
    """One kernel step from samples j to j + 1, redone in numpy: RK4 on (5.4) with τ_K of (5.1)
    whose current is the averaged model's (`operating_points`) at the sample's held u."""
    r = _run(1.0, "optimized_swing", NOMINAL)
    swing = SwingInputs.from_reference(reference_stride(1.0))
    drive = DEVICE.drive
    assert drive.friction_frame == "lead_screw"
    t = r.t_s[0]
    h = t[1] - t[0]
    signals = np.array([getattr(swing, f) for f in ("thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")])

    def accel(inputs: np.ndarray, shank: float, shank_vel: float, u: float) -> float:
        thigh, thigh_vel, ax, ay = inputs  # inputs interpolated linearly at the half step, as the kernel does
        knee, knee_vel = thigh - shank, thigh_vel - shank_vel
        n = drive_model.transmission_ratio(knee, drive)
        magnitude = operating_points(u, n * knee_vel, NOMINAL).avg_current_a
        current = -np.sign(knee_vel) * magnitude
        r = n / drive.low_gear_stage_ratio  # Table 5.2's friction on the lead screw, reflected to the knee
        tau = n * drive.torque_constant_nm_per_a * current - r**2 * drive.viscous_friction_nms_rad * knee_vel - r * (
            drive.coulomb_friction_nm + drive.friction_current_sensitivity_nm_per_a * abs(current)
        ) * smooth_sign(knee_vel, SMOOTH_COULOMB_VELOCITY_RAD_S)
        return float(shank_acceleration(shank, tau, ax, ay, DEVICE.leg))

    samples = [j for j in (r.peak_index[0] // 2, (r.peak_index[0] + len(t)) // 2) if r.phase[0, j] == r.phase[0, j + 1]]
    assert r.phase[0, samples[0]] == PHASE_SWING_FLEXION and r.phase[0, samples[-1]] == PHASE_SWING_EXTENSION
    for j in samples:
        th, om, u = r.shank_angle_rad[0, j], r.shank_velocity_rad_s[0, j], r.pwm.duty[0, j]
        start, middle, end = signals[:, j], 0.5 * (signals[:, j] + signals[:, j + 1]), signals[:, j + 1]
        k1v, k1a = om, accel(start, th, om, u)
        k2v, k2a = om + h / 2 * k1a, accel(middle, th + h / 2 * k1v, om + h / 2 * k1a, u)
        k3v, k3a = om + h / 2 * k2a, accel(middle, th + h / 2 * k2v, om + h / 2 * k2a, u)
        k4v, k4a = om + h * k3a, accel(end, th + h * k3v, om + h * k3a, u)
        assert r.shank_angle_rad[0, j + 1] == pytest.approx(th + h / 6 * (k1v + 2 * (k2v + k3v) + k4v), rel=1e-12)
        assert r.shank_velocity_rad_s[0, j + 1] == pytest.approx(om + h / 6 * (k1a + 2 * (k2a + k3a) + k4a), rel=1e-12)


def test_batch_equals_sets_run_one_at_a_time_bit_for_bit() -> None:
    speeds = (0.75, 0.9, 1.05, 1.25, 1.4)
    batch_in = SwingInputs.stack([SwingInputs.from_reference(reference_stride(w)) for w in speeds], n_steps=430)
    gains = zip((0.8, 1.0, 1.2, 0.9, 1.1), (1.2, 0.7, 1.0, 0.5, 0.9))
    params = [ControllerParams(flexion_gamma1_nms_rad_per_m_s=g, extension_delta_m_nms_rad_per_m_s=d) for g, d in gains]
    fields = ("t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")
    scalars = ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")
    for configuration in CONFIGURATIONS:
        batch = simulate_swing(batch_in, configuration, DEVICE, params, drive_model=NOMINAL)
        again = simulate_swing(batch_in, configuration, DEVICE, params, drive_model=NOMINAL)
        np.testing.assert_array_equal(again.knee_angle_rad, batch.knee_angle_rad)  # deterministic
        np.testing.assert_array_equal(again.pwm.duty, batch.pwm.duty)
        for j, p in enumerate(params):
            single_in = SwingInputs(
                *(np.asarray(getattr(batch_in, f))[j] for f in fields), *(float(np.asarray(getattr(batch_in, f))[j]) for f in scalars)
            )
            one = simulate_swing(single_in, configuration, DEVICE, p, drive_model=NOMINAL)
            np.testing.assert_array_equal(batch.knee_angle_rad[j], one.knee_angle_rad[0])
            np.testing.assert_array_equal(batch.motor_current_a[j], one.motor_current_a[0])
            np.testing.assert_array_equal(batch.pwm.duty[j], one.pwm.duty[0])
            np.testing.assert_array_equal(batch.pwm.supply_power_w[j], one.pwm.supply_power_w[0])
            assert batch.pwm.n_unachievable[j] == one.pwm.n_unachievable[0]
            assert batch.pwm.swing.supply_j[j] == one.pwm.swing.supply_j[0]
            assert batch.swing.electrical_j[j] == one.swing.electrical_j[0]


def test_ideal_damper_is_the_default() -> None:
    r = _run(1.0, "optimized_swing", None)
    assert r.drive_model is None and r.pwm is None
    expected = drive_model.current_for_knee_damping(r.knee_angle_rad, r.knee_velocity_rad_s, r.knee_damping_nms_rad, DEVICE.drive)
    np.testing.assert_allclose(r.motor_current_a, expected, rtol=1e-12, atol=1e-15)
    assert _run(1.0, "optimized_swing", NOMINAL).drive_model is NOMINAL


def test_a_pwm_set_with_another_motor_is_refused_not_swapped_in() -> None:
    table_4_1 = PWM_DRIVE_PRESETS["table4.1"]  # the damping-emulation rig's motor, not the knee's
    with pytest.raises(ParameterError) as refused:
        _run(1.0, "optimized_swing", table_4_1)
    assert refused.value.parameter == "drive_model"
    assert "k = 0.014" in str(refused.value) and "k = 0.0105" in str(refused.value)
    # Table 3.2 is the ECT's motor of Table 5.2: the same MotorParams
    assert NOMINAL.motor == DEVICE.drive.motor
    same_motor = table_4_1.model_copy(update=DEVICE.drive.motor.model_dump())
    assert _run(1.0, "optimized_swing", same_motor).pwm is not None


def _regenlab(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "regenlab_core.cli", *args], capture_output=True, text=True, timeout=300, check=False
    )


def test_cli_simulate_with_the_table_3_2_drive_matches_the_api() -> None:
    done = _regenlab("simulate", "--speeds", "0.8,1.2", "--drive", "table3.2", "--json")
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)["simulations"]
    expected = [
        simulation_to_dict(speed, configuration, _run(speed, configuration, NOMINAL))
        for speed in (0.8, 1.2)
        for configuration in CONFIGURATIONS
    ]
    assert rows == expected
    for row in rows:
        assert row["drive"] == "table3.2"
        assert row["electrical_j"] < row["supply_j"] < 0 <= row["losses_j"]
    table = _regenlab("simulate", "--speeds", "1.0", "--drive", "table3.2")
    assert table.returncode == 0, table.stderr
    assert "E_sup [J]" in table.stdout and "loss [J]" in table.stdout and "table3.2" in table.stdout


def test_cli_bad_drive_file_names_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "drive.json"
    bad.write_text(json.dumps({"inductance_h": -1.0}))
    done = _regenlab("simulate", "--drive", str(bad))
    assert done.returncode == 2
    assert done.stdout == ""
    assert "inductance_h" in done.stderr and str(bad) in done.stderr


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_nominal_drive_keeps_the_ideal_peak_flexion(speed: float, configuration: str) -> None:
    """Every flexion command is within the passive range, so up to peak flexion the drive differs
    from the ideal damper only by the hold and the feedforward tolerance (the ZOH bound)."""
    ideal, pwm = _run(speed, configuration, None), _run(speed, configuration, NOMINAL)
    assert pwm.reached_peak[0]
    assert pwm.pwm.achievable[0, : pwm.peak_index[0] + 1].all()
    assert 55.0 <= math.degrees(pwm.peak_flexion_rad[0]) <= 70.0
    assert abs(pwm.peak_flexion_rad[0] - ideal.peak_flexion_rad[0]) <= _zoh_bound_rad(ideal)
