"""Control-law parameters of the ECT walking controller: dissertation Table 5.3 and the baseline
swing-extension ramp.  SI units inside (angles in rad; Table 5.3 gives degrees).
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .metadata import labelled
from .quantities import (
    AnglePerSpeedRadPerMS,
    AngleOffsetRad,
    AxialForceN,
    DampingNmsRad,
    DampingOffsetNmsRad,
    DampingPerSpeed,
    KneeFlexionRad,
    MptFractionOffset,
    MptFractionPerSpeedSPerM,
    TerminalDampingPerSpeed,
    TimeConstantS,
)


class ControllerParams(BaseModel):
    """Parameters of the baseline (5.7) and optimised (5.5), (5.6), (5.8), (5.9) control laws."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=labelled(
        axial_force_f0_n=("toe-off load threshold", "F0"), axial_force_f1_n=("full stance-flexion load", "F1"),
        stance_beta0=("stance MPT fraction offset", "β0"),
        stance_beta1_s_per_m=("stance MPT fraction speed gain", "β1"),
        flexion_gamma0_nms_rad=("flexion damping offset", "γ0"),
        flexion_gamma1_nms_rad_per_m_s=("flexion damping speed gain", "γ1"),
        extension_delta_m_nms_rad_per_m_s=("terminal extension damping per speed", "δ_M"),
        extension_delta0_rad=("extension onset offset", "δ0"),
        extension_delta1_rad_per_m_s=("extension onset speed gain", "δ1"),
        baseline_extension_onset_knee_angle_rad=("baseline extension onset angle", "θ_on"),
        baseline_extension_time_constant_s=("baseline extension time constant", "T_ext"),
        baseline_extension_terminal_damping_nms_rad=("baseline extension terminal damping", "b_ext")),
        json_schema_serialization_defaults_required=True)

    axial_force_f0_n: AxialForceN = Field(20.0, description="F0: toe-off axial load threshold, (5.6) [N] (Table 5.3)")
    axial_force_f1_n: AxialForceN = Field(400.0, description="F1: full stance-flexion load, (5.6) [N] (Table 5.3)")
    stance_beta0: MptFractionOffset = Field(
        0.0, description="β0: offset of the stance MPT fraction, (5.5) [-] (Table 5.3)"
    )
    stance_beta1_s_per_m: MptFractionPerSpeedSPerM = Field(
        1.0, description="β1: speed gain of the stance MPT fraction, (5.5) [(m/s)⁻¹]"
    )
    flexion_gamma0_nms_rad: DampingOffsetNmsRad = Field(
        -0.6, description="γ0: baseline flexion damping offset, (5.7) [N·m·s/rad]"
    )
    flexion_gamma1_nms_rad_per_m_s: DampingPerSpeed = Field(
        0.9, description="γ1: baseline flexion damping speed gain, (5.7) [(N·m·s/rad)/(m/s)]"
    )
    extension_delta_m_nms_rad_per_m_s: TerminalDampingPerSpeed = Field(
        1.0, description="δ_M: terminal extension damping per walking speed, (5.9) [(N·m·s/rad)/(m/s)]"
    )
    extension_delta0_rad: AngleOffsetRad = Field(
        math.radians(30.0), description="δ0: extension onset offset below peak flexion, (5.9) [rad] (30°)"
    )
    extension_delta1_rad_per_m_s: AnglePerSpeedRadPerMS = Field(
        math.radians(-20.0), description="δ1: extension onset speed gain, (5.9) [rad/(m/s)] (−20°/(m/s))"
    )
    baseline_extension_onset_knee_angle_rad: KneeFlexionRad = Field(
        math.radians(25.0),
        description="Baseline swing extension: knee angle below which the motor is switched on [rad] "
        "(later in extension than the (5.9) onset; not given by the dissertation, README)",
    )
    baseline_extension_time_constant_s: TimeConstantS = Field(
        0.02, description="Baseline swing extension: time constant of the first-order rise of damping [s]"
    )
    baseline_extension_terminal_damping_nms_rad: DampingNmsRad = Field(
        1.1,
        description="Baseline swing extension: knee damping the rise tends to [N·m·s/rad] (above δ_M·w of (5.9) up to "
        "1.1 m/s with the defaults; not given by the dissertation, README; "
        "the drive's short-circuit limit (k·n)²/R caps it)",
    )

    @model_validator(mode="after")
    def _loads_ordered(self) -> "ControllerParams":
        if self.axial_force_f1_n <= self.axial_force_f0_n:
            raise ValueError(
                f"axial_force_f1_n = {self.axial_force_f1_n:g} N must exceed axial_force_f0_n = "
                f"{self.axial_force_f0_n:g} N, or (5.6) divides by zero"
            )
        return self
