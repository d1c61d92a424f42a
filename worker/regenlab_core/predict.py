"""Prediction on recorded strides: every swing phase of a trial re-simulated under other
control-law parameters, driven by that stride's own exogenous inputs.

A swing of (5.4) is determined by what the controller does not change: the thigh motion (the
logged `thigh_angle_rad`, or shank + knee angle, with shank + knee velocity), the knee joint's
acceleration, the state at toe-off and the walking speed.  The knee joint's linear acceleration
is not in the log contract, so it is taken from the reference gait at the stride's walking speed,
by time since toe-off (`reference_gait`), as the synthetic generator drives its swings.  Every
stride keeps the controller it was recorded with unless a configuration is given.  The swing is
integrated at 1 kHz (`SIMULATION_RATE_HZ`) whatever the log's rate, and its energies are those
of `simulate.phase_energies`, the accounting of the measured strides, so that predicted and
measured strides compare number for number.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams, DeviceProfile, PwmDriveParams
from regenlab_schema.prediction import PredictionLimits

from . import control
from .analysis import TrialAnalysis, analyze
from .errors import LogFormatError, ParameterError
from .reference_gait import ReferenceStride, reference_stride
from .samples import TrialSamples
from .simulate import SwingInputs, SwingResult, simulate_swing

FloatArray = npt.NDArray[np.float64]

SIMULATION_RATE_HZ = 1000.0  #: the generator's and the reference model's integration rate
SWING_PHASES = ("swing_flexion", "swing_extension")
_PHASE_ENERGIES = ("joint_mech_j", "motor_mech_j", "electrical_j")


Columns = Mapping[str, np.ndarray]  #: a log's numeric columns by field name, `t_s` included


@dataclass(frozen=True)
class RecordedSwing:
    """One stride's swing as the log gives it: the exogenous inputs of (5.4), the controller it
    was recorded with, and the recorded figures a prediction is set beside."""

    index: int
    controller: str
    inputs: SwingInputs
    t_toe_off_s: float
    flags: tuple[str, ...]
    recorded_electrical_j: float  #: swing flexion + swing extension E_E of the analysis (5.3)
    recorded_peak_flexion_rad: float
    recorded_knee_angle_rad: FloatArray  #: the logged knee angle over the swing, on `inputs.t_s`
    recorded_knee_velocity_rad_s: FloatArray


@dataclass(frozen=True)
class PredictionBasis:
    """What a prediction on one trial needs and no control-law parameter changes: every complete
    stride's recorded swing and the device profile its analysis applied.  Built once per trial
    (`prediction_basis`), it can be kept and predicted on many times (`predict_basis`)."""

    device: DeviceProfile
    swings: tuple[RecordedSwing, ...]


@lru_cache(maxsize=512)
def _reference(walking_speed_m_s: float) -> ReferenceStride:
    return reference_stride(walking_speed_m_s, sample_rate_hz=SIMULATION_RATE_HZ)


def _thigh_motion(columns: Columns) -> tuple[FloatArray, FloatArray]:
    """Thigh angle and velocity: θ_T = θ_S + θ_K (DESIGN conventions), the logged thigh angle
    where there is one."""
    logged = columns.get("thigh_angle_rad")
    angle = columns["shank_angle_rad"] + columns["knee_angle_rad"] if logged is None else logged
    return np.asarray(angle), np.asarray(columns["shank_velocity_rad_s"] + columns["knee_velocity_rad_s"])


def _nearest_samples(t_s: FloatArray, times_s: FloatArray) -> npt.NDArray[np.int64]:
    """Index of the sample nearest each time (the stride records' event times are sample times)."""
    right = np.clip(np.searchsorted(t_s, times_s), 1, t_s.shape[0] - 1)
    return np.where(times_s - t_s[right - 1] <= t_s[right] - times_s, right - 1, right).astype(np.int64)


def _knee_accel(walking_speed_m_s: float, since_toe_off_s: FloatArray) -> dict[str, FloatArray]:
    """The knee joint's acceleration, not in the log contract: the reference gait's at this speed,
    by time since toe-off."""
    ref = _reference(round(walking_speed_m_s, 3))
    ref_since = ref.t_s[ref.toe_off_index:] - ref.t_s[ref.toe_off_index]
    return {axis: np.interp(since_toe_off_s, ref_since, getattr(ref, f"knee_accel_{axis}_m_s2")[ref.toe_off_index:])
            for axis in ("x", "y")}


def _swing_electrical_j(record: Mapping[str, Any]) -> float:
    phases = record["phases"]
    return float(phases["swing_flexion"]["electrical_j"] + phases["swing_extension"]["electrical_j"])


def prediction_basis(columns: Columns, stride_records: Sequence[Mapping[str, Any]],
                     device: DeviceProfile) -> PredictionBasis:
    """The exogenous inputs of (5.4) over the swing (toe-off to heel strike) of every stride of an
    analysis: `stride_records` are its records as JSON objects (`StrideRecord.to_dict()`, or as
    stored), `columns` the log's numeric columns, `device` the profile the analysis applied."""
    if not stride_records:
        raise LogFormatError("no_strides", "the log has no complete stride to predict on", field="axial_force_n")
    t = np.asarray(columns["t_s"], dtype=np.float64)
    ends_s = np.array([record["t_end_s"] for record in stride_records], dtype=np.float64)
    swings_s = np.array([record["swing_duration_s"] for record in stride_records], dtype=np.float64)
    toe_offs, ends = _nearest_samples(t, ends_s - swings_s), _nearest_samples(t, ends_s)
    thigh_angle, thigh_velocity = _thigh_motion(columns)
    knee_angle, knee_velocity = np.asarray(columns["knee_angle_rad"]), np.asarray(columns["knee_velocity_rad_s"])
    swings = []
    for record, first, last in zip(stride_records, toe_offs.tolist(), ends.tolist()):
        window = slice(first, last + 1)
        since_toe_off = t[window] - t[first]
        accel = _knee_accel(record["walking_speed_m_s"], since_toe_off)
        inputs = SwingInputs(
            t_s=since_toe_off, thigh_angle_rad=np.array(thigh_angle[window]),
            thigh_velocity_rad_s=np.array(thigh_velocity[window]),
            knee_accel_x_m_s2=accel["x"], knee_accel_y_m_s2=accel["y"],
            initial_knee_angle_rad=float(knee_angle[first]), initial_knee_velocity_rad_s=float(knee_velocity[first]),
            walking_speed_m_s=float(record["walking_speed_m_s"]))
        swings.append(RecordedSwing(
            index=int(record["index"]), controller=str(record["controller"]), inputs=inputs, t_toe_off_s=float(t[first]),
            flags=tuple(record["flags"]), recorded_electrical_j=_swing_electrical_j(record),
            recorded_peak_flexion_rad=float(record["peak_flexion_rad"]),
            recorded_knee_angle_rad=np.array(knee_angle[window]), recorded_knee_velocity_rad_s=np.array(knee_velocity[window])))
    return PredictionBasis(device=device, swings=tuple(swings))


def _configurations(swings: Sequence[RecordedSwing], configuration: str | None) -> list[str]:
    """The configuration (Fig 5.7(b)) each swing is simulated under: `configuration`, or the
    stride's recorded controller label."""
    if configuration is not None:
        control.configuration(configuration)
        return [configuration] * len(swings)
    for swing in swings:
        if swing.controller not in control.CONFIGURATIONS:
            raise ParameterError("configuration", f"stride {swing.index} was recorded with controller "
                                 f"{swing.controller!r}, which RegenLab cannot simulate; give a configuration, one "
                                 f"of {sorted(control.CONFIGURATIONS)}")
    return [swing.controller for swing in swings]


def _simulated(basis: PredictionBasis, configurations: Sequence[str], params: ControllerParams,
               drive_model: PwmDriveParams | None) -> list[tuple[SwingResult, int]]:
    """Each swing's (batch result it is a row of, its row), one batch per configuration."""
    out: list[tuple[SwingResult, int] | None] = [None] * len(basis.swings)
    for label in sorted(set(configurations)):
        members = [k for k, name in enumerate(configurations) if name == label]
        group = [basis.swings[k].inputs for k in members]
        longest_s = max(float(inputs.t_s[-1]) for inputs in group)
        n_steps = int(math.ceil(longest_s * SIMULATION_RATE_HZ)) + 1
        result = simulate_swing(SwingInputs.stack(group, n_steps=n_steps), label, basis.device, params,
                                drive_model=drive_model)
        for row, k in enumerate(members):
            out[k] = (result, row)
    return [found for found in out if found is not None]


def _stride_record(swing: RecordedSwing, configuration: str, result: SwingResult, row: int,
                   device: DeviceProfile) -> dict[str, Any]:
    phases = {name: {field: float(np.asarray(getattr(getattr(result, name), field))[row]) for field in _PHASE_ENERGIES}
              for name in SWING_PHASES}
    t = np.asarray(result.t_s)[row]
    knee_angle_rad = np.asarray(result.knee_angle_rad)[row]
    damping_knee_nms_rad = np.asarray(result.knee_damping_nms_rad)[row]
    return {
        "index": swing.index,
        "configuration": configuration,
        "flags": list(swing.flags),
        "peak_flexion_rad": float(result.peak_flexion_rad[row]),
        "terminal_velocity_rad_s": float(result.terminal_knee_velocity_rad_s[row]),
        "swing_duration_s": float(t[-1] - t[0]),
        "electrical_j": phases["swing_flexion"]["electrical_j"] + phases["swing_extension"]["electrical_j"],
        "saturated_samples": int(result.n_saturated[row]),
        "phases": phases,
        "t_s": (t + swing.t_toe_off_s).tolist(),
        "knee_angle_rad": knee_angle_rad.tolist(),
        "damping_knee_nms_rad": damping_knee_nms_rad.tolist(),
        "damping_motor_nms_rad": np.asarray(control.motor_from_knee_damping(
            damping_knee_nms_rad, knee_angle_rad, device.drive)).tolist(),
        "commanded_damping_nms_rad": np.asarray(result.commanded_damping_nms_rad)[row].tolist(),
    }


def _warnings(record: dict[str, Any], limits: PredictionLimits) -> list[str]:
    k, found = record["index"], []
    if record["saturated_samples"]:
        found.append(f"stride {k}: the commanded damping exceeds what the passive drive can produce, (k·n)²/R, "
                     f"at {record['saturated_samples']} samples (saturated)")
    peak_deg = math.degrees(record["peak_flexion_rad"])
    low, high = math.degrees(limits.peak_flexion_min_rad), math.degrees(limits.peak_flexion_max_rad)
    if not low <= peak_deg <= high:
        found.append(f"stride {k}: predicted peak flexion {peak_deg:.1f}° is outside {low:.0f}–{high:.0f}°")
    speed = abs(record["terminal_velocity_rad_s"])
    if speed > limits.terminal_velocity_max_rad_s:
        found.append(f"stride {k}: predicted terminal extension velocity {math.degrees(speed):.0f} °/s exceeds "
                     f"{math.degrees(limits.terminal_velocity_max_rad_s):.0f} °/s")
    return found


def _summary(strides: list[dict[str, Any]], swings: Sequence[RecordedSwing]) -> dict[str, Any]:
    def mean(values: list[float]) -> float | None:
        return float(np.mean(values)) if values else None

    return {
        "n_strides": len(strides),
        "mean_electrical_j": mean([s["electrical_j"] for s in strides]),
        "recorded_mean_electrical_j": mean([swing.recorded_electrical_j for swing in swings]),
        "mean_peak_flexion_rad": mean([s["peak_flexion_rad"] for s in strides]),
        "recorded_mean_peak_flexion_rad": mean([swing.recorded_peak_flexion_rad for swing in swings]),
        "n_saturated_strides": sum(1 for s in strides if s["saturated_samples"]),
    }


def predict_basis(basis: PredictionBasis, params: ControllerParams, *, configuration: str | None = None,
                  drive_model: PwmDriveParams | None = None,
                  limits: PredictionLimits = PredictionLimits()) -> dict[str, Any]:
    """Every recorded swing of `basis` under `params` (laws (5.5)–(5.9) in (5.4), with
    (5.1)–(5.3) or the passive PWM drive): `{"strides": [...], "summary": {...}, "warnings":
    [...]}`, the records of `regenlab_schema.prediction.PredictionRecord`.  Electrical energy is
    swing flexion plus swing extension; the recorded strides' mean is in the summary beside the
    predicted one.  Only the swings are simulated: the basis is what does not depend on `params`."""
    configurations = _configurations(basis.swings, configuration)
    simulated = _simulated(basis, configurations, params, drive_model)
    strides = [_stride_record(swing, label, *found, basis.device)
               for swing, label, found in zip(basis.swings, configurations, simulated)]
    warnings = [warning for record in strides for warning in _warnings(record, limits)]
    return {"strides": strides, "summary": _summary(strides, basis.swings), "warnings": warnings}


def predict_trial(samples: TrialSamples, params: ControllerParams, *, configuration: str | None = None,
                  drive_model: PwmDriveParams | None = None, limits: PredictionLimits = PredictionLimits(),
                  analysis: TrialAnalysis | None = None) -> dict[str, Any]:
    """Every swing of the trial under `params`, laws (5.5)–(5.9) in (5.4): `predict_basis` on the
    trial's samples and their analysis (`analyze(samples)` unless given)."""
    analysis = analysis or analyze(samples)
    if not analysis.strides:
        raise LogFormatError("no_strides", "the log has no complete stride to predict on: "
                             + "; ".join(analysis.warnings or ("no gait events",)), field="axial_force_n")
    columns = {"t_s": samples.t_s, **samples.signals}
    basis = prediction_basis(columns, [stride.to_dict() for stride in analysis.strides], samples.device)
    return predict_basis(basis, params, configuration=configuration, drive_model=drive_model, limits=limits)
