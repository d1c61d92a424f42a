"""ECT drive in low gear: transmission (5.2), joint torque (5.1), powers (5.3) and damping limits.

Sign conventions (see README): flexion positive; positive motor current produces
positive (flexion-direction) knee torque; power positive from the battery to the joint.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from regenlab_schema import DriveParams

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike


def transmission_ratio(knee_angle_rad: ArrayLike, drive: DriveParams) -> FloatArray:
    """Motor-to-knee transmission ratio n(θ_K) = α2·θ² + α1·θ + α0, dissertation (5.2).

    knee_angle_rad [rad] -> [-]
    """
    theta = np.asarray(knee_angle_rad, dtype=np.float64)
    return (drive.transmission_alpha2_per_rad2 * theta + drive.transmission_alpha1_per_rad) * theta + drive.transmission_alpha0


def motor_torque_at_knee(knee_angle_rad: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams) -> FloatArray:
    """Motor term of (5.1): n(θ_K)·k·i.  [rad], [A] -> [N·m]"""
    return transmission_ratio(knee_angle_rad, drive) * drive.torque_constant_nm_per_a * np.asarray(motor_current_a)


def friction_torque(knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams) -> FloatArray:
    """Friction terms of (5.1): −b·θ̇_K − (τ_C + β|i|)·sgn θ̇_K.  [rad/s], [A] -> [N·m]"""
    velocity = np.asarray(knee_velocity_rad_s, dtype=np.float64)
    coulomb = drive.coulomb_friction_nm + drive.friction_current_sensitivity_nm_per_a * np.abs(motor_current_a)
    return -drive.viscous_friction_nms_rad * velocity - coulomb * np.sign(velocity)


def joint_torque(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Knee torque τ_K = n(θ_K)·k·i − b·θ̇_K − (τ_C + β|i|)·sgn θ̇_K, dissertation (5.1).

    knee_angle_rad [rad], knee_velocity_rad_s [rad/s], motor_current_a [A] -> [N·m]
    """
    return motor_torque_at_knee(knee_angle_rad, motor_current_a, drive) + friction_torque(
        knee_velocity_rad_s, motor_current_a, drive
    )


def joint_power(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Joint mechanical power P_K = τ_K·θ̇_K with τ_K from (5.1).  -> [W]"""
    return joint_torque(knee_angle_rad, knee_velocity_rad_s, motor_current_a, drive) * np.asarray(knee_velocity_rad_s)


def motor_mechanical_power(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Motor mechanical power P_M = n(θ_K)·k·i·θ̇_K (the first term of (5.3)).  -> [W]"""
    return motor_torque_at_knee(knee_angle_rad, motor_current_a, drive) * np.asarray(knee_velocity_rad_s)


def motor_electrical_power(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, motor_current_a: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Motor electrical power P_E = n(θ_K)·k·i·θ̇_K + R·i², dissertation (5.3).  -> [W]

    Negative when the motor regenerates into the battery.
    """
    current = np.asarray(motor_current_a, dtype=np.float64)
    return motor_mechanical_power(knee_angle_rad, knee_velocity_rad_s, current, drive) + (
        drive.winding_resistance_ohm * current**2
    )


def short_circuit_damping_motor(drive: DriveParams) -> float:
    """Short-circuit (u = 0) damping at the motor, B_E = k²/R, section 5.7 [N·m·s/rad]."""
    return drive.torque_constant_nm_per_a**2 / drive.winding_resistance_ohm


def mpt_damping_motor(drive: DriveParams) -> float:
    """Maximum-power-transfer damping at the motor, B_MPT = k²/(2R), dissertation (5.12) [N·m·s/rad]."""
    return 0.5 * short_circuit_damping_motor(drive)


def short_circuit_damping_knee(knee_angle_rad: ArrayLike, drive: DriveParams) -> FloatArray:
    """Largest passive damping reflected to the knee, (k·n(θ_K))²/R: B_E of section 5.7 through (5.2) [N·m·s/rad]."""
    return short_circuit_damping_motor(drive) * transmission_ratio(knee_angle_rad, drive) ** 2


def current_for_knee_damping(
    knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike, knee_damping_nms_rad: ArrayLike, drive: DriveParams
) -> FloatArray:
    """Motor current that makes the motor term of (5.1) equal −B·θ̇_K: i = −B·θ̇_K / (n(θ_K)·k).  -> [A]"""
    n = transmission_ratio(knee_angle_rad, drive)
    return -np.asarray(knee_damping_nms_rad) * np.asarray(knee_velocity_rad_s) / (n * drive.torque_constant_nm_per_a)
