"""Energy accounting shared by measured and simulated strides (DESIGN: Energy).

`power_integrals` is the one place where the powers of (5.1) and (5.3) are integrated, so a
simulated stride and a measured stride are comparable number for number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from regenlab_schema import DriveParams

from . import drive as drive_model

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PowerIntegrals:
    """Time integrals [J] of the joint mechanical (P_K), motor mechanical (P_M) and motor
    electrical (P_E, (5.3)) powers; scalars, or arrays over leading axes of a batch."""

    joint_mech_j: FloatArray | float
    motor_mech_j: FloatArray | float
    electrical_j: FloatArray | float


def power_integrals(
    t_s: npt.ArrayLike,
    knee_angle_rad: npt.ArrayLike,
    knee_velocity_rad_s: npt.ArrayLike,
    motor_current_a: npt.ArrayLike,
    drive: DriveParams,
) -> PowerIntegrals:
    """Trapezoidal integrals over the last axis of P_K = τ_K·θ̇_K (5.1), P_M = n·k·i·θ̇_K and
    P_E = n·k·i·θ̇_K + R·i² (5.3), the integrands being `power_signals`.  t_s [s] -> [J]."""
    return integrate_powers(t_s, power_signals(knee_angle_rad, knee_velocity_rad_s, motor_current_a, drive))


def integrate_powers(t_s: npt.ArrayLike, powers: "PowerSignals") -> PowerIntegrals:
    """The trapezoidal rule of `power_integrals` over the last axis for the powers of (5.1)/(5.3) already computed
    (of any `actuator.Actuator`); `t_s` may carry extra leading axes (windows).  -> [J]"""
    t = np.asarray(t_s, dtype=np.float64)
    return PowerIntegrals(
        joint_mech_j=np.trapezoid(powers.joint_w, t, axis=-1),
        motor_mech_j=np.trapezoid(powers.motor_w, t, axis=-1),
        electrical_j=np.trapezoid(powers.electrical_w, t, axis=-1),
    )


@dataclass(frozen=True)
class PowerSignals:
    """Sample-by-sample powers [W]: joint mechanical P_K = τ_K·θ̇_K (5.1), motor mechanical
    P_M = n(θ_K)·k·i·θ̇_K and motor electrical P_E (5.3)."""

    joint_w: FloatArray
    motor_w: FloatArray
    electrical_w: FloatArray


def power_signals(
    knee_angle_rad: npt.ArrayLike,
    knee_velocity_rad_s: npt.ArrayLike,
    motor_current_a: npt.ArrayLike,
    drive: DriveParams,
) -> PowerSignals:
    """The integrands of `power_integrals`: P_K from (5.1), P_M, and P_E from (5.3), computed
    with the same expressions so cumulative and whole-segment integrals agree.  -> [W]"""
    velocity = np.asarray(knee_velocity_rad_s, dtype=np.float64)
    current = np.asarray(motor_current_a, dtype=np.float64)
    p_motor = drive_model.motor_mechanical_power(knee_angle_rad, velocity, current, drive)
    p_joint = p_motor + drive_model.friction_torque(knee_angle_rad, velocity, current, drive) * velocity
    p_electrical = p_motor + drive.winding_resistance_ohm * current**2
    return PowerSignals(joint_w=p_joint, motor_w=p_motor, electrical_w=p_electrical)


def cumulative_trapezoid(values: npt.ArrayLike, t_s: npt.ArrayLike) -> FloatArray:
    """Running trapezoidal integral with c[0] = 0, the rule of `power_integrals` (energies of (5.3)).

    c[e] − c[s] is the integral over samples s..e, so segments that share boundary samples
    add up to the integral over their union (to float rounding).  Same length as `t_s`.
    """
    y = np.asarray(values, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    out = np.zeros(t.shape, dtype=np.float64)
    np.cumsum(0.5 * np.diff(t) * (y[1:] + y[:-1]), out=out[1:])
    return out
