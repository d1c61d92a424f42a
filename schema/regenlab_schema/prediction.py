"""Prediction on recorded strides (`regenlab_core.predict`): what a prediction is warned against
(the clinic's window of peak swing flexion and its limit of the knee's terminal extension
velocity), and the record it answers (`regenlab predict --json`, `POST /api/trials/{id}/predict`).
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .metadata import labelled
from .quantities import KneeFlexionRad, KneeVelocityLimitRadS


class PredictionLimits(BaseModel):
    """Limits a predicted swing is checked against; a stride outside them is a warning, not an error."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=labelled(
        peak_flexion_min_rad=("lowest peak swing flexion", "θ_peak,min"),
        peak_flexion_max_rad=("highest peak swing flexion", "θ_peak,max"),
        terminal_velocity_max_rad_s=("highest terminal extension speed", "|θ̇_K|max")))

    peak_flexion_min_rad: KneeFlexionRad = Field(
        math.radians(55.0), description="Lowest predicted peak swing flexion without a warning [rad] (55°)")
    peak_flexion_max_rad: KneeFlexionRad = Field(
        math.radians(75.0), description="Highest predicted peak swing flexion without a warning [rad] (75°)")
    terminal_velocity_max_rad_s: KneeVelocityLimitRadS = Field(
        math.radians(250.0), description="Highest knee speed at the end of swing extension (the impact on "
                                         "the extension stop) without a warning [rad/s] (250 °/s)")

    @model_validator(mode="after")
    def _window_is_ordered(self) -> "PredictionLimits":
        if self.peak_flexion_min_rad >= self.peak_flexion_max_rad:
            raise ValueError(f"peak_flexion_min_rad = {self.peak_flexion_min_rad:g} must be below "
                             f"peak_flexion_max_rad = {self.peak_flexion_max_rad:g}")
        return self


def _record(**fields: tuple[str, str]) -> ConfigDict:
    return ConfigDict(frozen=True, extra="forbid", strict=True, json_schema_extra=labelled(**fields))


class PredictedPhaseEnergies(BaseModel):
    """Energies of one simulated swing phase, accounted as a measured stride's (5.1)–(5.3)."""

    model_config = _record(joint_mech_j=("joint energy", "E_K"), motor_mech_j=("motor energy", "E_M"),
                           electrical_j=("electrical energy", "E_E"))

    joint_mech_j: float = Field(description="Joint mechanical energy E_K, integral of P_K = τ_K·θ̇_K (5.1) [J]")
    motor_mech_j: float = Field(description="Motor mechanical energy E_M, integral of P_M = n(θ_K)·k·i·θ̇_K [J]")
    electrical_j: float = Field(description="Motor electrical energy E_E, integral of P_E (5.3); regeneration "
                                            "negative [J]")


class PredictedSwingPhases(BaseModel):
    """The two swing phases of a predicted stride (Table 5.1)."""

    model_config = _record(swing_flexion=("swing flexion", ""), swing_extension=("swing extension", ""))

    swing_flexion: PredictedPhaseEnergies = Field(description="Swing flexion: toe-off to peak swing flexion")
    swing_extension: PredictedPhaseEnergies = Field(description="Swing extension: peak swing flexion to heel strike")


class PredictedStride(BaseModel):
    """One recorded stride's swing re-simulated under other control-law parameters: (5.4) driven
    by the stride's own thigh motion, state at toe-off and walking speed."""

    model_config = _record(
        index=("stride", "#"), peak_flexion_rad=("peak flexion", "θ_K,max"),
        terminal_velocity_rad_s=("terminal swing velocity", "θ̇_K,HS"), swing_duration_s=("swing duration", "T_sw"),
        electrical_j=("swing electrical energy", "E_E"), saturated_samples=("saturated samples", "n_sat"),
        t_s=("time", "t"), knee_angle_rad=("knee angle", "θ_K"), damping_knee_nms_rad=("knee damping", "b_K"),
        damping_motor_nms_rad=("motor damping", "b_M"), commanded_damping_nms_rad=("commanded damping", "b*"))

    index: int = Field(description="Stride number within the trial, from 0 [1]")
    configuration: str = Field(description="Controller configuration simulated: the given one, or the stride's "
                                           "recorded controller (text, no unit)")
    flags: list[str] = Field(description="The recorded stride's quality flags (text, no unit)")
    peak_flexion_rad: float = Field(description="Predicted peak swing knee flexion [rad]")
    terminal_velocity_rad_s: float = Field(
        description="Predicted knee angular velocity at the end of swing extension: the impact on the extension "
                    "stop, or at heel strike [rad/s]")
    swing_duration_s: float = Field(description="Toe-off to heel strike, as recorded [s]")
    electrical_j: float = Field(description="Predicted electrical energy of swing flexion plus swing extension "
                                            "(5.3); regeneration negative [J]")
    saturated_samples: int = Field(description="Samples at which the command exceeds the passive drive's limit "
                                               "(k·n)²/R and is saturated [1]")
    phases: PredictedSwingPhases = Field(description="Energies per swing phase (units per field)")
    t_s: list[float] = Field(description="Sample times of the simulated swing, in the log's time [s]")
    knee_angle_rad: list[float] = Field(description="Predicted knee angle θ_K at each sample [rad]")
    damping_knee_nms_rad: list[float] = Field(
        description="Knee damping applied at each sample: the command after saturation [N·m·s/rad]")
    damping_motor_nms_rad: list[float] = Field(
        description="The applied damping at the motor, b_M = b_K / n(θ_K)² with the device's transmission (5.2), "
                    "at each sample [N·m·s/rad]")
    commanded_damping_nms_rad: list[float] = Field(
        description="Knee damping the control law commands at each sample, before saturation [N·m·s/rad]")


class PredictionSummary(BaseModel):
    """Predicted against recorded means over the strides predicted on."""

    model_config = _record(
        n_strides=("strides", "n"), mean_electrical_j=("mean swing electrical energy", "E_E"),
        recorded_mean_electrical_j=("recorded mean swing electrical energy", "E_E"),
        mean_peak_flexion_rad=("mean peak flexion", "θ_K,max"),
        recorded_mean_peak_flexion_rad=("recorded mean peak flexion", "θ_K,max"),
        n_saturated_strides=("saturated strides", "n_sat"))

    n_strides: int = Field(description="Strides predicted on [1]")
    mean_electrical_j: float | None = Field(description="Mean predicted swing electrical energy; null without "
                                                        "strides [J]")
    recorded_mean_electrical_j: float | None = Field(description="Mean recorded swing electrical energy of the same "
                                                                 "strides; null without strides [J]")
    mean_peak_flexion_rad: float | None = Field(description="Mean predicted peak swing flexion [rad]")
    recorded_mean_peak_flexion_rad: float | None = Field(description="Mean recorded peak swing flexion [rad]")
    n_saturated_strides: int = Field(description="Strides with at least one saturated sample [1]")


class PredictionRecord(BaseModel):
    """Every recorded swing of a trial re-simulated under other control-law parameters."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    strides: list[PredictedStride] = Field(description="Every complete stride of the trial, in time order")
    summary: PredictionSummary = Field(description="Predicted against recorded means")
    warnings: list[str] = Field(description="Saturation, and peak flexion or terminal extension velocity outside "
                                            "the limits, each naming its stride (text, no unit)")
