"""Vectorised swing-phase simulator: leg (5.4), drive (5.1)-(5.3) and the control laws of `control`.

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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams, DeviceProfile, DriveParams, LegParams

from . import control
from . import drive as drive_model
from .energy import PowerIntegrals, power_integrals
from .errors import ParameterError
from .leg import STANDARD_GRAVITY_M_S2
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
    knee_damping_nms_rad: FloatArray  # realised (saturated) command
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
    return -(b + drive.viscous_friction_nms_per_rad) * v - coulomb * smooth_sign(v, coulomb_velocity_scale_rad_s)


@dataclass(frozen=True)
class _Batch:
    t: FloatArray
    dt: FloatArray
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
    if np.any(dt <= 0) or np.any(np.abs(np.diff(t, axis=1) - dt[:, None]) > 1e-9 + 1e-6 * dt[:, None]):
        raise ParameterError("t_s", "time must be a strictly increasing uniform grid in every row")
    return _Batch(t, dt, *arrays[1:], *scalars, params=stacked)


class _Laws:
    """The swing laws of one configuration, evaluated per sample for every set at once."""

    def __init__(self, config: control.ControllerConfiguration, batch: _Batch, drive: DriveParams) -> None:
        self.config, self.drive, self.p, self.speed = config, drive, batch.params, batch.speed
        if config.swing_flexion == "baseline":
            self.flex_coeff = control.baseline_flexion_damping_knee(batch.speed, batch.params)  # (5.7)
        else:
            self.flex_coeff = control.optimized_swing_flexion_damping_motor(batch.knee0, batch.speed, batch.params, drive)  # (5.8)
        self.ext_gain = np.zeros_like(batch.speed)
        self.ext_onset = np.zeros_like(batch.speed)
        self.t_onset = np.full_like(batch.speed, np.inf)

    def at_peak(self, mask: BoolArray, peak_rad: FloatArray) -> None:
        """(5.9) per-set constants: b = δ_M·w/θ_on·max(θ_on − θ_K, 0)."""
        onset = control.extension_onset_angle_rad(peak_rad, self.speed, self.p)
        gain = np.where(onset > 0, self.p.extension_delta_m_nms_per_rad_per_m_s * self.speed / np.where(onset > 0, onset, 1.0), 0.0)
        self.ext_onset = np.where(mask, onset, self.ext_onset)
        self.ext_gain = np.where(mask, gain, self.ext_gain)

    def damping(self, knee: FloatArray, n_sq: FloatArray, t: FloatArray, extension: BoolArray) -> FloatArray:
        """Unsaturated knee damping command."""
        flex = self.flex_coeff if self.config.swing_flexion == "baseline" else self.flex_coeff * n_sq
        if self.config.swing_extension == "optimized":
            ext = self.ext_gain * np.maximum(self.ext_onset - knee, 0.0)
        else:
            ext = control.baseline_swing_extension_damping_knee(t - self.t_onset, self.p)
        return np.where(extension, ext, flex)


def _transpose(batch: _Batch) -> dict[str, FloatArray]:
    """Time-major contiguous copies of the inputs (one row per grid sample)."""
    out = {name: np.ascontiguousarray(getattr(batch, name).T) for name in ("thigh", "thigh_vel", "ax", "ay")}
    out["t"] = np.ascontiguousarray(batch.t.T)
    return out


def _sincos(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    return np.sin(theta), np.cos(theta)


def _integrate(batch: _Batch, laws: _Laws, device: DeviceProfile, v_c: float) -> tuple[FloatArray, FloatArray, npt.NDArray[np.int8], FloatArray]:
    """RK4 over the grid; returns time-major shank angle, velocity, phase and impact velocity."""
    drive, leg = device.drive, device.leg
    x = _transpose(batch)
    n_steps, n_sets = x["t"].shape
    a0, a1, a2 = drive.transmission_alpha0, drive.transmission_alpha1_per_rad, drive.transmission_alpha2_per_rad2
    b_sc = drive_model.short_circuit_damping_motor(drive)
    onset_bas = batch.params.baseline_extension_onset_knee_angle_rad
    theta = np.empty((n_steps, n_sets))
    omega = np.empty((n_steps, n_sets))
    phase = np.zeros((n_steps, n_sets), dtype=np.int8)
    theta[0] = batch.thigh[:, 0] - batch.knee0
    omega[0] = batch.thigh_vel[:, 0] - batch.knee_vel0
    impact = np.full(n_sets, np.nan)
    ext = np.zeros(n_sets, dtype=bool)
    dt, half = batch.dt, 0.5 * batch.dt

    ml_over_i = leg.shank_foot_mass_kg * leg.com_distance_m / leg.inertia_about_knee_kg_m2
    inv_i = 1.0 / leg.inertia_about_knee_kg_m2
    g = STANDARD_GRAVITY_M_S2

    def rhs(th: FloatArray, om: FloatArray, sin_th: FloatArray, cos_th: FloatArray, ex: tuple[FloatArray, ...], t: FloatArray) -> FloatArray:
        """(5.4) with τ_K of (5.1), the current realising the saturated law's damping."""
        thigh, thigh_vel, ax, ay = ex
        knee = thigh - th
        knee_vel = thigh_vel - om
        n = (a2 * knee + a1) * knee + a0
        n_sq = n * n
        b = np.minimum(np.maximum(laws.damping(knee, n_sq, t, ext), 0.0), b_sc * n_sq)
        tau = knee_torque_damped(knee_vel, b, knee, drive, v_c, n)
        return -(tau * inv_i) - ml_over_i * (ax * cos_th + (ay + g) * sin_th)

    for k in range(n_steps - 1):
        th, om, t = theta[k], omega[k], x["t"][k]
        ex0 = (x["thigh"][k], x["thigh_vel"][k], x["ax"][k], x["ay"][k])
        ex1 = (x["thigh"][k + 1], x["thigh_vel"][k + 1], x["ax"][k + 1], x["ay"][k + 1])
        exm = tuple(0.5 * (a + b) for a, b in zip(ex0, ex1))
        k1v, k1a = om, rhs(th, om, *_sincos(th), ex0, t)
        k2v = om + half * k1a
        k2a = rhs(th + half * k1v, k2v, *_sincos(th + half * k1v), exm, t + half)
        k3v = om + half * k2a
        k3a = rhs(th + half * k2v, k3v, *_sincos(th + half * k2v), exm, t + half)
        k4v = om + dt * k3a
        k4a = rhs(th + dt * k3v, k4v, *_sincos(th + dt * k3v), ex1, t + dt)
        theta[k + 1] = th + dt / 6.0 * (k1v + 2.0 * (k2v + k3v) + k4v)
        omega[k + 1] = om + dt / 6.0 * (k1a + 2.0 * (k2a + k3a) + k4a)
        _events(k + 1, theta, omega, phase, x, laws, onset_bas, impact)
        ext = phase[k + 1] != PHASE_SWING_FLEXION
    return theta, omega, phase, impact


def _events(j: int, theta: FloatArray, omega: FloatArray, phase: npt.NDArray[np.int8], x: dict[str, FloatArray],
            laws: _Laws, onset_bas: FloatArray, impact: FloatArray) -> None:
    """Peak flexion, baseline-extension onset and the extension hard stop at sample j."""
    knee = x["thigh"][j] - theta[j]
    knee_vel = x["thigh_vel"][j] - omega[j]
    prev = phase[j - 1]
    peak = (prev == PHASE_SWING_FLEXION) & (knee_vel <= 0.0)
    if peak.any():
        laws.at_peak(peak, knee)
    extending = (prev == PHASE_SWING_EXTENSION) | peak
    started = extending & np.isinf(laws.t_onset) & (knee <= onset_bas)
    laws.t_onset = np.where(started, x["t"][j], laws.t_onset)
    hit = extending & (knee < 0.0)
    impact[hit] = knee_vel[hit]
    stopped = hit | (prev == PHASE_AT_EXTENSION_STOP)
    phase[j] = np.where(stopped, PHASE_AT_EXTENSION_STOP, np.where(extending, PHASE_SWING_EXTENSION, PHASE_SWING_FLEXION))
    if stopped.any():
        theta[j] = np.where(stopped, x["thigh"][j], theta[j])
        omega[j] = np.where(stopped, x["thigh_vel"][j], omega[j])


def _phase_integrals(batch: _Batch, knee: FloatArray, knee_vel: FloatArray, current: FloatArray, t_peak: FloatArray,
                     drive: DriveParams) -> tuple[PowerIntegrals, PowerIntegrals]:
    """power_integrals over [toe-off, peak] and [peak, heel strike] in one call: time clipped to
    each window (axis 0) makes every interval outside it weigh zero."""
    t = np.stack([np.minimum(batch.t, t_peak[:, None]), np.maximum(batch.t, t_peak[:, None])])
    both = power_integrals(t, knee, knee_vel, current, drive)
    fields = ("joint_mech_j", "motor_mech_j", "electrical_j")
    split = [np.asarray(getattr(both, f)) for f in fields]
    return PowerIntegrals(*(a[0] for a in split)), PowerIntegrals(*(a[1] for a in split))


def simulate_swing(
    inputs: SwingInputs,
    configuration: str,
    device: DeviceProfile,
    params: ControllerParams | Sequence[ControllerParams] = ControllerParams(),
    *,
    coulomb_velocity_scale_rad_s: float = SMOOTH_COULOMB_VELOCITY_RAD_S,
) -> SwingResult:
    """Simulate swing flexion and extension for a batch of strides / parameter sets."""
    config = control.configuration(configuration)
    batch = _batch(inputs, params)
    laws = _Laws(config, batch, device.drive)
    theta_t, omega_t, phase_t, impact = _integrate(batch, laws, device, coulomb_velocity_scale_rad_s)
    shank, shank_vel, phase = theta_t.T, omega_t.T, phase_t.T
    knee = batch.thigh - shank
    knee_vel = batch.thigh_vel - shank_vel
    drive = device.drive
    extension = phase != PHASE_SWING_FLEXION
    n_sq = drive_model.transmission_ratio(knee, drive) ** 2
    commanded = laws.damping(knee.T, n_sq.T, batch.t.T, extension.T).T  # time-major: per-set constants broadcast
    limited = control.saturate_knee_damping(commanded, knee, drive)
    current = drive_model.current_for_knee_damping(knee, knee_vel, limited.knee_damping_nms_rad, drive)
    reached_peak = extension.any(axis=1)
    peak_index = np.where(reached_peak, np.argmax(extension, axis=1), knee.shape[1] - 1)
    rows = np.arange(knee.shape[0])
    t_peak = batch.t[rows, peak_index]
    reached_stop = ~np.isnan(impact)
    flexion, extension_e = _phase_integrals(batch, knee, knee_vel, current, t_peak, drive)
    total = PowerIntegrals(
        *(np.asarray(getattr(flexion, f)) + np.asarray(getattr(extension_e, f)) for f in ("joint_mech_j", "motor_mech_j", "electrical_j"))
    )
    return SwingResult(
        configuration=config.label,
        t_s=batch.t,
        thigh_angle_rad=batch.thigh,
        knee_angle_rad=knee,
        knee_velocity_rad_s=knee_vel,
        shank_angle_rad=shank,
        shank_velocity_rad_s=shank_vel,
        motor_current_a=current,
        knee_damping_nms_rad=limited.knee_damping_nms_rad,
        commanded_damping_nms_rad=commanded,
        saturated=limited.saturated,
        phase=phase,
        peak_index=peak_index,
        peak_flexion_rad=knee[rows, peak_index],
        t_peak_s=t_peak,
        reached_peak=reached_peak,
        reached_stop=reached_stop,
        terminal_knee_velocity_rad_s=np.where(reached_stop, impact, knee_vel[:, -1]),
        n_saturated=limited.saturated.sum(axis=1),
        swing_flexion=flexion,
        swing_extension=extension_e,
        swing=total,
    )


def simulate_swing_reference(
    walking_speed_m_s: float,
    configuration: str,
    device: DeviceProfile | None = None,
    params: ControllerParams = ControllerParams(),
    *,
    sample_rate_hz: float = 1000.0,
) -> SwingResult:
    """One swing of the reference gait at a walking speed (a batch of one)."""
    ref = reference_stride(walking_speed_m_s, sample_rate_hz=sample_rate_hz)
    return simulate_swing(SwingInputs.from_reference(ref), configuration, device or DeviceProfile(), params)
