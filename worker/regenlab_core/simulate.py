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
(5.4) with `knee_torque_damped` under `control.saturate_knee_damping` of the law; the realised
damping and the current (`drive.current_for_knee_damping`, to rounding) are recorded from it at
every sample.  Tests hold the compiled laws, saturation and current to those numpy functions and
the trajectory to scipy's solve_ivp.

Drive model.  By default the motor is an ideal damper: the saturated command is realised
exactly.  With a `PwmDriveParams` (`drive_model=`) the motor is braked by passive PWM
(`pwm.knee_drive`, chapters 3–4): at each grid sample the saturated command becomes a duty
cycle by the feedforward inversion (3.17)–(3.19) of the averaged model (3.15), held until the
next sample, and the RK stages see the average current (3.11)/(3.12) it produces at their own
motor speed.  The power into the supply (3.24) gives E_supply per phase beside (5.3).  The
kernel is compiled separately for each case (its `circuit` is None for the ideal damper), so
the ideal damper's results and speed are those of a kernel without the PWM drive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams, DeviceProfile, DriveParams, LegParams, PwmDriveParams

from . import control
from . import drive as drive_model
from .energy import PowerIntegrals, power_integrals
from .errors import ParameterError
from .leg import STANDARD_GRAVITY_M_S2
from .pwm import knee_drive
from .reference_gait import ReferenceStride, reference_stride

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

SMOOTH_COULOMB_VELOCITY_RAD_S = 5e-3
PHASE_SWING_FLEXION = 0
PHASE_SWING_EXTENSION = 1
PHASE_AT_EXTENSION_STOP = 2


@dataclass(frozen=True)
class SwingInputs:
    """Exogenous signals, toe-off to heel strike: arrays (n_steps,) shared or (n_sets, n_steps);
    initial conditions and walking speed: scalars or (n_sets,)."""

    t_s: FloatArray
    thigh_angle_rad: FloatArray
    thigh_velocity_rad_s: FloatArray
    knee_accel_x_m_s2: FloatArray
    knee_accel_y_m_s2: FloatArray
    initial_knee_angle_rad: FloatArray | float
    initial_knee_velocity_rad_s: FloatArray | float
    walking_speed_m_s: FloatArray | float

    @classmethod
    def from_reference(cls, ref: ReferenceStride) -> "SwingInputs":
        """The swing of a reference stride: from toe-off to the stride end."""
        i = ref.toe_off_index
        return cls(
            t_s=ref.t_s[i:],
            thigh_angle_rad=ref.thigh_angle_rad[i:],
            thigh_velocity_rad_s=ref.thigh_velocity_rad_s[i:],
            knee_accel_x_m_s2=ref.knee_accel_x_m_s2[i:],
            knee_accel_y_m_s2=ref.knee_accel_y_m_s2[i:],
            initial_knee_angle_rad=float(ref.knee_angle_rad[i]),
            initial_knee_velocity_rad_s=float(ref.knee_velocity_rad_s[i]),
            walking_speed_m_s=ref.walking_speed_m_s,
        )

    @classmethod
    def stack(cls, swings: Sequence["SwingInputs"], n_steps: int | None = None) -> "SwingInputs":
        """One batch from single swings, each resampled (linearly) to `n_steps` uniform samples
        over its own duration (default: the longest swing's sample count)."""
        n = n_steps or max(np.asarray(s.t_s).shape[-1] for s in swings)
        rows: dict[str, list[FloatArray]] = {name: [] for name in _SIGNALS}
        for s in swings:
            t = np.asarray(s.t_s, dtype=np.float64)
            grid = np.linspace(t[0], t[-1], n)
            rows["t_s"].append(grid)
            for name in _SIGNALS[1:]:
                rows[name].append(np.interp(grid, t, np.asarray(getattr(s, name), dtype=np.float64)))
        scalars = {
            name: np.array([float(getattr(s, name)) for s in swings])
            for name in ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")
        }
        return cls(**{name: np.vstack(v) for name, v in rows.items()}, **scalars)


_SIGNALS = ("t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")


@dataclass(frozen=True)
class SwingResult:
    """Simulated swings; sample arrays (n_sets, n_steps), per-set arrays (n_sets,)."""

    configuration: str
    t_s: FloatArray
    thigh_angle_rad: FloatArray
    knee_angle_rad: FloatArray
    knee_velocity_rad_s: FloatArray
    shank_angle_rad: FloatArray
    shank_velocity_rad_s: FloatArray
    motor_current_a: FloatArray
    knee_damping_nms_rad: FloatArray  # realised: the saturated command, or n²·|z(u, ω)| with a PWM drive
    commanded_damping_nms_rad: FloatArray  # law output before saturation
    saturated: BoolArray
    phase: npt.NDArray[np.int8]  # PHASE_SWING_FLEXION / _EXTENSION / _AT_EXTENSION_STOP
    peak_index: IntArray
    peak_flexion_rad: FloatArray
    t_peak_s: FloatArray
    reached_peak: BoolArray
    reached_stop: BoolArray
    terminal_knee_velocity_rad_s: FloatArray
    n_saturated: IntArray
    swing_flexion: PowerIntegrals
    swing_extension: PowerIntegrals
    swing: PowerIntegrals  # sum of the two phases
    drive_model: PwmDriveParams | None = None  # None: the ideal damper
    pwm: knee_drive.PwmSwingRecord | None = None  # what the PWM drive did, with a drive model

    @property
    def n_sets(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def regeneration_efficiency(self) -> FloatArray:
        """E_E / E_K over the whole swing (both negative when regenerating)."""
        return np.asarray(self.swing.electrical_j) / np.asarray(self.swing.joint_mech_j)


def smooth_sign(velocity: npt.ArrayLike, scale: float) -> FloatArray:
    """tanh(v/scale), or the exact sgn(v) when scale == 0."""
    v = np.asarray(velocity, dtype=np.float64)
    return np.sign(v) if scale == 0.0 else np.tanh(v / scale)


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
    v = np.asarray(knee_velocity_rad_s, dtype=np.float64)
    b = np.asarray(knee_damping_nms_rad, dtype=np.float64)
    n = drive_model.transmission_ratio(knee_angle_rad, drive) if transmission is None else transmission
    nk = n * drive.torque_constant_nm_per_a
    coulomb = drive.coulomb_friction_nm + drive.friction_current_sensitivity_nm_per_a * np.abs(b * v / nk)
    return -(b + drive.viscous_friction_nms_rad) * v - coulomb * smooth_sign(v, coulomb_velocity_scale_rad_s)


@dataclass(frozen=True)
class _Batch:
    t: FloatArray
    thigh: FloatArray
    thigh_vel: FloatArray
    ax: FloatArray
    ay: FloatArray
    knee0: FloatArray
    knee_vel0: FloatArray
    speed: FloatArray
    params: object


def _batch(inputs: SwingInputs, params: ControllerParams | Sequence[ControllerParams]) -> _Batch:
    arrays = [np.atleast_2d(np.asarray(getattr(inputs, name), dtype=np.float64)) for name in _SIGNALS]
    scalars = [
        np.atleast_1d(np.asarray(getattr(inputs, name), dtype=np.float64))
        for name in ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")
    ]
    param_list = [params] if isinstance(params, ControllerParams) else list(params)
    n_sets = max([a.shape[0] for a in arrays] + [s.shape[0] for s in scalars] + [len(param_list)])
    n_steps = arrays[0].shape[1]
    if n_steps < 2:
        raise ParameterError("t_s", "a swing needs at least two samples")
    try:
        arrays = [np.broadcast_to(a, (n_sets, n_steps)) for a in arrays]
        scalars = [np.broadcast_to(s, (n_sets,)) for s in scalars]
    except ValueError:
        raise ParameterError("inputs", f"signal shapes do not broadcast to ({n_sets}, {n_steps})") from None
    if len(param_list) not in (1, n_sets):
        raise ParameterError("params", f"{len(param_list)} parameter sets for a batch of {n_sets}")
    stacked = control.stack_params(param_list * (n_sets if len(param_list) == 1 else 1))
    t = arrays[0]
    dt = t[:, 1] - t[:, 0]
    if np.any(dt <= 0) or not _uniform(t, dt):
        raise ParameterError("t_s", "time must be a strictly increasing uniform grid in every row")
    return _Batch(t, *arrays[1:], *scalars, params=stacked)


@numba.njit(cache=True)
def _uniform(t: FloatArray, dt: FloatArray) -> bool:  # pragma: no cover - compiled
    """Every interval of row i within 1e-9 s + 1e-6·dt[i] of dt[i]."""
    for i in range(t.shape[0]):
        tol = 1e-9 + 1e-6 * dt[i]
        for j in range(t.shape[1] - 1):
            if abs((t[i, j + 1] - t[i, j]) - dt[i]) > tol:
                return False
    return True


# Stage angle offsets h·θ̇_S stay far below this on any sensible grid; beyond it sin/cos are called.
_SMALL_ANGLE_RAD = 0.05
# tanh(x) rounds to exactly ±1 in float64 for |x| >= 19.1.
_TANH_SATURATED = 20.0
_S3, _S5, _S7 = 1.0 / 6.0, 1.0 / 120.0, 1.0 / 5040.0
_C4, _C6, _C8 = 1.0 / 24.0, 1.0 / 720.0, 1.0 / 40320.0


@numba.njit(cache=True, inline="always")
def _rotate(s: float, c: float, d: float) -> tuple[float, float]:
    """sin and cos of θ + d from those of θ: sin d, cos d by Taylor series for small d (truncation
    error below 1e-17, under float64 rounding), else by the library."""
    if abs(d) > _SMALL_ANGLE_RAD:
        sd, cd = math.sin(d), math.cos(d)
    else:
        d2 = d * d
        sd = d * (1.0 - d2 * (_S3 - d2 * (_S5 - d2 * _S7)))
        cd = 1.0 - d2 * (0.5 - d2 * (_C4 - d2 * (_C6 - d2 * _C8)))
    return s * cd + c * sd, c * cd - s * sd


@numba.njit(cache=True, inline="always")
def _sign(v: float, scale: float) -> float:
    """`smooth_sign` of one value."""
    if scale == 0.0:
        return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    x = v / scale
    if x >= _TANH_SATURATED:
        return 1.0
    if x <= -_TANH_SATURATED:
        return -1.0
    return math.tanh(x)


@numba.njit(cache=True, inline="always")
def _command(knee: float, n_sq: float, t: float, extension: bool, laws: FloatArray, i: int, ext_gain: float,
             ext_onset: float, t_onset: float, flex_motor: bool, ext_optimized: bool) -> float:
    """Unsaturated knee damping of set i's law in its phase; laws[i] = (flexion coefficient, δ1·w,
    δ0, δ_M·w, baseline onset angle, baseline terminal damping, baseline time constant)."""
    if not extension:
        return laws[i, 0] * n_sq if flex_motor else laws[i, 0]  # (5.8) motor damping held, or (5.7)
    if ext_optimized:
        return ext_gain * max(ext_onset - knee, 0.0)  # (5.9)
    if math.isinf(t_onset):
        return 0.0
    return laws[i, 5] * -math.expm1(-max(t - t_onset, 0.0) / laws[i, 6])  # baseline rise after its onset


@numba.njit(cache=True, inline="always")
def _transmission(knee: float, m: FloatArray) -> float:
    """n(θ_K) of (5.2) from `m` = (α0, α1, α2, ...)."""
    return (m[2] * knee + m[1]) * knee + m[0]


@numba.njit(cache=True, inline="always")
def _drive(th: float, om: float, thigh: float, thigh_vel: float, t: float, extension: bool, laws: FloatArray, i: int,
           ext_gain: float, ext_onset: float, t_onset: float, flex_motor: bool, ext_optimized: bool,
           m: FloatArray) -> tuple[float, float, float, float, float, float]:
    """Knee angle and velocity, the law's command, the realised (saturated) damping, the current
    realising it and the knee torque τ_K of (5.1) (`knee_torque_damped`), for shank state (θ_S, θ̇_S).
    `m` = (α0, α1, α2, k²/R, b_v, τ_C, β, k, 1/I, m·l/I, g, v_c)."""
    knee = thigh - th
    knee_vel = thigh_vel - om
    n = _transmission(knee, m)
    n_sq = n * n
    cmd = _command(knee, n_sq, t, extension, laws, i, ext_gain, ext_onset, t_onset, flex_motor, ext_optimized)
    b = min(max(cmd, 0.0), m[3] * n_sq)  # 0 <= b <= (k·n)²/R
    ratio = b * knee_vel * (1.0 / (n * m[7]))  # −i, 1/(n·k) off the velocity chain
    tau = -(b + m[4]) * knee_vel - (m[5] + m[6] * abs(ratio)) * _sign(knee_vel, m[11])
    return knee, knee_vel, cmd, b, -ratio, tau


@numba.njit(cache=True, inline="always")
def _accel(tau: float, s: float, c: float, ax: float, ay: float, m: FloatArray) -> float:
    """θ̈_S of (5.4) from τ_K and sin θ_S, cos θ_S."""
    return -(tau * m[8]) - m[9] * (ax * c + (ay + m[10]) * s)


@numba.njit(cache=True, inline="always")
def _current_torque(n: float, knee_vel: float, current: float, m: FloatArray) -> float:
    """τ_K of (5.1) for a motor current i: n·k·i − b_v·θ̇_K − (τ_C + β|i|)·sgn θ̇_K (smoothed sign)."""
    return n * m[7] * current - m[4] * knee_vel - (m[5] + m[6] * abs(current)) * _sign(knee_vel, m[11])


@numba.njit(cache=True, inline="always")
def _pwm_sample(knee: float, knee_vel: float, b: float, u: float, c: FloatArray, m: FloatArray, records: FloatArray,
                codes: npt.NDArray[np.int8], i: int, j: int) -> tuple[float, float, float, float]:
    """The PWM drive at a sample: the feedforward duty for z_DES = b/n² (`knee_drive.feedforward_sample`,
    held over the next step) -> (realised knee damping n²·|z|, current, τ_K of (5.1), u)."""
    n = _transmission(knee, m)
    u, current, z = knee_drive.feedforward_sample(b / (n * n), n * knee_vel, u, c, records, codes, i, j)
    return n * n * z, current, _current_torque(n, knee_vel, current, m), u


@numba.njit(cache=True, inline="always")
def _stage_torque(th: float, om: float, thigh: float, thigh_vel: float, t: float, extension: bool, laws: FloatArray,
                  i: int, ext_gain: float, ext_onset: float, t_onset: float, flex_motor: bool, ext_optimized: bool,
                  m: FloatArray, c: FloatArray | None, u: float) -> float:  # pragma: no cover - compiled
    """τ_K at an RK stage: the ideal damper (`c` None) evaluates its law there (`_drive`); the PWM
    drive holds the sample's duty cycle u and realises the current `knee_drive.held_current`.
    `c is None` is decided when numba compiles, so each case gets its own machine code."""
    if c is None:
        return _drive(th, om, thigh, thigh_vel, t, extension, laws, i, ext_gain, ext_onset, t_onset, flex_motor,
                      ext_optimized, m)[5]
    knee_vel = thigh_vel - om
    n = _transmission(thigh - th, m)
    return _current_torque(n, knee_vel, knee_drive.held_current(u, n * knee_vel, c), m)


# Rows of the kernel's sample output.
_SHANK, _SHANK_VEL, _KNEE, _KNEE_VEL, _COMMAND, _DAMPING, _CURRENT = range(7)


@numba.njit(cache=True)
def _swing_kernel(t, thigh, thigh_vel, ax, ay, knee0, knee_vel0, laws, flex_motor, ext_optimized, m, circuit,
                  out, phase, saturated, impact, records, codes):  # pragma: no cover - compiled
    """RK4 over the grid, one set after another.  Fills out[_SHANK.._CURRENT] (set, sample), the
    phase and saturation at every sample, and the impact velocity (NaN without a hard stop).
    `circuit` None runs the ideal damper; `knee_drive.circuit_array` selects the PWM drive, which
    also fills `records` and `codes` (`knee_drive.feedforward_sample`).  None branches are pruned
    at compile time: the ideal damper's machine code has no PWM in it."""
    n_sets, n_steps = t.shape
    for i in range(n_sets):
        th = thigh[i, 0] - knee0[i]
        om = thigh_vel[i, 0] - knee_vel0[i]
        dt = t[i, 1] - t[i, 0]
        half = 0.5 * dt
        ph = PHASE_SWING_FLEXION
        gain, onset, t_on = 0.0, 0.0, math.inf
        impact[i] = math.nan
        u = knee_drive.DUTY_AT_START
        for j in range(n_steps):
            tj = t[i, j]
            ext = ph != PHASE_SWING_FLEXION
            th0, tv0, ax0, ay0 = thigh[i, j], thigh_vel[i, j], ax[i, j], ay[i, j]
            knee, knee_vel, cmd, b, current, tau = _drive(th, om, th0, tv0, tj, ext, laws, i, gain, onset, t_on, flex_motor,
                                                          ext_optimized, m)
            phase[i, j], saturated[i, j] = ph, b != cmd
            if circuit is not None:
                b, current, tau, u = _pwm_sample(knee, knee_vel, b, u, circuit, m, records, codes, i, j)
            out[_SHANK, i, j], out[_SHANK_VEL, i, j], out[_KNEE, i, j], out[_KNEE_VEL, i, j] = th, om, knee, knee_vel
            out[_COMMAND, i, j], out[_DAMPING, i, j], out[_CURRENT, i, j] = cmd, b, current
            if j == n_steps - 1:
                break
            th1, tv1, ax1, ay1 = thigh[i, j + 1], thigh_vel[i, j + 1], ax[i, j + 1], ay[i, j + 1]
            if ph == PHASE_AT_EXTENSION_STOP:  # locked at full extension: the shank moves with the thigh
                th, om = th1, tv1
                continue
            thm, tvm, axm, aym = 0.5 * (th0 + th1), 0.5 * (tv0 + tv1), 0.5 * (ax0 + ax1), 0.5 * (ay0 + ay1)
            s0, c0 = math.sin(th), math.cos(th)
            k1v = om
            k1a = _accel(tau, s0, c0, ax0, ay0, m)
            k2v = om + half * k1a
            s, c = _rotate(s0, c0, half * k1v)
            tau = _stage_torque(th + half * k1v, k2v, thm, tvm, tj + half, ext, laws, i, gain, onset, t_on, flex_motor,
                                ext_optimized, m, circuit, u)
            k2a = _accel(tau, s, c, axm, aym, m)
            k3v = om + half * k2a
            s, c = _rotate(s0, c0, half * k2v)
            tau = _stage_torque(th + half * k2v, k3v, thm, tvm, tj + half, ext, laws, i, gain, onset, t_on, flex_motor,
                                ext_optimized, m, circuit, u)
            k3a = _accel(tau, s, c, axm, aym, m)
            k4v = om + dt * k3a
            s, c = _rotate(s0, c0, dt * k3v)
            tau = _stage_torque(th + dt * k3v, k4v, th1, tv1, tj + dt, ext, laws, i, gain, onset, t_on, flex_motor,
                                ext_optimized, m, circuit, u)
            k4a = _accel(tau, s, c, ax1, ay1, m)
            th = th + dt / 6.0 * (k1v + 2.0 * (k2v + k3v) + k4v)
            om = om + dt / 6.0 * (k1a + 2.0 * (k2a + k3a) + k4a)
            # controller events, sampled at j + 1: peak flexion, baseline-extension onset, hard stop
            knee = th1 - th
            knee_vel = tv1 - om
            peak = ph == PHASE_SWING_FLEXION and knee_vel <= 0.0
            if peak:  # (5.9) per-set constants: b = δ_M·w/θ_on·max(θ_on − θ_K, 0)
                onset = (knee - laws[i, 1]) - laws[i, 2]
                gain = laws[i, 3] / onset if onset > 0.0 else 0.0
            if peak or ph == PHASE_SWING_EXTENSION:
                ph = PHASE_SWING_EXTENSION
                if math.isinf(t_on) and knee <= laws[i, 4]:
                    t_on = t[i, j + 1]
                if knee < 0.0:
                    impact[i] = knee_vel
                    ph = PHASE_AT_EXTENSION_STOP
                    th, om = th1, tv1


_ENERGY_FIELDS = ("joint_mech_j", "motor_mech_j", "electrical_j")
# Sets post-processed together: small enough that the temporaries stay in cache.
_CHUNK = 128


def _phase_integrals(t: FloatArray, knee: FloatArray, knee_vel: FloatArray, current: FloatArray, t_peak: FloatArray,
                     drive: DriveParams, supply_power_w: FloatArray | None = None) -> FloatArray:
    """power_integrals over [toe-off, peak] and [peak, heel strike] in one call: time clipped to
    each window (axis 0) makes every interval outside it weigh zero.  With `supply_power_w`, the
    energy into the supply −∫P dt of (3.24) by the same rule is a fourth field.  -> (window, field, set)"""
    windows = np.stack([np.minimum(t, t_peak[:, None]), np.maximum(t, t_peak[:, None])])
    both = power_integrals(windows, knee, knee_vel, current, drive)
    fields = [np.asarray(getattr(both, f)) for f in _ENERGY_FIELDS]
    if supply_power_w is not None:
        fields.append(-np.trapezoid(supply_power_w, windows, axis=-1))
    return np.stack(fields, axis=1)


def _law_table(config: control.ControllerConfiguration, batch: _Batch, drive: DriveParams) -> FloatArray:
    """The kernel's per-set law constants (see `_command`)."""
    p, w = batch.params, batch.speed
    if config.swing_flexion == "baseline":
        flex = control.baseline_flexion_damping_knee(w, p)  # (5.7), at the knee
    else:
        flex = control.optimized_swing_flexion_damping_motor(batch.knee0, w, p, drive)  # (5.8), at the motor
    return np.column_stack([
        flex, p.extension_delta1_rad_per_m_s * w, p.extension_delta0_rad, p.extension_delta_m_nms_rad_per_m_s * w,
        p.baseline_extension_onset_knee_angle_rad, p.baseline_extension_terminal_damping_nms_rad,
        p.baseline_extension_time_constant_s,
    ])


def _model_array(drive: DriveParams, leg: LegParams, coulomb_velocity_scale_rad_s: float) -> FloatArray:
    """The kernel's `m` (see `_drive`)."""
    return np.array([
        drive.transmission_alpha0, drive.transmission_alpha1_per_rad, drive.transmission_alpha2_per_rad2,
        drive_model.short_circuit_damping_motor(drive), drive.viscous_friction_nms_rad, drive.coulomb_friction_nm,
        drive.friction_current_sensitivity_nm_per_a, drive.torque_constant_nm_per_a, 1.0 / leg.inertia_about_knee_kg_m2,
        leg.shank_foot_mass_kg * leg.com_distance_m / leg.inertia_about_knee_kg_m2, STANDARD_GRAVITY_M_S2,
        coulomb_velocity_scale_rad_s,
    ], dtype=np.float64)


def simulate_swing(
    inputs: SwingInputs,
    configuration: str,
    device: DeviceProfile,
    params: ControllerParams | Sequence[ControllerParams] = ControllerParams(),
    *,
    coulomb_velocity_scale_rad_s: float = SMOOTH_COULOMB_VELOCITY_RAD_S,
    drive_model: PwmDriveParams | None = None,
) -> SwingResult:
    """Simulate swing flexion and extension for a batch of strides / parameter sets.

    `drive_model` None realises the saturated command exactly (ideal damper, i of
    `drive.current_for_knee_damping`); a `PwmDriveParams` brakes the motor by passive PWM
    (`pwm.knee_drive`: feedforward (3.17)-(3.19) at each sample, duty held, averaged current
    (3.11)/(3.12) in (5.1), supply power (3.24)), with the set's motor k, R_W in place of the
    device's (`knee_drive.knee_drive_params`)."""
    config = control.configuration(configuration)
    batch = _batch(inputs, params)
    drive = device.drive if drive_model is None else knee_drive.knee_drive_params(device.drive, drive_model)
    laws = _law_table(config, batch, drive)
    model = _model_array(drive, device.leg, coulomb_velocity_scale_rad_s)
    shape = batch.t.shape
    out = np.empty((7, *shape))
    phase = np.empty(shape, dtype=np.int8)
    saturated = np.empty(shape, dtype=bool)
    impact = np.empty(shape[0])
    circuit = None if drive_model is None else knee_drive.circuit_array(drive_model)
    records, codes = (None, None) if drive_model is None else knee_drive.sample_arrays(shape)
    _swing_kernel(batch.t, batch.thigh, batch.thigh_vel, batch.ax, batch.ay, batch.knee0, batch.knee_vel0, laws,
                  config.swing_flexion == "optimized", config.swing_extension == "optimized", model, circuit, out, phase,
                  saturated, impact, records, codes)
    knee, knee_vel, current = out[_KNEE], out[_KNEE_VEL], out[_CURRENT]
    extended = phase != PHASE_SWING_FLEXION
    reached_peak = extended.any(axis=1)
    peak_index = np.where(reached_peak, np.argmax(extended, axis=1), shape[1] - 1)
    rows = np.arange(shape[0])
    t_peak = batch.t[rows, peak_index]
    reached_stop = ~np.isnan(impact)
    supply_power = None if records is None else records[knee_drive.SUPPLY_POWER]
    energies = np.empty((2, len(_ENERGY_FIELDS) + (supply_power is not None), shape[0]))
    for start in range(0, shape[0], _CHUNK):
        c = slice(start, start + _CHUNK)
        energies[:, :, c] = _phase_integrals(batch.t[c], knee[c], knee_vel[c], current[c], t_peak[c], drive,
                                             None if supply_power is None else supply_power[c])
    flexion, extension = (PowerIntegrals(*energies[k, :3]) for k in range(2))
    total = PowerIntegrals(*(energies[0, :3] + energies[1, :3]))
    pwm = None if codes is None else knee_drive.swing_record(drive_model, records, codes, energies[:, 3], energies[:, 2])
    return SwingResult(
        configuration=config.label,
        t_s=batch.t,
        thigh_angle_rad=batch.thigh,
        knee_angle_rad=knee,
        knee_velocity_rad_s=knee_vel,
        shank_angle_rad=out[_SHANK],
        shank_velocity_rad_s=out[_SHANK_VEL],
        motor_current_a=current,
        knee_damping_nms_rad=out[_DAMPING],
        commanded_damping_nms_rad=out[_COMMAND],
        saturated=saturated,
        phase=phase,
        peak_index=peak_index,
        peak_flexion_rad=knee[rows, peak_index],
        t_peak_s=t_peak,
        reached_peak=reached_peak,
        reached_stop=reached_stop,
        terminal_knee_velocity_rad_s=np.where(reached_stop, impact, knee_vel[:, -1]),
        n_saturated=saturated.sum(axis=1),
        swing_flexion=flexion,
        swing_extension=extension,
        swing=total,
        drive_model=drive_model,
        pwm=pwm,
    )


def simulate_swing_reference(
    walking_speed_m_s: float,
    configuration: str,
    device: DeviceProfile | None = None,
    params: ControllerParams = ControllerParams(),
    *,
    sample_rate_hz: float = 1000.0,
    drive_model: PwmDriveParams | None = None,
) -> SwingResult:
    """One swing of the reference gait at a walking speed (a batch of one), with the ideal
    damper or a PWM `drive_model` (see `simulate_swing`)."""
    ref = reference_stride(walking_speed_m_s, sample_rate_hz=sample_rate_hz)
    return simulate_swing(SwingInputs.from_reference(ref), configuration, device or DeviceProfile(), params,
                          drive_model=drive_model)
