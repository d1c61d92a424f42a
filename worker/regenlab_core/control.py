"""ECT walking control laws: baseline (5.7) + baseline extension ramp, optimised (5.5)-(5.6), (5.8), (5.9).

Every law returns a damping command; `saturate_knee_damping` limits it to what the passive
drive can realise, 0 <= b_knee <= (k·n(θ_K))²/R, and reports where it had to.  The motor
current that realises a knee damping b is `drive.current_for_knee_damping` (i = −b·θ̇_K/(n·k)).

Parameters may be one `ControllerParams` or a `ControllerParamArrays` (one array entry per
parameter set); every function broadcasts over them.
"""

from __future__ import annotations

from dataclasses import dataclass, make_dataclass
from typing import Any, Literal, Sequence, Union

import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams, DriveParams

from . import drive as drive_model
from .errors import ParameterError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Law = Literal["baseline", "optimized"]

ControllerParamArrays: Any = make_dataclass(
    "ControllerParamArrays",
    [(name, FloatArray) for name in ControllerParams.model_fields],
    frozen=True,
)
ControllerParamArrays.__doc__ = "ControllerParams fields as arrays over a batch of parameter sets, shape (n_sets,)."
Params = Union[ControllerParams, Any]


def stack_params(params: Sequence[ControllerParams]) -> Any:
    """One `ControllerParamArrays` (Table 5.3 fields as arrays) from a sequence of parameter sets."""
    return ControllerParamArrays(
        **{name: np.array([getattr(p, name) for p in params], dtype=np.float64) for name in ControllerParams.model_fields}
    )


@dataclass(frozen=True)
class ControllerConfiguration:
    """Which law runs in each controlled phase (dissertation Fig. 5.7(b))."""

    label: str
    stance_flexion: Law
    swing_flexion: Law
    swing_extension: Law


CONFIGURATIONS: dict[str, ControllerConfiguration] = {
    "baseline": ControllerConfiguration("baseline", "baseline", "baseline", "baseline"),
    "optimized_swing": ControllerConfiguration("optimized_swing", "baseline", "optimized", "optimized"),
    "optimized_stance_swing": ControllerConfiguration("optimized_stance_swing", "optimized", "optimized", "optimized"),
}


def configuration(label: str) -> ControllerConfiguration:
    """The configuration with this log label (section 5.4, Fig 5.7(b)); ParameterError for an unknown one."""
    try:
        return CONFIGURATIONS[label]
    except KeyError:
        raise ParameterError("configuration", f"unknown controller configuration {label!r}; known: {sorted(CONFIGURATIONS)}") from None


@dataclass(frozen=True)
class SaturatedDamping:
    """A damping command limited to the passive range, and where the limit acted."""

    knee_damping_nms_rad: FloatArray
    saturated: BoolArray


def knee_from_motor_damping(motor_damping_nms_rad: npt.ArrayLike, knee_angle_rad: npt.ArrayLike, drive: DriveParams) -> FloatArray:
    """Damping reflected to the knee: b_knee = b_mot·n(θ_K)² (transmission (5.2))."""
    return np.asarray(motor_damping_nms_rad) * drive_model.transmission_ratio(knee_angle_rad, drive) ** 2


def motor_from_knee_damping(knee_damping_nms_rad: npt.ArrayLike, knee_angle_rad: npt.ArrayLike, drive: DriveParams) -> FloatArray:
    """Damping at the motor: b_mot = b_knee / n(θ_K)² (transmission (5.2))."""
    return np.asarray(knee_damping_nms_rad) / drive_model.transmission_ratio(knee_angle_rad, drive) ** 2


def saturate_knee_damping(knee_damping_nms_rad: npt.ArrayLike, knee_angle_rad: npt.ArrayLike, drive: DriveParams) -> SaturatedDamping:
    """Limit to 0 <= b_knee <= (k·n(θ_K))²/R, the passive (regenerating or short-circuit)
    range of section 5.2 (B_E = k²/R, section 5.7) reflected through (5.2)."""
    b = np.asarray(knee_damping_nms_rad, dtype=np.float64)
    upper = drive_model.short_circuit_damping_knee(knee_angle_rad, drive)
    limited = np.clip(b, 0.0, upper)
    return SaturatedDamping(limited, np.asarray(limited != b))


def baseline_flexion_damping_knee(walking_speed_m_s: npt.ArrayLike, params: Params) -> FloatArray:
    """Baseline stance and swing flexion knee damping b = γ0 + γ1·w, dissertation (5.7)."""
    w = np.asarray(walking_speed_m_s, dtype=np.float64)
    return params.flexion_gamma0_nms_rad + params.flexion_gamma1_nms_rad_per_m_s * w


def normalized_axial_force(axial_force_n: npt.ArrayLike, params: Params) -> FloatArray:
    """F̂ = sat((F1 − F)/(F1 − F0), 0, 1), dissertation (5.6)."""
    f = np.asarray(axial_force_n, dtype=np.float64)
    f0, f1 = params.axial_force_f0_n, params.axial_force_f1_n
    return np.clip((f1 - f) / (f1 - f0), 0.0, 1.0)


def optimized_swing_flexion_damping_motor(
    knee_angle_at_toe_off_rad: npt.ArrayLike, walking_speed_m_s: npt.ArrayLike, params: Params, drive: DriveParams
) -> FloatArray:
    """Motor damping b_mot = b_bas.flx^knee / n(θ_K)² sampled at toe-off, dissertation (5.8);
    held constant at the motor until peak flexion (knee damping b_mot·n(θ_K)²)."""
    return motor_from_knee_damping(baseline_flexion_damping_knee(walking_speed_m_s, params), knee_angle_at_toe_off_rad, drive)


def optimized_stance_flexion_damping_motor(
    axial_force_n: npt.ArrayLike,
    knee_angle_rad: npt.ArrayLike,
    walking_speed_m_s: npt.ArrayLike,
    params: Params,
    drive: DriveParams,
) -> FloatArray:
    """b_mot = F̂·b_opt.sw.flx + (1 − F̂)·sat(β0 + β1·w, 0, 1)·k²/(2R), dissertation (5.5)-(5.6).

    Before toe-off b_opt.sw.flx (5.8) is evaluated at the current knee angle (it is the value
    that toe-off will sample)."""
    f_hat = normalized_axial_force(axial_force_n, params)
    w = np.asarray(walking_speed_m_s, dtype=np.float64)
    swing = optimized_swing_flexion_damping_motor(knee_angle_rad, w, params, drive)
    fraction = np.clip(params.stance_beta0 + params.stance_beta1_s_per_m * w, 0.0, 1.0)
    return f_hat * swing + (1.0 - f_hat) * fraction * drive_model.mpt_damping_motor(drive)


def stance_flexion_damping_knee(
    config: ControllerConfiguration,
    axial_force_n: npt.ArrayLike,
    knee_angle_rad: npt.ArrayLike,
    walking_speed_m_s: npt.ArrayLike,
    params: Params,
    drive: DriveParams,
) -> FloatArray:
    """Unsaturated stance-flexion knee damping of a configuration: (5.7) or (5.5) reflected to the knee."""
    if config.stance_flexion == "baseline":
        return np.broadcast_to(
            baseline_flexion_damping_knee(walking_speed_m_s, params), np.broadcast(np.asarray(knee_angle_rad), np.asarray(axial_force_n)).shape
        ).astype(np.float64)
    motor = optimized_stance_flexion_damping_motor(axial_force_n, knee_angle_rad, walking_speed_m_s, params, drive)
    return knee_from_motor_damping(motor, knee_angle_rad, drive)


def extension_onset_angle_rad(peak_knee_angle_rad: npt.ArrayLike, walking_speed_m_s: npt.ArrayLike, params: Params) -> FloatArray:
    """Knee angle where (5.9) starts damping: θ_K(peak) − δ1·w − δ0."""
    return (
        np.asarray(peak_knee_angle_rad, dtype=np.float64)
        - params.extension_delta1_rad_per_m_s * np.asarray(walking_speed_m_s)
        - params.extension_delta0_rad
    )


def optimized_swing_extension_damping_knee(
    knee_angle_rad: npt.ArrayLike, peak_knee_angle_rad: npt.ArrayLike, walking_speed_m_s: npt.ArrayLike, params: Params
) -> FloatArray:
    """b = δ_M·w·sat((θ_on − θ_K)/θ_on, 0, ∞) with θ_on = θ_K(peak) − δ1·w − δ0, dissertation (5.9).

    A linear ramp from 0 at θ_on to δ_M·w at full extension.  An onset at or below full
    extension (θ_on <= 0) commands no damping."""
    w = np.asarray(walking_speed_m_s, dtype=np.float64)
    onset = extension_onset_angle_rad(peak_knee_angle_rad, w, params)
    safe = np.where(onset > 0.0, onset, 1.0)
    ramp = np.where(onset > 0.0, np.maximum((onset - np.asarray(knee_angle_rad)) / safe, 0.0), 0.0)
    return params.extension_delta_m_nms_rad_per_m_s * w * ramp


def baseline_swing_extension_damping_knee(time_since_onset_s: npt.ArrayLike, params: Params) -> FloatArray:
    """Baseline extension (section 5.3.4.3): motor off until the knee passes the onset angle, then a fast
    first-order rise b = b_end·(1 − exp(−t/τ)), t the time since onset (negative or NaN: off)."""
    t = np.nan_to_num(np.asarray(time_since_onset_s, dtype=np.float64), nan=-1.0)
    rise = -np.expm1(-np.maximum(t, 0.0) / params.baseline_extension_time_constant_s)
    return params.baseline_extension_terminal_damping_nms_rad * rise
