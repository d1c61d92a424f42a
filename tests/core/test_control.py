"""Control laws (5.5)-(5.9), the baseline extension ramp and drive saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core import control
from regenlab_core import drive as drive_model
from regenlab_core.errors import ParameterError
from regenlab_schema import ControllerParams, DriveParams

P = ControllerParams()
D = DriveParams()
K, R = D.torque_constant_nm_per_a, D.winding_resistance_ohm


def test_table_5_3_defaults() -> None:
    assert (P.axial_force_f0_n, P.axial_force_f1_n, P.stance_beta0, P.stance_beta1_s_per_m) == (20.0, 400.0, 0.0, 1.0)
    assert (P.flexion_gamma0_nms_rad, P.flexion_gamma1_nms_rad_per_m_s) == (-0.6, 0.9)
    assert P.extension_delta_m_nms_rad_per_m_s == 1.0
    assert math.degrees(P.extension_delta0_rad) == pytest.approx(30.0)
    assert math.degrees(P.extension_delta1_rad_per_m_s) == pytest.approx(-20.0)
    with pytest.raises(ValueError):
        ControllerParams(axial_force_f0_n=400.0, axial_force_f1_n=20.0)


def test_baseline_flexion_is_linear_in_speed() -> None:
    np.testing.assert_allclose(control.baseline_flexion_damping_knee([0.8, 1.0, 1.2], P), [0.12, 0.3, 0.48], atol=1e-12)


def test_normalized_axial_force() -> None:
    f = control.normalized_axial_force([0.0, 20.0, 210.0, 400.0, 900.0], P)
    np.testing.assert_allclose(f, [1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-12)


def test_optimized_swing_flexion_reflects_the_baseline_value_at_toe_off() -> None:
    theta_toe = np.radians([30.0, 45.0, 60.0])
    b_mot = control.optimized_swing_flexion_damping_motor(theta_toe, 1.0, P, D)
    np.testing.assert_allclose(control.knee_from_motor_damping(b_mot, theta_toe, D), 0.3, rtol=1e-12)
    n = drive_model.transmission_ratio(theta_toe, D)
    np.testing.assert_allclose(b_mot, 0.3 / n**2, rtol=1e-12)


def test_optimized_stance_flexion_blends_mpt_and_swing_damping() -> None:
    theta = math.radians(20.0)
    loaded = control.optimized_stance_flexion_damping_motor(500.0, theta, 1.0, P, D)
    assert loaded == pytest.approx(K**2 / (2 * R), rel=1e-12)  # sat(0 + 1·1, 0, 1) = 1 -> MPT
    unloaded = control.optimized_stance_flexion_damping_motor(10.0, theta, 1.0, P, D)
    assert unloaded == pytest.approx(control.optimized_swing_flexion_damping_motor(theta, 1.0, P, D), rel=1e-12)
    half = control.optimized_stance_flexion_damping_motor(210.0, theta, 0.5, P, D)
    expected = 0.5 * control.optimized_swing_flexion_damping_motor(theta, 0.5, P, D) + 0.5 * 0.5 * K**2 / (2 * R)
    assert half == pytest.approx(expected, rel=1e-12)  # F̂ = 0.5, sat(0 + 1·0.5) = 0.5
    baseline = control.stance_flexion_damping_knee(control.configuration("baseline"), 210.0, theta, 1.0, P, D)
    assert baseline == pytest.approx(0.3)


def test_optimized_swing_extension_is_a_linear_ramp_to_delta_m_w() -> None:
    peak, w = math.radians(65.0), 1.0
    onset = control.extension_onset_angle_rad(peak, w, P)
    assert math.degrees(onset) == pytest.approx(65.0 + 20.0 - 30.0)
    b = control.optimized_swing_extension_damping_knee(np.array([peak, onset, 0.5 * onset, 0.0]), peak, w, P)
    np.testing.assert_allclose(b, [0.0, 0.0, 0.5, 1.0], atol=1e-12)
    # an onset at or below full extension commands nothing
    assert control.optimized_swing_extension_damping_knee(0.0, math.radians(10.0), 0.6, P) == 0.0


def test_baseline_extension_is_a_first_order_rise_starting_later_and_ending_higher_up_to_1_1_m_s() -> None:
    tau, b_end = P.baseline_extension_time_constant_s, P.baseline_extension_terminal_damping_nms_rad
    b = control.baseline_swing_extension_damping_knee(np.array([-0.1, np.nan, 0.0, tau, 50 * tau]), P)
    np.testing.assert_allclose(b, [0.0, 0.0, 0.0, b_end * (1 - math.exp(-1)), b_end], rtol=1e-12)
    for w in (0.8, 1.0, 1.2):
        assert P.baseline_extension_onset_knee_angle_rad < control.extension_onset_angle_rad(math.radians(60.0), w, P)
    # Section 5.3.4.3: (5.9) reaches a lower terminal damping than the baseline; with the default
    # ramp (README) that holds up to 1.1 m/s, above it δ_M·w passes b_ext = 1.1 N·m·s/rad
    for w in (0.8, 1.0):
        assert b_end > P.extension_delta_m_nms_rad_per_m_s * w
    assert b_end < P.extension_delta_m_nms_rad_per_m_s * 1.2


def test_short_circuit_damping_at_the_knee_and_saturation() -> None:
    theta = np.radians(np.linspace(0.0, 90.0, 31))
    limit = drive_model.short_circuit_damping_knee(theta, D)
    np.testing.assert_allclose(limit, (K * drive_model.transmission_ratio(theta, D)) ** 2 / R, rtol=1e-12)
    request = np.linspace(-1.0, 3.0, theta.size)
    sat = control.saturate_knee_damping(request, theta, D)
    assert np.all(sat.knee_damping_nms_rad <= limit) and np.all(sat.knee_damping_nms_rad >= 0.0)
    np.testing.assert_array_equal(sat.saturated, (request < 0) | (request > limit))
    inside = ~sat.saturated
    np.testing.assert_array_equal(sat.knee_damping_nms_rad[inside], request[inside])


def test_current_realises_the_commanded_knee_damping() -> None:
    theta, velocity, b = math.radians(40.0), -3.0, 0.7
    i = drive_model.current_for_knee_damping(theta, velocity, b, D)
    assert drive_model.motor_torque_at_knee(theta, i, D) == pytest.approx(-b * velocity, rel=1e-12)
    # damping within the passive range regenerates: P_E = -b·θ̇²·(1 - b/B_sc) < 0
    p_e = drive_model.motor_electrical_power(theta, velocity, i, D)
    assert p_e == pytest.approx(-b * velocity**2 * (1 - b / drive_model.short_circuit_damping_knee(theta, D)), rel=1e-12)


def test_configurations() -> None:
    assert set(control.CONFIGURATIONS) == {"baseline", "optimized_swing", "optimized_stance_swing"}
    swing = control.configuration("optimized_swing")
    assert (swing.stance_flexion, swing.swing_flexion, swing.swing_extension) == ("baseline", "optimized", "optimized")
    with pytest.raises(ParameterError):
        control.configuration("turbo")


def test_parameter_arrays_broadcast_like_single_sets() -> None:
    sets = [ControllerParams(flexion_gamma1_nms_rad_per_m_s=g) for g in (0.8, 0.9, 1.0)]
    arrays = control.stack_params(sets)
    np.testing.assert_allclose(
        control.baseline_flexion_damping_knee(1.0, arrays), [control.baseline_flexion_damping_knee(1.0, s) for s in sets]
    )
