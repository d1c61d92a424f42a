"""ECT drive in low gear: transmission (5.2), joint torque (5.1), powers (5.3) and damping limits.

The numpy face of `knee_physics`: every function here broadcasts the compiled scalar function
of the same name over arrays, so the analysis of a log and the swing integrator evaluate one
implementation.

Sign conventions (see README): flexion positive; positive motor current produces
positive (flexion-direction) knee torque; power positive from the battery to the joint.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from regenlab_schema import DriveParams

from . import knee_physics as kp

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike

_transmission_ratio = kp.elementwise(kp.transmission_ratio, 4)
_friction_reflection = kp.elementwise(kp.friction_reflection, 3)
_friction_torque = kp.elementwise(kp.friction_torque, 7)
_motor_torque = kp.elementwise(kp.motor_torque, 3)
_joint_torque = kp.elementwise(kp.joint_torque, 9)
_motor_mechanical_power = kp.elementwise(kp.motor_mechanical_power, 4)
_electrical_power = kp.elementwise(kp.electrical_power, 5)
_current_for_knee_damping = kp.elementwise(kp.current_for_knee_damping, 4)
_knee_from_motor_damping = kp.elementwise(kp.knee_from_motor_damping, 2)


def transmission_ratio(knee_angle_rad: ArrayLike, drive: DriveParams) -> FloatArray:
    """Motor-to-knee transmission ratio n(θ_K) = α2·θ² + α1·θ + α0, dissertation (5.2).

    knee_angle_rad [rad] -> [-]
    """
    return _transmission_ratio(knee_angle_rad, drive.transmission_alpha0, drive.transmission_alpha1_per_rad,
                               drive.transmission_alpha2_per_rad2)


def motor_torque_at_knee(knee_angle_rad: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams) -> FloatArray:
    """Motor term of (5.1): n(θ_K)·k·i.  [rad], [A] -> [N·m]"""
    return _motor_torque(transmission_ratio(knee_angle_rad, drive), motor_current_a, drive.torque_constant_nm_per_a)


def friction_reflection(knee_angle_rad: ArrayLike, drive: DriveParams) -> FloatArray:
    """r(θ_K): 1 for friction in the knee frame, n(θ_K)/N_LG for the lead screw (section 5.2.1) [-]."""
    return _friction_reflection(transmission_ratio(knee_angle_rad, drive), *drive.friction_reflection)


def friction_torque(knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike,
                    drive: DriveParams) -> FloatArray:
    """Friction terms of (5.1) at the knee: −r²·b·θ̇_K − r·(τ_C + β|i|)·sgn θ̇_K, r of
    `friction_reflection`.  [rad], [rad/s], [A] -> [N·m]"""
    return _friction_torque(knee_velocity_rad_s, motor_current_a, friction_reflection(knee_angle_rad, drive),
                            drive.viscous_friction_nms_rad, drive.coulomb_friction_nm,
                            drive.friction_current_sensitivity_nm_per_a, 0.0)


def joint_torque(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Knee torque τ_K = n(θ_K)·k·i − b·θ̇_K − (τ_C + β|i|)·sgn θ̇_K, dissertation (5.1).

    knee_angle_rad [rad], knee_velocity_rad_s [rad/s], motor_current_a [A] -> [N·m]
    """
    n = transmission_ratio(knee_angle_rad, drive)
    return _joint_torque(n, knee_velocity_rad_s, motor_current_a, drive.torque_constant_nm_per_a,
                         _friction_reflection(n, *drive.friction_reflection), drive.viscous_friction_nms_rad,
                         drive.coulomb_friction_nm, drive.friction_current_sensitivity_nm_per_a, 0.0)


def joint_power(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Joint mechanical power P_K = τ_K·θ̇_K with τ_K from (5.1).  -> [W]"""
    return joint_torque(knee_angle_rad, knee_velocity_rad_s, motor_current_a, drive) * np.asarray(knee_velocity_rad_s)


def motor_mechanical_power(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Motor mechanical power P_M = n(θ_K)·k·i·θ̇_K (the first term of (5.3)).  -> [W]"""
    return _motor_mechanical_power(transmission_ratio(knee_angle_rad, drive), knee_velocity_rad_s, motor_current_a,
                                   drive.torque_constant_nm_per_a)


def motor_electrical_power(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Motor electrical power P_E = n(θ_K)·k·i·θ̇_K + R·i², dissertation (5.3).  -> [W]

    Negative when the motor regenerates into the battery.
    """
    return _electrical_power(transmission_ratio(knee_angle_rad, drive), knee_velocity_rad_s, motor_current_a,
                             drive.torque_constant_nm_per_a, drive.winding_resistance_ohm)


def mpt_damping_motor(drive: DriveParams) -> float:
    """Maximum-power-transfer damping at the motor, B_MPT = k²/(2R), dissertation (5.12) [N·m·s/rad]."""
    return 0.5 * drive.winding_short_circuit_damping_nms_rad


def short_circuit_damping_knee(knee_angle_rad: ArrayLike, drive: DriveParams) -> FloatArray:
    """Largest passive damping reflected to the knee, (k·n(θ_K))²/R: B_E of section 5.7 through (5.2) [N·m·s/rad]."""
    return _knee_from_motor_damping(drive.winding_short_circuit_damping_nms_rad, transmission_ratio(knee_angle_rad, drive))


def current_for_knee_damping(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, knee_damping_nms_rad: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Motor current that makes the motor term of (5.1) equal −B·θ̇_K: i = −B·θ̇_K / (n(θ_K)·k).  -> [A]"""
    return _current_for_knee_damping(transmission_ratio(knee_angle_rad, drive), knee_velocity_rad_s,
                                     knee_damping_nms_rad, drive.torque_constant_nm_per_a)
