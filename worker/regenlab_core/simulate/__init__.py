"""Swing-phase simulator: leg (5.4), drive (5.1)-(5.3) and the control laws of `control`.

A swing runs from toe-off through swing flexion (until the knee velocity θ̇_K first reaches
zero: peak flexion) and swing extension until heel strike at the end of the given grid — the
controller cannot move either event.  Exogenous inputs (thigh angle and velocity, knee joint
acceleration) come on a uniform grid; the state (θ_S, θ̇_S) is integrated with classical RK4,
one step per grid interval, inputs interpolated linearly at the half step.  Controller events
(peak flexion, baseline-extension onset, hard stop) are detected at the grid samples, as a
sampled real-time controller would, and hold over the next step.

Extension hard stop: when θ_K would fall below 0 in extension, the knee is clamped at 0, the
knee velocity just before the clamp is recorded as the terminal swing (impact) velocity, and
the knee stays locked at full extension (shank moving with the thigh, θ̇_K = 0, no current)
until heel strike.  Without an impact the terminal velocity is θ̇_K at heel strike.

Coulomb friction inside the integrator uses sgn(v) ≈ tanh(v / v_c) (v_c = 5 mrad/s by default;
0 selects the exact sign) so the right-hand side stays Lipschitz at peak flexion.  All energies
are computed by `energy.power_integrals` on the simulated samples — the same rule as for
measured strides — per phase over [toe-off, peak] and [peak, heel strike].

The integrator is one compiled (numba) loop over sets and steps: each set's arithmetic is the
same whatever the batch, so a batch equals its sets run one at a time, bit for bit.  It takes
sin θ_S and cos θ_S once per step and the RK stage offsets h·θ̇_S (~1e-2 rad) through the
angle-addition identity with series for sin h·θ̇_S and cos h·θ̇_S.  Its right-hand side is
(5.4) with τ_K of (5.1) under the saturated law, every term a `knee_physics` function — the
same functions the numpy API (`control`, `drive`, `knee_torque_damped`) broadcasts, so the two
agree to rounding; tests hold the trajectory to scipy's solve_ivp.

Drive model.  By default the motor is an ideal damper: the saturated command is realised
exactly.  With a `PwmDriveParams` (`drive_model=`) the motor is braked by passive PWM
(`pwm.knee_drive`, chapters 3–4): at each grid sample the saturated command becomes a duty
cycle by the feedforward inversion (3.17)–(3.19) of the averaged model (3.15), held until the
next sample, and the RK stages see the average current (3.11)/(3.12) it produces at their own
motor speed.  The power into the supply (3.24) gives E_supply per phase beside (5.3).  The
kernel is compiled separately for each case (its `circuit` is None for the ideal damper), so
the ideal damper's results and speed are those of a kernel without the PWM drive.

The package: `inputs` (what a swing is given), `kernel` (the compiled integrator), `results`
(trajectories and energies per phase), `swing` (`simulate_swing`, which joins them).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from regenlab_schema import DriveParams

from .. import drive as drive_model
from .. import knee_physics as kp
from .inputs import SwingInputs
from .kernel import PHASE_AT_EXTENSION_STOP, PHASE_SWING_EXTENSION, PHASE_SWING_FLEXION
from .results import SwingResult
from .swing import SMOOTH_COULOMB_VELOCITY_RAD_S, simulate_swing, simulate_swing_reference

__all__ = [
    "PHASE_AT_EXTENSION_STOP", "PHASE_SWING_EXTENSION", "PHASE_SWING_FLEXION", "SMOOTH_COULOMB_VELOCITY_RAD_S",
    "SwingInputs", "SwingResult", "knee_torque_damped", "simulate_swing", "simulate_swing_reference", "smooth_sign",
]

FloatArray = npt.NDArray[np.float64]
_smooth_sign = kp.elementwise(kp.smooth_sign, 2)
_damped_joint_torque = kp.elementwise(kp.damped_joint_torque, 8)
_friction_reflection = kp.elementwise(kp.friction_reflection, 3)
_current_for_knee_damping = kp.elementwise(kp.current_for_knee_damping, 4)


def smooth_sign(velocity: npt.ArrayLike, scale: float) -> FloatArray:
    """tanh(v/scale), or the exact sgn(v) when scale == 0: the sign of (5.1)'s Coulomb term."""
    return _smooth_sign(velocity, scale)


def knee_torque_damped(
    knee_velocity_rad_s: npt.ArrayLike,
    knee_damping_nms_rad: npt.ArrayLike,
    knee_angle_rad: npt.ArrayLike,
    drive: DriveParams,
    coulomb_velocity_scale_rad_s: float = SMOOTH_COULOMB_VELOCITY_RAD_S,
    transmission: FloatArray | None = None,
) -> FloatArray:
    """τ_K of (5.1) with i = −b·θ̇_K/(n·k): −(b + b_v)·θ̇_K − (τ_C + β|i|)·sgn θ̇_K (smoothed sign).
    `transmission` may pass n(θ_K) of (5.2) when already computed."""
    n = drive_model.transmission_ratio(knee_angle_rad, drive) if transmission is None else transmission
    current = _current_for_knee_damping(n, knee_velocity_rad_s, knee_damping_nms_rad, drive.torque_constant_nm_per_a)
    reflection = _friction_reflection(n, *drive.friction_reflection)
    return _damped_joint_torque(knee_velocity_rad_s, knee_damping_nms_rad, current, reflection,
                                drive.viscous_friction_nms_rad,
                                drive.coulomb_friction_nm, drive.friction_current_sensitivity_nm_per_a,
                                coulomb_velocity_scale_rad_s)
