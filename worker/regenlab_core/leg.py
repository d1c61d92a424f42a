"""Swing-phase leg: the prosthetic shank + foot as a pendulum about a moving knee, dissertation (5.4).

Angles follow DESIGN: thigh θ_T and shank θ_S from the downward vertical, positive when the
distal end is forward, θ_K = θ_T − θ_S (flexion positive); x forward, y up.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from regenlab_schema import LegParams

from . import knee_physics as kp

FloatArray = npt.NDArray[np.float64]
STANDARD_GRAVITY_M_S2 = 9.80665  #: g of (5.4), the one gravity of the core (synthetic trials use it too)
_shank_acceleration = kp.elementwise(kp.shank_acceleration, 8)


def knee_angle(thigh_angle_rad: npt.ArrayLike, shank_angle_rad: npt.ArrayLike) -> FloatArray:
    """θ_K = θ_T − θ_S (section 5.3.2)."""
    return np.asarray(thigh_angle_rad, dtype=np.float64) - np.asarray(shank_angle_rad, dtype=np.float64)


def shank_acceleration(
    shank_angle_rad: npt.ArrayLike,
    knee_torque_nm: npt.ArrayLike,
    knee_accel_x_m_s2: npt.ArrayLike,
    knee_accel_y_m_s2: npt.ArrayLike,
    leg: LegParams,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Shank angular acceleration θ̈_S [rad/s²], dissertation (5.4):

        I·θ̈_S = −τ_K − m·l·[ẍ_K·cos θ_S + (ÿ_K + g)·sin θ_S]

    τ_K is the knee torque of (5.1) acting in the flexion direction (it rotates the shank
    backwards); ẍ_K, ÿ_K the knee joint's sagittal acceleration (the inertial force of the
    moving pivot) — the sign of each term is the one of the co-state (5.27).
    """
    theta = np.asarray(shank_angle_rad, dtype=np.float64)
    record = kp.leg_constants(leg, gravity_m_s2)
    return _shank_acceleration(knee_torque_nm, np.sin(theta), np.cos(theta), knee_accel_x_m_s2, knee_accel_y_m_s2,
                               record.inverse_inertia_per_kg_m2, record.mass_com_distance_kg_m, record.gravity_m_s2)


def pendulum_energy(
    shank_angle_rad: npt.ArrayLike, shank_velocity_rad_s: npt.ArrayLike, leg: LegParams,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """Kinetic + potential energy [J] of the shank about a fixed knee, the first integral of (5.4)
    with a fixed pivot and no knee torque: ½Iθ̇_S² + m·g·l·(1 − cos θ_S)."""
    theta = np.asarray(shank_angle_rad, dtype=np.float64)
    omega = np.asarray(shank_velocity_rad_s, dtype=np.float64)
    return 0.5 * leg.inertia_about_knee_kg_m2 * omega**2 + leg.shank_foot_mass_kg * gravity_m_s2 * leg.com_distance_m * (
        1.0 - np.cos(theta)
    )
