"""The actuator between motor current and knee: motor + transmission + friction behind one interface.

The swing simulator and the energy accounting ask an `Actuator` for the knee torque a current
makes in a state, the power flows (5.1)/(5.3), the passive limit of damping and the current that
realises a damping; they never read drive parameters themselves.  `EctLowGearDrive` is the ECT
knee's low-gear drive (dissertation section 5.2, Table 5.2), optionally braked by passive PWM
(chapters 3–4); a ballscrew crank-slider (the crank-slider paper) is a second implementation of
the same interface.  Its compiled face for the swing integrator is `kernel_constants`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from regenlab_schema import DriveParams, PwmDriveParams

from . import drive as drive_model
from . import knee_physics as kp
from .energy import PowerSignals, power_signals
from .errors import ParameterError

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike


class Actuator(Protocol):
    """What the simulator and the energy accounting need of a knee actuator (SI units)."""

    @property
    def label(self) -> str:
        """A name for results and logs."""
        ...

    def transmission_ratio(self, knee_angle_rad: ArrayLike) -> FloatArray:
        """Motor speed over knee speed at each knee angle [-]."""
        ...

    def joint_torque(self, knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike,
                     motor_current_a: ArrayLike) -> FloatArray:
        """Knee torque [N·m] from the motor current and the knee state."""
        ...

    def power_signals(self, knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike,
                      motor_current_a: ArrayLike) -> PowerSignals:
        """Joint mechanical, motor mechanical and electrical power [W]."""
        ...

    def knee_damping_limit(self, knee_angle_rad: ArrayLike) -> FloatArray:
        """Largest passive damping at the knee [N·m·s/rad]."""
        ...

    def current_for_knee_damping(self, knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike,
                                 knee_damping_nms_rad: ArrayLike) -> FloatArray:
        """Motor current [A] that realises a knee damping."""
        ...


@dataclass(frozen=True)
class EctLowGearDrive:
    """The ECT drive in low gear: motor of `drive`, transmission (5.2), friction of (5.1), energy
    (5.3); with `pwm`, the motor is braked by passive PWM through that bridge and supply
    (`pwm.knee_drive`).  A knee has one motor: a PWM set whose motor (k, R_W) is not the device's
    is refused rather than silently put in its place."""

    drive: DriveParams
    pwm: PwmDriveParams | None = None

    def __post_init__(self) -> None:
        if self.pwm is not None and self.pwm.motor != self.drive.motor:
            p, d = self.pwm, self.drive
            raise ParameterError(
                "drive_model",
                f"the PWM set {p.name!r} has a motor of k = {p.torque_constant_nm_per_a:g} N·m/A, "
                f"R_W = {p.winding_resistance_ohm:g} Ω, but the device's motor is k = {d.torque_constant_nm_per_a:g} "
                f"N·m/A, R = {d.winding_resistance_ohm:g} Ω; a knee has one motor: give the PWM set the device's k "
                "and R_W, or change the device's motor",
            )

    @property
    def label(self) -> str:
        """"ect_low_gear", with the PWM set's name when braked by PWM."""
        return "ect_low_gear" if self.pwm is None else f"ect_low_gear+pwm:{self.pwm.name}"

    def transmission_ratio(self, knee_angle_rad: ArrayLike) -> FloatArray:
        """n(θ_K) of (5.2)."""
        return drive_model.transmission_ratio(knee_angle_rad, self.drive)

    def joint_torque(self, knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike,
                     motor_current_a: ArrayLike) -> FloatArray:
        """τ_K of (5.1)."""
        return drive_model.joint_torque(knee_angle_rad, knee_velocity_rad_s, motor_current_a, self.drive)

    def power_signals(self, knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike,
                      motor_current_a: ArrayLike) -> PowerSignals:
        """P_K of (5.1), P_M and P_E of (5.3) (`energy.power_signals`)."""
        return power_signals(knee_angle_rad, knee_velocity_rad_s, motor_current_a, self.drive)

    def knee_damping_limit(self, knee_angle_rad: ArrayLike) -> FloatArray:
        """(k·n(θ_K))²/R: B_E of section 5.7 through (5.2)."""
        return drive_model.short_circuit_damping_knee(knee_angle_rad, self.drive)

    def current_for_knee_damping(self, knee_angle_rad: ArrayLike, knee_velocity_rad_s: ArrayLike,
                                 knee_damping_nms_rad: ArrayLike) -> FloatArray:
        """i = −B·θ̇_K/(n·k), from (5.1)."""
        return drive_model.current_for_knee_damping(knee_angle_rad, knee_velocity_rad_s, knee_damping_nms_rad,
                                                    self.drive)

    def kernel_constants(self, sign_velocity_scale_rad_s: float) -> kp.DriveConstants:
        """The record the compiled swing integrator reads (transmission (5.2), friction (5.1))."""
        return kp.drive_constants(self.drive, sign_velocity_scale_rad_s)
