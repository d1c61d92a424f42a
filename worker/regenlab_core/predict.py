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
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams, PwmDriveParams
from regenlab_schema.prediction import PredictionLimits

from . import control
from .analysis import TrialAnalysis, analyze
from .errors import LogFormatError, ParameterError
from .gait import StrideSegmentation, segment_strides
from .reference_gait import ReferenceStride, reference_stride
from .samples import TrialSamples
from .simulate import SwingInputs, SwingResult, simulate_swing

FloatArray = npt.NDArray[np.float64]

SIMULATION_RATE_HZ = 1000.0  #: the generator's and the reference model's integration rate
SWING_PHASES = ("swing_flexion", "swing_extension")
_PHASE_ENERGIES = ("joint_mech_j", "motor_mech_j", "electrical_j")


@dataclass(frozen=True)
class RecordedSwing:
    """One stride's swing as the log gives it: exogenous inputs of (5.4) and its label."""

    index: int
    configuration: str
    inputs: SwingInputs
    t_toe_off_s: float
    flags: tuple[str, ...]


@lru_cache(maxsize=512)
def _reference(walking_speed_m_s: float) -> ReferenceStride:
    return reference_stride(walking_speed_m_s, sample_rate_hz=SIMULATION_RATE_HZ)


def _thigh_motion(samples: TrialSamples) -> tuple[FloatArray, FloatArray]:
    """Thigh angle and velocity: θ_T = θ_S + θ_K (DESIGN conventions), the logged thigh angle
    where there is one."""
    logged = samples.get("thigh_angle_rad")
    angle = samples["shank_angle_rad"] + samples["knee_angle_rad"] if logged is None else logged
    return angle, samples["shank_velocity_rad_s"] + samples["knee_velocity_rad_s"]


def recorded_swings(samples: TrialSamples, analysis: TrialAnalysis, seg: StrideSegmentation,
                    configuration: str | None = None) -> list[RecordedSwing]:
    """The exogenous inputs of (5.4) over the swing (toe-off to heel strike) of every complete
    stride, with the configuration (Fig 5.7(b)) it is to be simulated under: `configuration`, or the stride's recorded controller label."""
    if configuration is not None:
        control.configuration(configuration)
    thigh_angle, thigh_velocity = _thigh_motion(samples)
    t = samples.t_s
    swings = []
    for stride, first, last in zip(analysis.strides, seg.toe_off_idx, seg.end_idx):
        label = configuration or stride.controller
        if label not in control.CONFIGURATIONS:
            raise ParameterError("configuration", f"stride {stride.index} was recorded with controller {label!r}, "
                                 f"which RegenLab cannot simulate; give a configuration, one of "
                                 f"{sorted(control.CONFIGURATIONS)}")
        window = slice(int(first), int(last) + 1)
        since_toe_off = t[window] - t[first]
        ref = _reference(round(stride.walking_speed_m_s, 3))
        ref_since = ref.t_s[ref.toe_off_index:] - ref.t_s[ref.toe_off_index]
        accel = {axis: np.interp(since_toe_off, ref_since, getattr(ref, f"knee_accel_{axis}_m_s2")[ref.toe_off_index:])
                 for axis in ("x", "y")}
        inputs = SwingInputs(
            t_s=since_toe_off, thigh_angle_rad=thigh_angle[window], thigh_velocity_rad_s=thigh_velocity[window],
            knee_accel_x_m_s2=accel["x"], knee_accel_y_m_s2=accel["y"],
            initial_knee_angle_rad=float(samples["knee_angle_rad"][first]),
            initial_knee_velocity_rad_s=float(samples["knee_velocity_rad_s"][first]),
            walking_speed_m_s=stride.walking_speed_m_s)
        swings.append(RecordedSwing(stride.index, label, inputs, float(t[first]), stride.flags))
    return swings


def _simulated(swings: list[RecordedSwing], samples: TrialSamples, params: ControllerParams,
               drive_model: PwmDriveParams | None) -> dict[int, tuple[SwingResult, int]]:
    """Each stride's index → (the batch result it is a row of, its row), one batch per configuration."""
    out: dict[int, tuple[SwingResult, int]] = {}
    for label in sorted({swing.configuration for swing in swings}):
        group = [swing for swing in swings if swing.configuration == label]
        longest_s = max(float(swing.inputs.t_s[-1]) for swing in group)
        n_steps = int(math.ceil(longest_s * SIMULATION_RATE_HZ)) + 1
        batch = SwingInputs.stack([swing.inputs for swing in group], n_steps=n_steps)
        result = simulate_swing(batch, label, samples.device, params, drive_model=drive_model)
        out.update({swing.index: (result, row) for row, swing in enumerate(group)})
    return out


def _stride_record(swing: RecordedSwing, result: SwingResult, row: int) -> dict[str, Any]:
    phases = {name: {field: float(np.asarray(getattr(getattr(result, name), field))[row]) for field in _PHASE_ENERGIES}
              for name in SWING_PHASES}
    t = np.asarray(result.t_s)[row]
    return {
        "index": swing.index,
        "configuration": swing.configuration,
        "flags": list(swing.flags),
        "peak_flexion_rad": float(result.peak_flexion_rad[row]),
        "terminal_velocity_rad_s": float(result.terminal_knee_velocity_rad_s[row]),
        "swing_duration_s": float(t[-1] - t[0]),
        "electrical_j": phases["swing_flexion"]["electrical_j"] + phases["swing_extension"]["electrical_j"],
        "saturated_samples": int(result.n_saturated[row]),
        "phases": phases,
        "t_s": (t + swing.t_toe_off_s).tolist(),
        "knee_angle_rad": np.asarray(result.knee_angle_rad)[row].tolist(),
        "damping_knee_nms_rad": np.asarray(result.knee_damping_nms_rad)[row].tolist(),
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


def _summary(strides: list[dict[str, Any]], recorded: TrialAnalysis) -> dict[str, Any]:
    by_index = {stride.index: stride for stride in recorded.strides}

    def recorded_swing_electrical(k: int) -> float:
        phases = by_index[k].phases
        return phases["swing_flexion"].electrical_j + phases["swing_extension"].electrical_j

    def mean(values: list[float]) -> float | None:
        return float(np.mean(values)) if values else None

    return {
        "n_strides": len(strides),
        "electrical_j_mean": mean([s["electrical_j"] for s in strides]),
        "recorded_electrical_j_mean": mean([recorded_swing_electrical(s["index"]) for s in strides]),
        "peak_flexion_rad_mean": mean([s["peak_flexion_rad"] for s in strides]),
        "recorded_peak_flexion_rad_mean": mean([by_index[s["index"]].peak_flexion_rad for s in strides]),
        "n_saturated_strides": sum(1 for s in strides if s["saturated_samples"]),
    }


def predict_trial(samples: TrialSamples, params: ControllerParams, *, configuration: str | None = None,
                  drive_model: PwmDriveParams | None = None, limits: PredictionLimits = PredictionLimits(),
                  analysis: TrialAnalysis | None = None) -> dict[str, Any]:
    """Every swing of the trial under `params` (laws (5.5)–(5.9) in (5.4), with (5.1)–(5.3) or
    the passive PWM drive): `{"strides": [...], "summary": {...}, "warnings": [...]}`, the
    stride records of `regenlab_schema.prediction`.  Electrical energy is swing flexion plus
    swing extension; the recorded stride's is in the summary beside the predicted one."""
    analysis = analysis or analyze(samples)
    seg = segment_strides(samples)
    if not len(seg):
        raise LogFormatError("no_strides", "the log has no complete stride to predict on: "
                             + "; ".join(analysis.warnings or ("no gait events",)), field="axial_force_n")
    swings = recorded_swings(samples, analysis, seg, configuration)
    simulated = _simulated(swings, samples, params, drive_model)
    strides = [_stride_record(swing, *simulated[swing.index]) for swing in swings]
    warnings = [warning for record in strides for warning in _warnings(record, limits)]
    return {"strides": strides, "summary": _summary(strides, analysis), "warnings": warnings}
