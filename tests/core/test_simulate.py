"""Stride simulator: identities, ODE residual, acceptance figures, batching and a solve_ivp cross-check."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from regenlab_core import control
from regenlab_core import drive as drive_model
from regenlab_core.energy import power_integrals
from regenlab_core.errors import ParameterError
from regenlab_core.leg import shank_acceleration
from regenlab_core.reference_gait import reference_stride
from regenlab_core.simulate import (
    PHASE_AT_EXTENSION_STOP,
    PHASE_SWING_EXTENSION,
    SwingInputs,
    SwingResult,
    knee_torque_damped,
    simulate_swing,
    simulate_swing_reference,
)
from regenlab_schema import ControllerParams, DeviceProfile

DEVICE = DeviceProfile()
SPEEDS = (0.8, 1.0, 1.2)


#: a baseline ramp to above the short-circuit limit (k·n)²/R ≈ 1.3 N·m·s/rad (the default's 1.1 stays below)
SATURATING_RAMP = ControllerParams(baseline_extension_terminal_damping_nms_rad=1.6)


@lru_cache(maxsize=None)
def _run(speed: float, configuration: str, params: ControllerParams | None = None) -> SwingResult:
    return simulate_swing_reference(speed, configuration, DEVICE, ControllerParams() if params is None else params)


def test_knee_angle_is_thigh_minus_shank() -> None:
    r = _run(1.0, "optimized_swing")
    np.testing.assert_array_equal(r.knee_angle_rad, r.thigh_angle_rad - r.shank_angle_rad)


@pytest.mark.parametrize("configuration", ["baseline", "optimized_swing"])
def test_finite_difference_shank_acceleration_satisfies_5_4(configuration: str) -> None:
    r = _run(1.0, configuration)
    ref = reference_stride(1.0)
    swing = SwingInputs.from_reference(ref)
    dt = r.t_s[0, 1] - r.t_s[0, 0]
    fd = (r.shank_velocity_rad_s[0, 2:] - r.shank_velocity_rad_s[0, :-2]) / (2 * dt)
    tau = drive_model.joint_torque(r.knee_angle_rad, r.knee_velocity_rad_s, r.motor_current_a, DEVICE.drive)[0]
    model = shank_acceleration(r.shank_angle_rad[0], tau, swing.knee_accel_x_m_s2, swing.knee_accel_y_m_s2, DEVICE.leg)[1:-1]
    phase = r.phase[0]
    # away from controller events (their neighbours see a switched law) and from zero velocity (sgn)
    smooth = (phase[:-2] == phase[1:-1]) & (phase[2:] == phase[1:-1]) & (phase[1:-1] != PHASE_AT_EXTENSION_STOP)
    smooth &= np.abs(r.knee_velocity_rad_s[0, 1:-1]) > 0.05
    if configuration == "baseline":
        onset = np.flatnonzero(np.diff(r.commanded_damping_nms_rad[0] > 0))
        for j in onset:
            smooth[max(j - 2, 0) : j + 2] = False
    assert smooth.sum() > 0.8 * smooth.size
    scale = np.max(np.abs(model[smooth]))
    assert np.max(np.abs(fd[smooth] - model[smooth])) < 2e-3 * scale


@pytest.mark.parametrize("speed", SPEEDS)
def test_optimized_swing_regenerates_more_than_baseline_with_biomimetic_peak(speed: float) -> None:
    base, opt = _run(speed, "baseline"), _run(speed, "optimized_swing")
    assert opt.swing.electrical_j[0] < base.swing.electrical_j[0] < 0.0
    for r in (base, opt):
        assert r.reached_peak[0]
        assert 55.0 <= math.degrees(r.peak_flexion_rad[0]) <= 70.0
        assert r.swing.joint_mech_j[0] < 0.0


@pytest.mark.parametrize("speed", SPEEDS)
def test_regeneration_efficiency_bounds(speed: float) -> None:
    base, opt = _run(speed, "baseline"), _run(speed, "optimized_swing")
    assert 0.05 < base.regeneration_efficiency[0] < 0.35
    # E_E/E_K <= E_M/E_K (the motor cannot regenerate more than reaches it) and well above 5 %
    for r in (base, opt):
        reverse_drive = r.swing.motor_mech_j[0] / r.swing.joint_mech_j[0]
        assert 0.05 < r.regeneration_efficiency[0] < reverse_drive < 1.0


@pytest.mark.parametrize("configuration", ["baseline", "optimized_swing"])
def test_damping_never_exceeds_the_short_circuit_limit(configuration: str) -> None:
    for params in (None, SATURATING_RAMP):
        r = _run(1.2, configuration, params)
        limit = drive_model.short_circuit_damping_knee(r.knee_angle_rad, DEVICE.drive)
        assert np.all(r.knee_damping_nms_rad <= limit) and np.all(r.knee_damping_nms_rad >= 0.0)
        over = (r.commanded_damping_nms_rad > limit) | (r.commanded_damping_nms_rad < 0)
        np.testing.assert_array_equal(r.saturated, over)
        assert r.n_saturated[0] == over.sum()
        if configuration == "baseline" and params is SATURATING_RAMP:
            assert r.n_saturated[0] > 0


def test_phase_energies_sum_to_the_whole_swing_integral() -> None:
    r = _run(1.0, "optimized_swing")
    whole = power_integrals(r.t_s, r.knee_angle_rad, r.knee_velocity_rad_s, r.motor_current_a, DEVICE.drive)
    for field in ("joint_mech_j", "motor_mech_j", "electrical_j"):
        assert getattr(r.swing, field)[0] == pytest.approx(getattr(whole, field)[0], rel=1e-12, abs=1e-15)
    i = r.peak_index[0]
    flexion = power_integrals(r.t_s[0, : i + 1], r.knee_angle_rad[0, : i + 1], r.knee_velocity_rad_s[0, : i + 1], r.motor_current_a[0, : i + 1], DEVICE.drive)
    assert r.swing_flexion.electrical_j[0] == pytest.approx(flexion.electrical_j, rel=1e-12)


def test_extension_stop_clamps_the_knee_and_records_impact_velocity() -> None:
    r = _run(1.0, "baseline")
    assert r.reached_stop[0]
    stopped = r.phase[0] == PHASE_AT_EXTENSION_STOP
    assert stopped.any() and np.all(np.diff(stopped.astype(int)) >= 0)
    np.testing.assert_allclose(r.knee_angle_rad[0, stopped], 0.0, atol=1e-15)
    np.testing.assert_allclose(r.knee_velocity_rad_s[0, stopped], 0.0, atol=1e-15)
    assert np.all(r.motor_current_a[0, stopped] == 0.0)
    assert r.terminal_knee_velocity_rad_s[0] < 0.0
    assert np.all(r.knee_angle_rad >= -1e-15)


def test_batch_equals_sets_run_one_at_a_time() -> None:
    swings = [SwingInputs.from_reference(reference_stride(w)) for w in (0.8, 0.95, 1.1, 1.3)]
    batch_in = SwingInputs.stack(swings, n_steps=450)
    params = [
        ControllerParams(flexion_gamma1_nms_rad_per_m_s=g, extension_delta_m_nms_rad_per_m_s=d)
        for g, d in ((0.9, 1.0), (1.1, 0.6), (0.7, 1.3), (0.9, 0.8))
    ]
    for configuration in ("baseline", "optimized_swing"):
        batch = simulate_swing(batch_in, configuration, DEVICE, params)
        for j, p in enumerate(params):
            single_in = SwingInputs(
                *(np.asarray(getattr(batch_in, f))[j] for f in ("t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")),
                *(float(np.asarray(getattr(batch_in, f))[j]) for f in ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")),
            )
            one = simulate_swing(single_in, configuration, DEVICE, p)
            np.testing.assert_allclose(batch.knee_angle_rad[j], one.knee_angle_rad[0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(batch.motor_current_a[j], one.motor_current_a[0], rtol=0, atol=1e-12)
            assert batch.peak_index[j] == one.peak_index[0]
            assert batch.swing.electrical_j[j] == pytest.approx(one.swing.electrical_j[0], abs=1e-12)


def _ivp_reference(speed: float) -> tuple[np.ndarray, np.ndarray]:
    """optimized_swing knee angle by solve_ivp (two phases split at the peak-flexion event)."""
    swing = SwingInputs.from_reference(reference_stride(speed))
    drive, leg, p = DEVICE.drive, DEVICE.leg, ControllerParams()
    t = swing.t_s
    w = float(swing.walking_speed_m_s)
    b_mot = control.optimized_swing_flexion_damping_motor(swing.initial_knee_angle_rad, w, p, drive)

    def rhs(time: float, y: np.ndarray, law) -> list[float]:
        thigh = np.interp(time, t, swing.thigh_angle_rad)
        knee, knee_vel = thigh - y[0], np.interp(time, t, swing.thigh_velocity_rad_s) - y[1]
        b = control.saturate_knee_damping(law(knee), knee, drive).knee_damping_nms_rad
        tau = knee_torque_damped(knee_vel, b, knee, drive)
        acc = shank_acceleration(y[0], tau, np.interp(time, t, swing.knee_accel_x_m_s2), np.interp(time, t, swing.knee_accel_y_m_s2), leg)
        return [y[1], float(acc)]

    def peak(time: float, y: np.ndarray, law) -> float:
        return float(np.interp(time, t, swing.thigh_velocity_rad_s) - y[1])

    def stop(time: float, y: np.ndarray, law) -> float:
        return float(np.interp(time, t, swing.thigh_angle_rad) - y[0])

    peak.terminal, peak.direction = True, -1  # type: ignore[attr-defined]
    stop.terminal, stop.direction = True, -1  # type: ignore[attr-defined]
    y0 = [swing.thigh_angle_rad[0] - swing.initial_knee_angle_rad, swing.thigh_velocity_rad_s[0] - swing.initial_knee_velocity_rad_s]
    flex_law = lambda knee: control.knee_from_motor_damping(b_mot, knee, drive)  # noqa: E731
    first = solve_ivp(rhs, (t[0], t[-1]), y0, args=(flex_law,), events=peak, rtol=1e-10, atol=1e-12, dense_output=True, max_step=1e-3)
    t_pk = first.t[-1]
    knee_pk = float(np.interp(t_pk, t, swing.thigh_angle_rad) - first.y[0, -1])
    ext_law = lambda knee: control.optimized_swing_extension_damping_knee(knee, knee_pk, w, p)  # noqa: E731
    second = solve_ivp(rhs, (t_pk, t[-1]), first.y[:, -1], args=(ext_law,), events=stop, rtol=1e-10, atol=1e-12, dense_output=True, max_step=1e-3)
    grid = t[t <= second.t[-1]]
    shank = np.where(grid <= t_pk, first.sol(np.minimum(grid, t_pk))[0], second.sol(np.maximum(grid, t_pk))[0])
    return grid, np.interp(grid, t, swing.thigh_angle_rad) - shank


def test_rk4_matches_solve_ivp_on_one_stride() -> None:
    grid, knee_ivp = _ivp_reference(1.0)
    r = _run(1.0, "optimized_swing")
    n = grid.size
    # compare up to the extension stop; peak-event timing on the 1 ms grid costs < 1 ms of phase
    assert np.max(np.abs(r.knee_angle_rad[0, : n - 1] - knee_ivp[: n - 1])) < math.radians(0.01)


@pytest.mark.parametrize("speed", (0.8, 1.2))
def test_rk4_matches_solve_ivp_at_other_speeds(speed: float) -> None:
    grid, knee_ivp = _ivp_reference(speed)
    r = _run(speed, "optimized_swing")
    n = grid.size
    assert np.max(np.abs(r.knee_angle_rad[0, : n - 1] - knee_ivp[: n - 1])) < math.radians(1e-3)


def _mixed_batch() -> tuple[SwingInputs, list[ControllerParams]]:
    swings = [SwingInputs.from_reference(reference_stride(w)) for w in (0.75, 0.9, 1.05, 1.2, 1.35)]
    params = [
        ControllerParams(flexion_gamma1_nms_rad_per_m_s=g, extension_delta_m_nms_rad_per_m_s=d)
        for g, d in ((0.9, 1.0), (1.1, 0.6), (0.7, 1.3), (0.9, 0.8), (1.0, 1.1))
    ]
    return SwingInputs.stack(swings, n_steps=450), params


@pytest.mark.parametrize("configuration", ["baseline", "optimized_swing"])
def test_recorded_damping_and_current_are_the_numpy_laws(configuration: str) -> None:
    """The compiled laws, saturation and current against control.py / drive.py at every sample."""
    batch_in, params = _mixed_batch()
    r = simulate_swing(batch_in, configuration, DEVICE, params)
    drive = DEVICE.drive
    limited = control.saturate_knee_damping(r.commanded_damping_nms_rad, r.knee_angle_rad, drive)
    np.testing.assert_array_equal(r.knee_damping_nms_rad, limited.knee_damping_nms_rad)
    np.testing.assert_array_equal(r.saturated, limited.saturated)
    current = drive_model.current_for_knee_damping(r.knee_angle_rad, r.knee_velocity_rad_s, r.knee_damping_nms_rad, drive)
    np.testing.assert_allclose(r.motor_current_a, current, rtol=1e-15, atol=0)  # −b·θ̇_K·(1/(n·k)) in the kernel
    for j, p in enumerate(params):
        w = float(np.asarray(batch_in.walking_speed_m_s)[j])
        knee, t, i = r.knee_angle_rad[j], r.t_s[j], r.peak_index[j]
        if configuration == "baseline":
            flexion = np.full(i, control.baseline_flexion_damping_knee(w, p))
            onset = np.flatnonzero(knee[i:] <= p.baseline_extension_onset_knee_angle_rad)[0] + i
            extension = control.baseline_swing_extension_damping_knee(t[i:] - t[onset], p)
        else:
            b_mot = control.optimized_swing_flexion_damping_motor(float(np.asarray(batch_in.initial_knee_angle_rad)[j]), w, p, drive)
            flexion = control.knee_from_motor_damping(b_mot, knee[:i], drive)
            extension = control.optimized_swing_extension_damping_knee(knee[i:], r.peak_flexion_rad[j], w, p)
        np.testing.assert_array_equal(r.commanded_damping_nms_rad[j, :i], flexion)
        np.testing.assert_allclose(r.commanded_damping_nms_rad[j, i:], extension, rtol=1e-12, atol=1e-12)


def test_batch_is_bit_for_bit_its_sets_and_repeatable() -> None:
    batch_in, params = _mixed_batch()
    first = simulate_swing(batch_in, "optimized_swing", DEVICE, params)
    again = simulate_swing(batch_in, "optimized_swing", DEVICE, params)
    rows = lambda x, j: (np.asarray(getattr(x, f))[j] for f in ("t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2"))  # noqa: E731
    scalars = lambda x, j: (float(np.asarray(getattr(x, f))[j]) for f in ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s"))  # noqa: E731
    for field in ("knee_angle_rad", "motor_current_a", "phase", "commanded_damping_nms_rad"):
        np.testing.assert_array_equal(getattr(first, field), getattr(again, field))
    for j, p in enumerate(params):
        one = simulate_swing(SwingInputs(*rows(batch_in, j), *scalars(batch_in, j)), "optimized_swing", DEVICE, p)
        for field in ("knee_angle_rad", "shank_velocity_rad_s", "motor_current_a", "phase", "knee_damping_nms_rad"):
            np.testing.assert_array_equal(getattr(first, field)[j], getattr(one, field)[0])
        for field in ("joint_mech_j", "motor_mech_j", "electrical_j"):
            assert np.asarray(getattr(first.swing, field))[j] == np.asarray(getattr(one.swing, field))[0]
    # one swing shared by every parameter set (broadcast signals)
    shared = SwingInputs(*rows(batch_in, 2), *scalars(batch_in, 2))
    fan = simulate_swing(shared, "optimized_swing", DEVICE, params)
    for j, p in enumerate(params):
        one = simulate_swing(shared, "optimized_swing", DEVICE, p)
        np.testing.assert_array_equal(fan.knee_angle_rad[j], one.knee_angle_rad[0])
        np.testing.assert_array_equal(fan.motor_current_a[j], one.motor_current_a[0])


def test_exact_coulomb_sign_stays_close_to_the_smoothed_one() -> None:
    swing = SwingInputs.from_reference(reference_stride(1.0))
    for configuration in ("baseline", "optimized_swing"):
        smooth = simulate_swing(swing, configuration, DEVICE)
        exact = simulate_swing(swing, configuration, DEVICE, coulomb_velocity_scale_rad_s=0.0)
        assert exact.peak_index[0] == smooth.peak_index[0]
        # 2e-3°: the lead screw's Coulomb friction reaches the knee about eleven times Table 5.2's
        assert np.max(np.abs(exact.knee_angle_rad - smooth.knee_angle_rad)) < math.radians(2e-3)
        assert exact.swing.electrical_j[0] == pytest.approx(smooth.swing.electrical_j[0], rel=1e-4)


def test_stage_angle_offsets_by_angle_addition_are_exact_to_rounding() -> None:
    from regenlab_core.simulate.kernel import rotate as _rotate

    for theta in np.linspace(-1.5, 1.5, 31):
        s, c = math.sin(theta), math.cos(theta)
        for d in np.concatenate([np.linspace(-0.08, 0.08, 161), [1e-9, -3e-5]]):
            sd, cd = _rotate(s, c, float(d))
            assert abs(sd - math.sin(theta + d)) < 5e-16 and abs(cd - math.cos(theta + d)) < 5e-16


def test_invalid_inputs_are_reported() -> None:
    swing = SwingInputs.from_reference(reference_stride(1.0))
    with pytest.raises(ParameterError):
        simulate_swing(swing, "bogus", DEVICE)
    bad_t = swing.t_s.copy()
    bad_t[5] += 3e-4
    with pytest.raises(ParameterError):
        simulate_swing(SwingInputs(bad_t, *(getattr(swing, f) for f in ("thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")), 0.8, 3.0, 1.0), "baseline", DEVICE)
    two = SwingInputs.stack([swing, swing])
    with pytest.raises(ParameterError):
        simulate_swing(two, "baseline", DEVICE, [ControllerParams()] * 3)


def test_extension_phase_follows_peak() -> None:
    r = _run(0.8, "optimized_swing")
    i = r.peak_index[0]
    assert r.phase[0, i] == PHASE_SWING_EXTENSION and np.all(r.phase[0, :i] == 0)
    assert r.knee_velocity_rad_s[0, i] <= 0.0 < r.knee_velocity_rad_s[0, i - 1]
    assert r.t_peak_s[0] == r.t_s[0, i]
