"""One source for the knee's physics: the compiled scalar functions, the integrator that calls
them and the numpy API that broadcasts them agree; the partials of the swing dynamics are the
derivatives of the dynamics and give the co-state equations (5.27)-(5.28)."""

from __future__ import annotations

import ast
import inspect
import math
import re
from pathlib import Path

import numba
import numpy as np
import pytest

from regenlab_core import control, drive as drive_model, knee_physics as kp, leg as leg_model
from regenlab_core.actuator import Actuator, EctLowGearDrive
from regenlab_core.energy import power_signals
from regenlab_core.simulate import SMOOTH_COULOMB_VELOCITY_RAD_S, knee_torque_damped, kernel
from regenlab_schema import ControllerParams, DeviceProfile, DriveParams, LegParams

RNG_SEED = 20261217
N_DRAWS = 400


def _random_params(rng: np.random.Generator) -> ControllerParams:
    return ControllerParams(
        flexion_gamma0_nms_rad=rng.uniform(-1.0, 0.5),
        flexion_gamma1_nms_rad_per_m_s=rng.uniform(0.0, 2.0),
        extension_delta_m_nms_rad_per_m_s=rng.uniform(0.0, 3.0),
        extension_delta0_rad=rng.uniform(0.0, 0.8),
        extension_delta1_rad_per_m_s=rng.uniform(-0.6, 0.2),
        baseline_extension_onset_knee_angle_rad=rng.uniform(0.1, 1.0),
        baseline_extension_time_constant_s=rng.uniform(0.005, 0.2),
        baseline_extension_terminal_damping_nms_rad=rng.uniform(0.0, 4.0),
    )


def _random_drive(rng: np.random.Generator) -> DriveParams:
    return DriveParams(
        torque_constant_nm_per_a=rng.uniform(0.005, 0.05),
        winding_resistance_ohm=rng.uniform(0.1, 2.0),
        transmission_alpha0=rng.uniform(40.0, 80.0),
        transmission_alpha1_per_rad=rng.uniform(0.0, 30.0),
        transmission_alpha2_per_rad2=rng.uniform(-15.0, 0.0),
        coulomb_friction_nm=rng.uniform(0.0, 0.5),
        viscous_friction_nms_rad=rng.uniform(0.0, 0.05),
        friction_current_sensitivity_nm_per_a=rng.uniform(0.0, 0.2),
        friction_frame=("knee", "lead_screw")[int(rng.integers(2))],
        low_gear_stage_ratio=rng.uniform(3.0, 30.0),
    )


@numba.njit(cache=True)
def _kernel_drive(th, om, thigh, thigh_vel, t, extension, laws, onset, t_onset, switches, d):  # pragma: no cover
    return kernel._drive(th, om, thigh, thigh_vel, t, extension, laws[0], onset, t_onset, switches, d)


@pytest.mark.parametrize("flexion_at_motor", [False, True])
@pytest.mark.parametrize("extension_optimized", [False, True])
def test_the_integrators_right_hand_side_is_the_numpy_api_to_1e_12(flexion_at_motor: bool,
                                                                   extension_optimized: bool) -> None:
    """Random parameter sets, drives and states: the kernel's command, saturated damping, current
    and τ_K equal those of `control`, `drive` and `knee_torque_damped`."""
    rng = np.random.default_rng(RNG_SEED + 2 * flexion_at_motor + extension_optimized)
    switches = kernel.LawSwitches(flexion_at_motor, extension_optimized)
    for _ in range(N_DRAWS):
        params, drive = _random_params(rng), _random_drive(rng)
        speed, toe_off_knee = rng.uniform(0.5, 1.8), rng.uniform(0.3, 1.0)
        thigh, thigh_vel = rng.uniform(-0.5, 0.6), rng.uniform(-3.0, 3.0)
        knee, knee_vel = rng.uniform(-0.05, 1.3), rng.uniform(-8.0, 8.0)
        extension = bool(rng.integers(2))
        peak = rng.uniform(0.5, 1.3)
        t, t_onset = rng.uniform(0.0, 0.5), (math.inf if rng.integers(2) else rng.uniform(0.0, 0.5))
        flexion = (control.optimized_swing_flexion_damping_motor(toe_off_knee, speed, params, drive) if flexion_at_motor
                   else control.baseline_flexion_damping_knee(speed, params))
        laws = kp.law_rows(params, np.array([speed]), np.array([flexion]))
        onset = control.extension_onset_angle_rad(peak, speed, params)
        d = kp.drive_constants(drive, SMOOTH_COULOMB_VELOCITY_RAD_S)
        got = _kernel_drive(thigh - knee, thigh_vel - knee_vel, thigh, thigh_vel, t, extension, laws, float(onset),
                            t_onset, switches, d)
        assert got[0] == pytest.approx(knee, abs=1e-15) and got[1] == pytest.approx(knee_vel, abs=1e-14)
        knee, knee_vel = got[0], got[1]
        if not extension:
            command = control.knee_from_motor_damping(flexion, knee, drive) if flexion_at_motor else flexion
        elif extension_optimized:
            command = control.optimized_swing_extension_damping_knee(knee, peak, speed, params)
        else:
            command = control.baseline_swing_extension_damping_knee(t - t_onset, params)
        damping = control.saturate_knee_damping(command, knee, drive).knee_damping_nms_rad
        current = drive_model.current_for_knee_damping(knee, knee_vel, damping, drive)
        torque = knee_torque_damped(knee_vel, damping, knee, drive)
        for value, expected in zip(got[2:], (command, damping, current, torque)):
            assert value == pytest.approx(float(expected), rel=1e-12, abs=1e-13)


def test_numpy_api_broadcasts_the_scalar_functions() -> None:
    rng = np.random.default_rng(RNG_SEED)
    drive = _random_drive(rng)
    knee, velocity, current = rng.uniform(0, 1.2, 50), rng.uniform(-6, 6, 50), rng.uniform(-5, 5, 50)
    n = drive_model.transmission_ratio(knee, drive)
    assert n.shape == (50,) and drive_model.transmission_ratio(0.3, drive).shape == ()
    torque = drive_model.joint_torque(knee, velocity, current, drive)
    for j in range(50):
        r = kp.friction_reflection(n[j], *drive.friction_reflection)
        scalar = kp.joint_torque(n[j], velocity[j], current[j], drive.torque_constant_nm_per_a, r,
                                 drive.viscous_friction_nms_rad, drive.coulomb_friction_nm,
                                 drive.friction_current_sensitivity_nm_per_a, 0.0)
        assert torque[j] == scalar
    leg = LegParams()
    accel = leg_model.shank_acceleration(knee, torque, velocity, current, leg)
    expected = (-torque - leg.shank_foot_mass_kg * leg.com_distance_m * (
        velocity * np.cos(knee) + (current + leg_model.STANDARD_GRAVITY_M_S2) * np.sin(knee))) / leg.inertia_about_knee_kg_m2
    np.testing.assert_allclose(accel, expected, rtol=1e-12, atol=1e-12)


def _partials(state: np.ndarray, exo: np.ndarray, d: kp.DriveConstants, leg: kp.LegConstants) -> kp.SwingPartials:
    return kp.swing_partials(state[0], state[1], state[2], exo[0], exo[1], exo[2], exo[3], d, leg)


@pytest.mark.parametrize("sign_scale", [SMOOTH_COULOMB_VELOCITY_RAD_S, 0.0])
def test_swing_partials_are_the_derivatives_of_the_dynamics(sign_scale: float) -> None:
    """Central differences in θ_S, θ̇_S and i of θ̈_S (5.4)/(5.1) and of P_E (5.3)."""
    rng = np.random.default_rng(RNG_SEED + 7)
    device = DeviceProfile()
    leg = kp.leg_constants(device.leg, leg_model.STANDARD_GRAVITY_M_S2)
    checked = 0
    while checked < N_DRAWS:
        d = kp.drive_constants(_random_drive(rng), sign_scale)
        shank, shank_vel = rng.uniform(-1.2, 0.6), rng.uniform(-8.0, 8.0)
        current = rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 6.0)
        exo = np.array([rng.uniform(-0.5, 0.6), rng.uniform(-3.0, 3.0), rng.uniform(-8, 8), rng.uniform(-8, 8)])
        if abs(exo[1] - shank_vel) < 20 * max(sign_scale, 1e-3):  # the δ of (5.28) lives there: no difference quotient
            continue
        state = np.array([shank, shank_vel, current])
        p = _partials(state, exo, d, leg)
        steps = (1e-6, 1e-6, 1e-6)
        for axis, (accel_name, power_name) in enumerate((
                ("d_accel_d_shank_angle", "d_power_d_shank_angle"),
                ("d_accel_d_shank_velocity", "d_power_d_shank_velocity"),
                ("d_accel_d_current", "d_power_d_current"))):
            h = np.zeros(3)
            h[axis] = steps[axis]
            up, down = _partials(state + h, exo, d, leg), _partials(state - h, exo, d, leg)
            fd_accel = (up.shank_accel_rad_s2 - down.shank_accel_rad_s2) / (2 * h[axis])
            fd_power = (up.electrical_power_w - down.electrical_power_w) / (2 * h[axis])
            assert getattr(p, accel_name) == pytest.approx(fd_accel, rel=1e-5, abs=1e-4), accel_name
            assert getattr(p, power_name) == pytest.approx(fd_power, rel=1e-5, abs=1e-4), power_name
        checked += 1


def test_partials_give_the_costate_equations_5_27_and_5_28() -> None:
    """ṗ1 = −∂H/∂θ_S and ṗ2 = −∂H/∂θ̇_S with H = P_E + p1·θ̇_S + p2·θ̈_S (5.24), written out as
    the dissertation's (5.27) and (5.28) (the Dirac δ of sgn being the smoothed sign's slope)."""
    rng = np.random.default_rng(RNG_SEED + 11)
    device = DeviceProfile()
    drive = device.drive.model_copy(update={"friction_frame": "knee"})  # the dissertation's (5.27)-(5.28)
    d = kp.drive_constants(drive, SMOOTH_COULOMB_VELOCITY_RAD_S)
    leg = kp.leg_constants(device.leg, leg_model.STANDARD_GRAVITY_M_S2)
    inertia = device.leg.inertia_about_knee_kg_m2
    ml = device.leg.shank_foot_mass_kg * device.leg.com_distance_m
    g = leg_model.STANDARD_GRAVITY_M_S2
    a1, a2, k, b = (drive.transmission_alpha1_per_rad, drive.transmission_alpha2_per_rad2,
                    drive.torque_constant_nm_per_a, drive.viscous_friction_nms_rad)
    for _ in range(N_DRAWS):
        shank, shank_vel, i = rng.uniform(-1.2, 0.6), rng.uniform(-8, 8), rng.uniform(-6, 6)
        thigh, thigh_vel, ax, ay = rng.uniform(-0.5, 0.6), rng.uniform(-3, 3), rng.uniform(-8, 8), rng.uniform(-8, 8)
        p1, p2 = rng.uniform(-5, 5), rng.uniform(-5, 5)
        part = kp.swing_partials(shank, shank_vel, i, thigh, thigh_vel, ax, ay, d, leg)
        p1_dot = -(part.d_power_d_shank_angle + p2 * part.d_accel_d_shank_angle)
        p2_dot = -(part.d_power_d_shank_velocity + p1 + p2 * part.d_accel_d_shank_velocity)
        knee = thigh - shank
        n = drive_model.transmission_ratio(knee, drive)
        eq_5_27 = (-k * i * (2 * a2 * knee + a1) * (shank_vel - thigh_vel + p2 / inertia)
                   - p2 / inertia * (ml * ax * math.sin(shank) - ml * (ay + g) * math.cos(shank)))
        delta = float(kp.smooth_sign_slope(thigh_vel - shank_vel, SMOOTH_COULOMB_VELOCITY_RAD_S))
        coulomb = drive.coulomb_friction_nm + drive.friction_current_sensitivity_nm_per_a * abs(i)
        eq_5_28 = n * k * i - p1 + p2 / inertia * (b + coulomb * delta)
        assert p1_dot == pytest.approx(eq_5_27, rel=1e-10, abs=1e-10)
        assert p2_dot == pytest.approx(eq_5_28, rel=1e-10, abs=1e-10)


def test_the_kernel_restates_no_law() -> None:
    """The integrator only routes: no law constant enters arithmetic there, and no constant is
    read by position; the arithmetic of the laws lives in `knee_physics`."""
    tree = ast.parse(inspect.getsource(kernel))
    law_fields = set(kp.LAW_DTYPE.names)
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp):
            for side in (node.left, node.right):
                assert not (isinstance(side, ast.Attribute) and side.attr in law_fields), ast.unparse(node)
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id in ("laws", "m"):
            assert isinstance(node.slice, ast.Name), f"positional constant read: {ast.unparse(node)}"


def test_the_ect_drive_is_an_actuator_with_one_motor() -> None:
    device = DeviceProfile()
    actuator: Actuator = EctLowGearDrive(device.drive)
    knee, velocity, current = np.array([0.2, 0.9]), np.array([3.0, -2.0]), np.array([-1.5, 2.5])
    np.testing.assert_array_equal(actuator.joint_torque(knee, velocity, current),
                                  drive_model.joint_torque(knee, velocity, current, device.drive))
    got, expected = actuator.power_signals(knee, velocity, current), power_signals(knee, velocity, current, device.drive)
    for field in ("joint_w", "motor_w", "electrical_w"):
        np.testing.assert_array_equal(getattr(got, field), getattr(expected, field))
    np.testing.assert_allclose(actuator.knee_damping_limit(knee),
                               device.drive.winding_short_circuit_damping_nms_rad
                               * drive_model.transmission_ratio(knee, device.drive) ** 2, rtol=1e-15)
    assert actuator.label == "ect_low_gear"


def test_one_gravity_and_one_design_speed_in_the_code() -> None:
    """g and ω_D are each defined once (leg.STANDARD_GRAVITY_M_S2, pwm.metrics.DESIGN_SPEED_RAD_S)."""
    root = Path(__file__).resolve().parents[2]
    sources = [*root.joinpath("worker").rglob("*.py"), *root.joinpath("backend").rglob("*.py"),
               *root.joinpath("schema").rglob("*.py")]
    gravity = [p for p in sources if re.search(r"\b9\.8(0665|1)?\b", p.read_text(encoding="utf-8"))]
    design_speed = [p for p in sources if re.search(r"(?<![\d.])700(\.0)?(?![\d.])", p.read_text(encoding="utf-8"))]
    assert [p.name for p in gravity] == ["leg.py"]
    assert [p.name for p in design_speed] == ["metrics.py"]
