"""The knee's physics, written once: drive (5.1)-(5.3), leg (5.4), control laws (5.5)-(5.9),
the baseline extension ramp, saturation and the current, and the partial derivatives of the
swing dynamics that shooting (Appendix II) needs.

Each equation is a small compiled (numba) scalar function with named float arguments.  The
swing integrator calls them directly (inlined into its loop); the numpy API (`drive`, `control`,
`leg`, `simulate.knee_torque_damped`) calls the same functions compiled as ufuncs by
`elementwise`, so an array and a sample are the same arithmetic.  The integrator reads its
constants from the named records `DriveConstants` and `LegConstants` and from `LAW_DTYPE`
rows, never from positional arrays.

Signs follow DESIGN: flexion positive, θ_K = θ_T − θ_S; positive current gives flexion torque;
power positive from the battery to the joint.  Units are SI throughout (rad, rad/s, N·m, A, Ω).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numba
import numpy as np

from regenlab_schema import DriveParams, LegParams

# tanh(x) rounds to exactly ±1 in float64 for |x| >= 19.1.
_TANH_SATURATED = 20.0


def _scalar(function: Callable[..., float]) -> Callable[..., float]:
    return numba.njit(cache=True, inline="always")(function)


def elementwise(function: Callable[..., float], n_args: int) -> Callable[..., np.ndarray]:
    """The compiled scalar `function` of `n_args` float64 arguments as a numpy ufunc (broadcasting,
    float64 out): how the numpy API calls the one implementation of each of (5.1)-(5.9)."""
    return _LazyUfunc(function, n_args)


class _LazyUfunc:
    """A ufunc built on its first call: building one costs ~0.1 s per process even from numba's
    cache, which an API process that never evaluates it should not pay at import."""

    def __init__(self, function: Callable[..., float], n_args: int) -> None:
        self._function, self._n_args = function, n_args
        self._ufunc: np.ufunc | None = None
        _NUMPY_API.append(self)

    def build(self) -> np.ufunc:
        if self._ufunc is None:
            signature = f"float64({', '.join(['float64'] * self._n_args)})"
            # the plain numpy ufunc under numba's DUFunc skips its Python-level dispatch (~4 µs a call)
            self._ufunc = numba.vectorize([signature], cache=True)(self._function.py_func).ufunc
        return self._ufunc

    def __call__(self, *args: object) -> np.ndarray:
        return (self._ufunc or self.build())(*args)


_NUMPY_API: list[_LazyUfunc] = []


def build_numpy_api() -> int:
    """Build every ufunc of the numpy API now (a worker process does so at start, so its first job
    does not wait for them); the number built.  Covers (5.1)-(5.9) as far as imported."""
    from . import control, drive, leg, simulate  # noqa: F401  (their ufuncs register on import)

    for ufunc in _NUMPY_API:
        ufunc.build()
    return len(_NUMPY_API)


class DriveConstants(NamedTuple):
    """The ECT low-gear drive of `DriveParams` (Table 5.2) as the integrator reads it, with the
    derived short-circuit damping k²/R and the smoothing of sgn θ̇_K."""

    alpha0: float
    alpha1_per_rad: float
    alpha2_per_rad2: float
    torque_constant_nm_per_a: float
    winding_resistance_ohm: float
    winding_short_circuit_damping_nms_rad: float
    friction_reflection_r0: float  # r = r0 + r1·n carries the friction of its frame to the knee
    friction_reflection_r1: float
    viscous_friction_nms_rad: float
    coulomb_friction_nm: float
    friction_current_sensitivity_nm_per_a: float
    sign_velocity_scale_rad_s: float


class LegConstants(NamedTuple):
    """The swing leg of (5.4): 1/I about the knee, m·l, and gravity."""

    inverse_inertia_per_kg_m2: float
    mass_com_distance_kg_m: float
    gravity_m_s2: float


def drive_constants(drive: DriveParams, sign_velocity_scale_rad_s: float) -> DriveConstants:
    """The record of a drive parameter set (Table 5.2: (5.1), (5.2)); `sign_velocity_scale_rad_s`
    0 keeps the exact sign of (5.1)."""
    return DriveConstants(
        drive.transmission_alpha0, drive.transmission_alpha1_per_rad, drive.transmission_alpha2_per_rad2,
        drive.torque_constant_nm_per_a, drive.winding_resistance_ohm,
        drive.winding_short_circuit_damping_nms_rad, *drive.friction_reflection,
        drive.viscous_friction_nms_rad, drive.coulomb_friction_nm, drive.friction_current_sensitivity_nm_per_a,
        sign_velocity_scale_rad_s,
    )


def leg_constants(leg: LegParams, gravity_m_s2: float) -> LegConstants:
    """The record of a leg parameter set of (5.4)."""
    return LegConstants(1.0 / leg.inertia_about_knee_kg_m2, leg.shank_foot_mass_kg * leg.com_distance_m, gravity_m_s2)


# Per-set constants of the control laws, one row per parameter set (see `law_rows`).
LAW_DTYPE = np.dtype([
    ("walking_speed_m_s", np.float64),
    ("flexion_damping_nms_rad", np.float64),  # (5.7) at the knee, or (5.8) at the motor
    ("extension_delta_m_nms_rad_per_m_s", np.float64),
    ("extension_delta0_rad", np.float64),
    ("extension_delta1_rad_per_m_s", np.float64),
    ("baseline_onset_knee_angle_rad", np.float64),
    ("baseline_terminal_damping_nms_rad", np.float64),
    ("baseline_time_constant_s", np.float64),
])


def law_rows(params: object, walking_speed_m_s: np.ndarray, flexion_damping_nms_rad: np.ndarray) -> np.ndarray:
    """`LAW_DTYPE` rows from `ControllerParams` fields (scalars or arrays over sets), the sets'
    walking speeds and their flexion damping (the (5.7) or (5.8) value the law holds)."""
    rows = np.empty(np.shape(walking_speed_m_s), dtype=LAW_DTYPE)
    rows["walking_speed_m_s"] = walking_speed_m_s
    rows["flexion_damping_nms_rad"] = flexion_damping_nms_rad
    rows["extension_delta_m_nms_rad_per_m_s"] = params.extension_delta_m_nms_rad_per_m_s  # type: ignore[attr-defined]
    rows["extension_delta0_rad"] = params.extension_delta0_rad  # type: ignore[attr-defined]
    rows["extension_delta1_rad_per_m_s"] = params.extension_delta1_rad_per_m_s  # type: ignore[attr-defined]
    rows["baseline_onset_knee_angle_rad"] = params.baseline_extension_onset_knee_angle_rad  # type: ignore[attr-defined]
    rows["baseline_terminal_damping_nms_rad"] = params.baseline_extension_terminal_damping_nms_rad  # type: ignore[attr-defined]
    rows["baseline_time_constant_s"] = params.baseline_extension_time_constant_s  # type: ignore[attr-defined]
    return rows



# --- drive: transmission (5.2), torque (5.1), powers (5.3), passive limits ---------------------


@_scalar
def transmission_ratio(knee_angle_rad: float, alpha0: float, alpha1_per_rad: float, alpha2_per_rad2: float) -> float:
    """n(θ_K) = α2·θ_K² + α1·θ_K + α0, motor to knee, dissertation (5.2) [-]."""
    return (alpha2_per_rad2 * knee_angle_rad + alpha1_per_rad) * knee_angle_rad + alpha0


@_scalar
def transmission_slope_per_rad(knee_angle_rad: float, alpha1_per_rad: float, alpha2_per_rad2: float) -> float:
    """dn/dθ_K = 2·α2·θ_K + α1 of (5.2) [1/rad], the factor of (5.27)."""
    return 2.0 * alpha2_per_rad2 * knee_angle_rad + alpha1_per_rad


@_scalar
def smooth_sign(velocity: float, scale: float) -> float:
    """sgn of (5.1)'s Coulomb term: tanh(v/scale), or the exact sign when scale == 0 (NaN stays NaN)."""
    if scale == 0.0:
        if velocity > 0.0:
            return 1.0
        if velocity < 0.0:
            return -1.0
        return 0.0 * velocity
    x = velocity / scale
    if x >= _TANH_SATURATED:
        return 1.0
    if x <= -_TANH_SATURATED:
        return -1.0
    return math.tanh(x)


@_scalar
def smooth_sign_slope(velocity: float, scale: float) -> float:
    """d/dv of `smooth_sign`: (1 − tanh²(v/scale))/scale, the smoothed Dirac δ of (5.28) (0 for the exact sign)."""
    if scale == 0.0:
        return 0.0
    x = velocity / scale
    if abs(x) >= _TANH_SATURATED:
        return 0.0
    t = math.tanh(x)
    return (1.0 - t * t) / scale


@_scalar
def friction_reflection(transmission: float, r0: float, r1: float) -> float:
    """r = r0 + r1·n(θ_K): the ratio from the friction's frame to the knee (section 5.2.1): 1 for
    Table 5.2 read at the knee, n/N_LG for the lead screw below the low-gear stage [-]."""
    return r0 + r1 * transmission


@_scalar
def friction_torque(knee_velocity_rad_s: float, motor_current_a: float, reflection: float, viscous_nms_rad: float,
                    coulomb_nm: float, current_sensitivity_nm_per_a: float, sign_scale_rad_s: float) -> float:
    """Friction terms of (5.1) carried to the knee: −r²·b·θ̇_K − r·(τ_C + β|i|)·sgn θ̇_K [N·m], with
    r of `friction_reflection` (the friction of a shaft turning r times faster than the knee)."""
    coulomb = coulomb_nm + current_sensitivity_nm_per_a * abs(motor_current_a)
    return reflection * (-reflection * viscous_nms_rad * knee_velocity_rad_s
                         - coulomb * smooth_sign(knee_velocity_rad_s, sign_scale_rad_s))


@_scalar
def motor_torque(transmission: float, motor_current_a: float, torque_constant_nm_per_a: float) -> float:
    """Motor term of (5.1): n·k·i [N·m]."""
    return transmission * torque_constant_nm_per_a * motor_current_a


@_scalar
def joint_torque(transmission: float, knee_velocity_rad_s: float, motor_current_a: float, torque_constant_nm_per_a: float,
                 reflection: float, viscous_nms_rad: float, coulomb_nm: float, current_sensitivity_nm_per_a: float,
                 sign_scale_rad_s: float) -> float:
    """τ_K = n·k·i − b·θ̇_K − (τ_C + β|i|)·sgn θ̇_K, dissertation (5.1) [N·m], friction carried by r."""
    return motor_torque(transmission, motor_current_a, torque_constant_nm_per_a) + friction_torque(
        knee_velocity_rad_s, motor_current_a, reflection, viscous_nms_rad, coulomb_nm, current_sensitivity_nm_per_a,
        sign_scale_rad_s)


@_scalar
def damped_joint_torque(knee_velocity_rad_s: float, knee_damping_nms_rad: float, motor_current_a: float,
                        reflection: float, viscous_nms_rad: float, coulomb_nm: float, current_sensitivity_nm_per_a: float,
                        sign_scale_rad_s: float) -> float:
    """τ_K of (5.1) when the motor realises a knee damping B (n·k·i = −B·θ̇_K):
    −(B + b)·θ̇_K − (τ_C + β|i|)·sgn θ̇_K [N·m]."""
    return -knee_damping_nms_rad * knee_velocity_rad_s + friction_torque(
        knee_velocity_rad_s, motor_current_a, reflection, viscous_nms_rad, coulomb_nm, current_sensitivity_nm_per_a,
        sign_scale_rad_s)


@_scalar
def motor_mechanical_power(transmission: float, knee_velocity_rad_s: float, motor_current_a: float,
                           torque_constant_nm_per_a: float) -> float:
    """P_M = n·k·i·θ̇_K, the first term of (5.3) [W]."""
    return motor_torque(transmission, motor_current_a, torque_constant_nm_per_a) * knee_velocity_rad_s


@_scalar
def electrical_power(transmission: float, knee_velocity_rad_s: float, motor_current_a: float,
                     torque_constant_nm_per_a: float, winding_resistance_ohm: float) -> float:
    """P_E = n·k·i·θ̇_K + R·i², dissertation (5.3) [W]; negative when regenerating."""
    return (motor_mechanical_power(transmission, knee_velocity_rad_s, motor_current_a, torque_constant_nm_per_a)
            + winding_resistance_ohm * motor_current_a * motor_current_a)


@_scalar
def knee_from_motor_damping(motor_damping_nms_rad: float, transmission: float) -> float:
    """A motor damping reflected to the knee through (5.2): b_mot·n² [N·m·s/rad]."""
    return motor_damping_nms_rad * transmission * transmission


@_scalar
def motor_from_knee_damping(knee_damping_nms_rad: float, transmission: float) -> float:
    """A knee damping seen at the motor through (5.2): b_knee/n² [N·m·s/rad]."""
    return knee_damping_nms_rad / (transmission * transmission)


@_scalar
def saturate_knee_damping(knee_damping_nms_rad: float, transmission: float, short_circuit_motor_nms_rad: float) -> float:
    """The command limited to the passive range 0 <= b <= B_E·n² (section 5.2, B_E = k²/R of
    section 5.7 reflected through (5.2)) [N·m·s/rad]."""
    return min(max(knee_damping_nms_rad, 0.0), knee_from_motor_damping(short_circuit_motor_nms_rad, transmission))


@_scalar
def current_for_knee_damping(transmission: float, knee_velocity_rad_s: float, knee_damping_nms_rad: float,
                             torque_constant_nm_per_a: float) -> float:
    """The current whose motor term of (5.1) is −B·θ̇_K: i = −B·θ̇_K/(n·k) [A].  The reciprocal
    1/(n·k) keeps the division off the velocity's dependency chain in the integrator."""
    return -knee_damping_nms_rad * knee_velocity_rad_s * (1.0 / (transmission * torque_constant_nm_per_a))


# --- leg (5.4) ------------------------------------------------------------------------------


@_scalar
def shank_acceleration(knee_torque_nm: float, sin_shank: float, cos_shank: float, knee_accel_x_m_s2: float,
                       knee_accel_y_m_s2: float, inverse_inertia_per_kg_m2: float, mass_com_distance_kg_m: float,
                       gravity_m_s2: float) -> float:
    """θ̈_S of (5.4): I·θ̈_S = −τ_K − m·l·[ẍ_K·cos θ_S + (ÿ_K + g)·sin θ_S] [rad/s²], from sin θ_S and cos θ_S
    (1/I given: the integrator multiplies rather than divides on its critical path)."""
    pivot = knee_accel_x_m_s2 * cos_shank + (knee_accel_y_m_s2 + gravity_m_s2) * sin_shank
    return (-knee_torque_nm - mass_com_distance_kg_m * pivot) * inverse_inertia_per_kg_m2


# --- control laws (5.5)-(5.9) and the baseline extension ramp ----------------------------------


@_scalar
def baseline_flexion_damping(walking_speed_m_s: float, gamma0_nms_rad: float, gamma1_nms_rad_per_m_s: float) -> float:
    """Baseline stance and swing flexion knee damping b = γ0 + γ1·w, dissertation (5.7) [N·m·s/rad]."""
    return gamma0_nms_rad + gamma1_nms_rad_per_m_s * walking_speed_m_s


@_scalar
def normalized_axial_force(axial_force_n: float, f0_n: float, f1_n: float) -> float:
    """F̂ = sat((F1 − F)/(F1 − F0), 0, 1), dissertation (5.6) [-]."""
    return min(max((f1_n - axial_force_n) / (f1_n - f0_n), 0.0), 1.0)


@_scalar
def optimized_stance_flexion_damping_motor(normalized_force: float, swing_flexion_motor_nms_rad: float,
                                           walking_speed_m_s: float, beta0: float, beta1_s_per_m: float,
                                           short_circuit_motor_nms_rad: float) -> float:
    """b_mot = F̂·b_opt.sw.flx + (1 − F̂)·sat(β0 + β1·w, 0, 1)·k²/(2R), dissertation (5.5) [N·m·s/rad]
    (k²/(2R) the maximum-power-transfer damping (5.12))."""
    fraction = min(max(beta0 + beta1_s_per_m * walking_speed_m_s, 0.0), 1.0)
    mpt = 0.5 * short_circuit_motor_nms_rad
    return normalized_force * swing_flexion_motor_nms_rad + (1.0 - normalized_force) * fraction * mpt


@_scalar
def extension_onset_angle(peak_knee_angle_rad: float, walking_speed_m_s: float, delta0_rad: float,
                          delta1_rad_per_m_s: float) -> float:
    """θ_on = θ_K(peak) − δ1·w − δ0, where (5.9) starts damping [rad]."""
    return peak_knee_angle_rad - delta1_rad_per_m_s * walking_speed_m_s - delta0_rad


@_scalar
def optimized_extension_damping(knee_angle_rad: float, onset_angle_rad: float, walking_speed_m_s: float,
                                delta_m_nms_rad_per_m_s: float) -> float:
    """b = δ_M·w·sat((θ_on − θ_K)/θ_on, 0, ∞), dissertation (5.9) [N·m·s/rad]: a ramp from 0 at θ_on
    to δ_M·w at full extension; an onset at or below full extension (θ_on <= 0) commands nothing."""
    if not onset_angle_rad > 0.0:
        return 0.0
    # 1/θ_on does not depend on the state: the integrator computes it off the dependency chain
    return delta_m_nms_rad_per_m_s * walking_speed_m_s * max((onset_angle_rad - knee_angle_rad) * (1.0 / onset_angle_rad), 0.0)


@_scalar
def baseline_extension_damping(time_since_onset_s: float, terminal_damping_nms_rad: float, time_constant_s: float) -> float:
    """Baseline swing extension (section 5.3.4.3): off until the onset angle, then
    b = b_end·(1 − exp(−t/τ)), t the time since onset (negative, −∞ or NaN: off) [N·m·s/rad]."""
    if not time_since_onset_s > 0.0:
        return 0.0
    return terminal_damping_nms_rad * -math.expm1(-time_since_onset_s / time_constant_s)


# --- swing dynamics under a motor current, and its partial derivatives (Appendix II) ------------


class SwingPartials(NamedTuple):
    """θ̈_S of (5.4) with τ_K of (5.1) for a motor current i, and its partial derivatives in the
    state (θ_S, θ̇_S) and the control i; with the running cost P_E of (5.3) and its partials, the
    terms of the co-state equations (5.27)-(5.28) and of ∂H/∂i behind (5.30)."""

    shank_accel_rad_s2: float
    d_accel_d_shank_angle: float
    d_accel_d_shank_velocity: float
    d_accel_d_current: float
    electrical_power_w: float
    d_power_d_shank_angle: float
    d_power_d_shank_velocity: float
    d_power_d_current: float


@numba.njit(cache=True)
def swing_partials(shank_angle_rad: float, shank_velocity_rad_s: float, motor_current_a: float,
                   thigh_angle_rad: float, thigh_velocity_rad_s: float, knee_accel_x_m_s2: float,
                   knee_accel_y_m_s2: float, drive: DriveConstants, leg: LegConstants) -> SwingPartials:
    """θ̈_S = f(θ_S, θ̇_S, i) of (5.4)/(5.1) and P_E of (5.3) with their partials (Appendix II,
    (5.27)-(5.28)); the Coulomb sign is `drive`'s (smoothed: its slope is the δ of (5.28))."""
    knee = thigh_angle_rad - shank_angle_rad
    knee_vel = thigh_velocity_rad_s - shank_velocity_rad_s
    n = transmission_ratio(knee, drive.alpha0, drive.alpha1_per_rad, drive.alpha2_per_rad2)
    dn = transmission_slope_per_rad(knee, drive.alpha1_per_rad, drive.alpha2_per_rad2)
    k = drive.torque_constant_nm_per_a
    scale = drive.sign_velocity_scale_rad_s
    r = friction_reflection(n, drive.friction_reflection_r0, drive.friction_reflection_r1)
    b = drive.viscous_friction_nms_rad
    tau = joint_torque(n, knee_vel, motor_current_a, k, r, b, drive.coulomb_friction_nm,
                       drive.friction_current_sensitivity_nm_per_a, scale)
    s, c = math.sin(shank_angle_rad), math.cos(shank_angle_rad)
    accel = shank_acceleration(tau, s, c, knee_accel_x_m_s2, knee_accel_y_m_s2, leg.inverse_inertia_per_kg_m2,
                               leg.mass_com_distance_kg_m, leg.gravity_m_s2)
    coulomb = drive.coulomb_friction_nm + drive.friction_current_sensitivity_nm_per_a * abs(motor_current_a)
    sign_i = 1.0 if motor_current_a > 0.0 else (-1.0 if motor_current_a < 0.0 else 0.0)
    sign_v = smooth_sign(knee_vel, scale)
    # τ_K's partials, with θ_K = θ_T − θ_S, dr/dθ_K = r1·n':  ∂/∂θ_S = −n'·k·i + r1·n'·(2·r·b·θ̇_K + C·sgn θ̇_K);
    # ∂/∂θ̇_S = r²·b + r·C·δ(θ̇_K);  ∂/∂i = n·k − r·β·sgn(i)·sgn(θ̇_K)   (C = τ_C + β|i|)
    dtau_dangle = -dn * k * motor_current_a + drive.friction_reflection_r1 * dn * (2.0 * r * b * knee_vel
                                                                                   + coulomb * sign_v)
    dtau_dvel = r * r * b + r * coulomb * smooth_sign_slope(knee_vel, scale)
    dtau_di = n * k - r * drive.friction_current_sensitivity_nm_per_a * sign_i * sign_v
    ml = leg.mass_com_distance_kg_m
    dpivot_dangle = -knee_accel_x_m_s2 * s + (knee_accel_y_m_s2 + leg.gravity_m_s2) * c
    inverse_inertia = leg.inverse_inertia_per_kg_m2
    power = electrical_power(n, knee_vel, motor_current_a, k, drive.winding_resistance_ohm)
    return SwingPartials(
        accel,
        (-dtau_dangle - ml * dpivot_dangle) * inverse_inertia,
        -dtau_dvel * inverse_inertia,
        -dtau_di * inverse_inertia,
        power,
        -dn * k * motor_current_a * knee_vel,
        -n * k * motor_current_a,
        n * k * knee_vel + 2.0 * drive.winding_resistance_ohm * motor_current_a,
    )
