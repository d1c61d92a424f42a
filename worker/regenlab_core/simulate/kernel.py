"""The compiled swing integrator: RK4 of (5.4) with τ_K of (5.1) under the control laws, one
set after another.

Every equation it evaluates is a function of `knee_physics` (transmission (5.2), the laws
(5.7)-(5.9) and the baseline ramp, saturation, the current, (5.1), (5.4)); this module only
decides which law holds in which phase, detects the controller events and steps the state.
Constants come as the named records `DriveConstants`, `LegConstants` and `LAW_DTYPE` rows.

It takes sin θ_S and cos θ_S once per step and the RK stage offsets h·θ̇_S (~1e-2 rad) through
the angle-addition identity with series for sin h·θ̇_S and cos h·θ̇_S.  `circuit` None runs the
ideal damper; a `knee_drive.circuit_array` runs the passive PWM drive.  The None branches are
pruned when numba compiles, so the ideal damper's machine code has no PWM in it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from .. import knee_physics as kp
from ..pwm import knee_drive

FloatArray = npt.NDArray[np.float64]

PHASE_SWING_FLEXION = 0
PHASE_SWING_EXTENSION = 1
PHASE_AT_EXTENSION_STOP = 2

# Rows of `KernelOutputs.samples`.
SHANK, SHANK_VEL, KNEE, KNEE_VEL, COMMAND, DAMPING, CURRENT = range(7)
N_SAMPLE_ROWS = 7

# Stage angle offsets h·θ̇_S stay far below this on any sensible grid; beyond it sin/cos are called.
_SMALL_ANGLE_RAD = 0.05
_S3, _S5, _S7 = 1.0 / 6.0, 1.0 / 120.0, 1.0 / 5040.0
_C4, _C6, _C8 = 1.0 / 24.0, 1.0 / 720.0, 1.0 / 40320.0


class KernelInputs(NamedTuple):
    """The batch's signals (n_sets, n_steps) and initial state (n_sets,)."""

    t_s: FloatArray
    thigh_angle_rad: FloatArray
    thigh_velocity_rad_s: FloatArray
    knee_accel_x_m_s2: FloatArray
    knee_accel_y_m_s2: FloatArray
    initial_knee_angle_rad: FloatArray
    initial_knee_velocity_rad_s: FloatArray


class KernelOutputs(NamedTuple):
    """What the integrator fills: `samples` (N_SAMPLE_ROWS, n_sets, n_steps) by the row names
    above, phase and saturation per sample, and the impact velocity per set (NaN: no hard stop)."""

    samples: FloatArray
    phase: npt.NDArray[np.int8]
    saturated: npt.NDArray[np.bool_]
    impact_velocity_rad_s: FloatArray


class LawSwitches(NamedTuple):
    """Which law runs: (5.8) held at the motor (else (5.7) at the knee) in flexion; (5.9) (else
    the baseline ramp) in extension."""

    flexion_at_motor: bool
    extension_optimized: bool


def outputs_for(shape: tuple[int, int]) -> KernelOutputs:
    """Empty outputs of the (5.4) integration for (n_sets, n_steps)."""
    return KernelOutputs(np.empty((N_SAMPLE_ROWS, *shape)), np.empty(shape, dtype=np.int8),
                         np.empty(shape, dtype=bool), np.empty(shape[0]))


@numba.njit(cache=True, inline="always")
def rotate(s: float, c: float, d: float) -> tuple[float, float]:
    """sin and cos of θ + d from those of θ, for the RK stages of (5.4): sin d, cos d by Taylor series
    for small d (truncation error below 1e-17, under float64 rounding), else by the library."""
    if abs(d) > _SMALL_ANGLE_RAD:
        sd, cd = math.sin(d), math.cos(d)
    else:
        d2 = d * d
        sd = d * (1.0 - d2 * (_S3 - d2 * (_S5 - d2 * _S7)))
        cd = 1.0 - d2 * (0.5 - d2 * (_C4 - d2 * (_C6 - d2 * _C8)))
    return s * cd + c * sd, c * cd - s * sd


@numba.njit(cache=True, inline="always")
def _transmission(knee: float, d: kp.DriveConstants) -> float:
    return kp.transmission_ratio(knee, d.alpha0, d.alpha1_per_rad, d.alpha2_per_rad2)


@numba.njit(cache=True, inline="always")
def _reflection(n: float, d: kp.DriveConstants) -> float:
    return kp.friction_reflection(n, d.friction_reflection_r0, d.friction_reflection_r1)


@numba.njit(cache=True, inline="always")
def _command(knee: float, n: float, t: float, extension: bool, law, onset: float, t_onset: float,
             switches: LawSwitches) -> float:
    """The unsaturated knee damping of the law that holds in this phase."""
    if not extension:
        if switches.flexion_at_motor:
            return kp.knee_from_motor_damping(law.flexion_damping_nms_rad, n)
        return law.flexion_damping_nms_rad
    if switches.extension_optimized:
        return kp.optimized_extension_damping(knee, onset, law.walking_speed_m_s, law.extension_delta_m_nms_rad_per_m_s)
    return kp.baseline_extension_damping(t - t_onset, law.baseline_terminal_damping_nms_rad, law.baseline_time_constant_s)


@numba.njit(cache=True, inline="always")
def _drive(th: float, om: float, thigh: float, thigh_vel: float, t: float, extension: bool, law, onset: float,
           t_onset: float, switches: LawSwitches, d: kp.DriveConstants) -> tuple[float, float, float, float, float, float]:
    """For shank state (θ_S, θ̇_S): knee angle and velocity, the law's command, the realised
    (saturated) damping, the current realising it and τ_K of (5.1)."""
    knee = thigh - th
    knee_vel = thigh_vel - om
    n = _transmission(knee, d)
    cmd = _command(knee, n, t, extension, law, onset, t_onset, switches)
    b = kp.saturate_knee_damping(cmd, n, d.winding_short_circuit_damping_nms_rad)
    current = kp.current_for_knee_damping(n, knee_vel, b, d.torque_constant_nm_per_a)
    tau = kp.damped_joint_torque(knee_vel, b, current, _reflection(n, d), d.viscous_friction_nms_rad, d.coulomb_friction_nm,
                                 d.friction_current_sensitivity_nm_per_a, d.sign_velocity_scale_rad_s)
    return knee, knee_vel, cmd, b, current, tau


@numba.njit(cache=True, inline="always")
def _current_torque(n: float, knee_vel: float, current: float, d: kp.DriveConstants) -> float:
    return kp.joint_torque(n, knee_vel, current, d.torque_constant_nm_per_a, _reflection(n, d), d.viscous_friction_nms_rad,
                           d.coulomb_friction_nm, d.friction_current_sensitivity_nm_per_a, d.sign_velocity_scale_rad_s)


@numba.njit(cache=True, inline="always")
def _accel(tau: float, s: float, c: float, ax: float, ay: float, leg: kp.LegConstants) -> float:
    return kp.shank_acceleration(tau, s, c, ax, ay, leg.inverse_inertia_per_kg_m2, leg.mass_com_distance_kg_m,
                                 leg.gravity_m_s2)


@numba.njit(cache=True, inline="always")
def _pwm_sample(knee: float, knee_vel: float, b: float, u: float, circuit: FloatArray, d: kp.DriveConstants,
                records: FloatArray, codes: npt.NDArray[np.int8], i: int, j: int) -> tuple[float, float, float, float]:
    """The PWM drive at a sample: the feedforward duty for z_DES = b/n² (`knee_drive.feedforward_sample`,
    held over the next step) -> (realised knee damping n²·|z|, current, τ_K of (5.1), u)."""
    n = _transmission(knee, d)
    u, current, z = knee_drive.feedforward_sample(kp.motor_from_knee_damping(b, n), n * knee_vel, u, circuit, records,
                                                  codes, i, j)
    return kp.knee_from_motor_damping(z, n), current, _current_torque(n, knee_vel, current, d), u


@numba.njit(cache=True, inline="always")
def _stage_torque(th: float, om: float, thigh: float, thigh_vel: float, t: float, extension: bool, law, onset: float,
                  t_onset: float, switches: LawSwitches, d: kp.DriveConstants, circuit: FloatArray | None,
                  u: float) -> float:  # pragma: no cover - compiled
    """τ_K at an RK stage: the ideal damper (`circuit` None) evaluates its law there; the PWM
    drive holds the sample's duty cycle u and realises the current `knee_drive.held_current`."""
    if circuit is None:
        return _drive(th, om, thigh, thigh_vel, t, extension, law, onset, t_onset, switches, d)[5]
    knee_vel = thigh_vel - om
    n = _transmission(thigh - th, d)
    return _current_torque(n, knee_vel, knee_drive.held_current(u, n * knee_vel, circuit), d)


@numba.njit(cache=True)
def swing_kernel(inputs: KernelInputs, laws: np.ndarray, switches: LawSwitches, d: kp.DriveConstants,
                 leg: kp.LegConstants, out: KernelOutputs, circuit: FloatArray | None, records: FloatArray | None,
                 codes: npt.NDArray[np.int8] | None) -> None:  # pragma: no cover - compiled
    """RK4 of (5.4) with τ_K of (5.1) over the grid, one set after another, filling `out`; with a PWM `circuit` also the
    feedforward's `records` and `codes` (`knee_drive.feedforward_sample`).  `laws` holds one
    `LAW_DTYPE` row per set."""
    t = inputs.t_s
    n_sets, n_steps = t.shape
    for i in range(n_sets):
        law = laws[i]
        thigh, thigh_vel = inputs.thigh_angle_rad[i], inputs.thigh_velocity_rad_s[i]
        ax, ay = inputs.knee_accel_x_m_s2[i], inputs.knee_accel_y_m_s2[i]
        th = thigh[0] - inputs.initial_knee_angle_rad[i]
        om = thigh_vel[0] - inputs.initial_knee_velocity_rad_s[i]
        dt = t[i, 1] - t[i, 0]
        half = 0.5 * dt
        ph = PHASE_SWING_FLEXION
        onset, t_on = 0.0, math.inf
        out.impact_velocity_rad_s[i] = math.nan
        u = knee_drive.DUTY_AT_START
        for j in range(n_steps):
            tj = t[i, j]
            ext = ph != PHASE_SWING_FLEXION
            th0, tv0, ax0, ay0 = thigh[j], thigh_vel[j], ax[j], ay[j]
            knee, knee_vel, cmd, b, current, tau = _drive(th, om, th0, tv0, tj, ext, law, onset, t_on, switches, d)
            out.phase[i, j], out.saturated[i, j] = ph, b != cmd
            if circuit is not None:
                b, current, tau, u = _pwm_sample(knee, knee_vel, b, u, circuit, d, records, codes, i, j)
            samples = out.samples
            samples[SHANK, i, j], samples[SHANK_VEL, i, j], samples[KNEE, i, j], samples[KNEE_VEL, i, j] = (
                th, om, knee, knee_vel)
            samples[COMMAND, i, j], samples[DAMPING, i, j], samples[CURRENT, i, j] = cmd, b, current
            if j == n_steps - 1:
                break
            th1, tv1, ax1, ay1 = thigh[j + 1], thigh_vel[j + 1], ax[j + 1], ay[j + 1]
            if ph == PHASE_AT_EXTENSION_STOP:  # locked at full extension: the shank moves with the thigh
                th, om = th1, tv1
                continue
            thm, tvm, axm, aym = 0.5 * (th0 + th1), 0.5 * (tv0 + tv1), 0.5 * (ax0 + ax1), 0.5 * (ay0 + ay1)
            s0, c0 = math.sin(th), math.cos(th)
            k1v = om
            k1a = _accel(tau, s0, c0, ax0, ay0, leg)
            k2v = om + half * k1a
            s, c = rotate(s0, c0, half * k1v)
            tau = _stage_torque(th + half * k1v, k2v, thm, tvm, tj + half, ext, law, onset, t_on, switches, d, circuit, u)
            k2a = _accel(tau, s, c, axm, aym, leg)
            k3v = om + half * k2a
            s, c = rotate(s0, c0, half * k2v)
            tau = _stage_torque(th + half * k2v, k3v, thm, tvm, tj + half, ext, law, onset, t_on, switches, d, circuit, u)
            k3a = _accel(tau, s, c, axm, aym, leg)
            k4v = om + dt * k3a
            s, c = rotate(s0, c0, dt * k3v)
            tau = _stage_torque(th + dt * k3v, k4v, th1, tv1, tj + dt, ext, law, onset, t_on, switches, d, circuit, u)
            k4a = _accel(tau, s, c, ax1, ay1, leg)
            th = th + dt / 6.0 * (k1v + 2.0 * (k2v + k3v) + k4v)
            om = om + dt / 6.0 * (k1a + 2.0 * (k2a + k3a) + k4a)
            # controller events, sampled at j + 1: peak flexion, baseline-extension onset, hard stop
            knee = th1 - th
            knee_vel = tv1 - om
            if ph == PHASE_SWING_FLEXION and knee_vel <= 0.0:  # peak flexion: (5.9)'s onset angle
                onset = kp.extension_onset_angle(knee, law.walking_speed_m_s, law.extension_delta0_rad,
                                                 law.extension_delta1_rad_per_m_s)
                ph = PHASE_SWING_EXTENSION
            if ph == PHASE_SWING_EXTENSION:
                if math.isinf(t_on) and knee <= law.baseline_onset_knee_angle_rad:
                    t_on = t[i, j + 1]
                if knee < 0.0:
                    out.impact_velocity_rad_s[i] = knee_vel
                    ph = PHASE_AT_EXTENSION_STOP
                    th, om = th1, tv1
