"""Control-law parameters of the ECT walking controller: dissertation Table 5.3 and the baseline
swing-extension ramp.  SI units inside (angles in rad; Table 5.3 gives degrees).

Every field carries two ranges.  Its type's physical bounds (`quantities`) say what the core can
compute with; its clinical range (`x-clinical-range` in the JSON Schema, `clinical_range(name)`)
is the narrower interval a revision saved for a patient must keep to.  Each clinical range is
written beside its field with where it comes from: Table 5.3's value, the sense of the law it
enters at the walking speeds of the protocol (0.8-1.2 m/s, section 5.4), and room for the
counterfactual changes the prediction is tested with (γ1 ± 30 %, δ_M × 0.5).
"""

from __future__ import annotations

import math
from typing import Any, get_type_hints

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .metadata import labelled
from .quantities import (
    Bounds,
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
    bounds_of,
)

CLINICAL_RANGE = "x-clinical-range"  #: JSON Schema keyword of a field's clinical range, [low, high]


def clinical(low: float, high: float) -> dict[str, Any]:
    """A field's `json_schema_extra`: its allowed range for clinical use, [low, high] in its unit."""
    return {CLINICAL_RANGE: [low, high]}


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

    # 5-100 N: below ~5 N the load cell's noise crosses the threshold in swing; above 100 N (an eighth
    # of the participant's weight) toe-off is declared while the foot still bears load.
    axial_force_f0_n: AxialForceN = Field(20.0, description="F0: toe-off axial load threshold, (5.6) [N] (Table 5.3)",
                                          json_schema_extra=clinical(5.0, 100.0))
    # 150-1000 N: Table 5.3's 400 N is about half the 85 kg participant's weight (section 5.4); the
    # (5.6) blend needs F1 well above F0 and reached in every stance, so at most about 1.2 body weights.
    axial_force_f1_n: AxialForceN = Field(400.0, description="F1: full stance-flexion load, (5.6) [N] (Table 5.3)",
                                          json_schema_extra=clinical(150.0, 1000.0))
    # −1 to 1: sat(β0 + β1·w, 0, 1) of (5.5) is a fraction of MPT damping; an offset beyond ±1 pins it
    # at 0 or 1 at every walking speed, so β1 no longer acts (Table 5.3: 0).
    stance_beta0: MptFractionOffset = Field(
        0.0, description="β0: offset of the stance MPT fraction, (5.5) [-] (Table 5.3)",
        json_schema_extra=clinical(-1.0, 1.0)
    )
    # 0-1.5 (m/s)⁻¹: Table 5.3's 1 gives 0.8-1.2 of MPT over 0.8-1.2 m/s (saturating at 1); a negative
    # gain would brake slow walking hardest, against the law's intent; 1.5 saturates from 0.67 m/s.
    stance_beta1_s_per_m: MptFractionPerSpeedSPerM = Field(
        1.0, description="β1: speed gain of the stance MPT fraction, (5.5) [(m/s)⁻¹]",
        json_schema_extra=clinical(0.0, 1.5)
    )
    # −1.5 to 0.5 N·m·s/rad: with γ1 in its range it keeps γ0 + γ1·w of (5.7) between 0 (the knee swinging
    # free) and about 2.3 N·m·s/rad at 0.8-1.2 m/s; Table 5.3: −0.6.
    flexion_gamma0_nms_rad: DampingOffsetNmsRad = Field(
        -0.6, description="γ0: baseline flexion damping offset, (5.7) [N·m·s/rad]",
        json_schema_extra=clinical(-1.5, 0.5)
    )
    # 0.3-1.8: a third to twice Table 5.3's 0.9, so flexion damping rises with walking speed as in
    # (5.7) and Fig 5.9; γ1 ± 30 % (the prediction's test) is inside.
    flexion_gamma1_nms_rad_per_m_s: DampingPerSpeed = Field(
        0.9, description="γ1: baseline flexion damping speed gain, (5.7) [(N·m·s/rad)/(m/s)]",
        json_schema_extra=clinical(0.3, 1.8)
    )
    # 0.2-2: a fifth to twice Table 5.3's 1, so δ_M·w of (5.9) stops extension at 0.16-2.4 N·m·s/rad
    # over 0.8-1.2 m/s; below it the knee hits the extension stop hard; δ_M × 0.5 is inside.
    extension_delta_m_nms_rad_per_m_s: TerminalDampingPerSpeed = Field(
        1.0, description="δ_M: terminal extension damping per walking speed, (5.9) [(N·m·s/rad)/(m/s)]",
        json_schema_extra=clinical(0.2, 2.0)
    )
    # 10-50°: with δ1 in its range the (5.9) onset θ_peak − δ1·w − δ0 lies from above the peak (damping
    # from the very start of extension) to 50° below it (a late ramp); Table 5.3: 30°.
    extension_delta0_rad: AngleOffsetRad = Field(
        math.radians(30.0), description="δ0: extension onset offset below peak flexion, (5.9) [rad] (30°)",
        json_schema_extra=clinical(math.radians(10.0), math.radians(50.0))
    )
    # −40 to 0 °/(m/s): Table 5.3's −20 °/(m/s) starts the (5.9) ramp earlier in extension the faster
    # the walk (onset raised 16-24° at 0.8-1.2 m/s); a positive gain would reverse that; −40 doubles it.
    extension_delta1_rad_per_m_s: AnglePerSpeedRadPerMS = Field(
        math.radians(-20.0), description="δ1: extension onset speed gain, (5.9) [rad/(m/s)] (−20°/(m/s))",
        json_schema_extra=clinical(math.radians(-40.0), 0.0)
    )
    # 10-45°: the baseline ramp starts late in extension (Fig 5.6), well below the (5.9) onset (about
    # 55° with Table 5.3 at 1 m/s) and before the knee nears the extension stop; not in Table 5.3 (README).
    baseline_extension_onset_knee_angle_rad: KneeFlexionRad = Field(
        math.radians(25.0),
        description="Baseline swing extension: knee angle below which the motor is switched on [rad] "
        "(later in extension than the (5.9) onset; not given by the dissertation, README)",
        json_schema_extra=clinical(math.radians(10.0), math.radians(45.0))
    )
    # 5-100 ms: a "fast first-order exponential" (section 5.3.4.3) within a swing extension of
    # about 0.2 s; not in Table 5.3.
    baseline_extension_time_constant_s: TimeConstantS = Field(
        0.02, description="Baseline swing extension: time constant of the first-order rise of damping [s]",
        json_schema_extra=clinical(0.005, 0.1)
    )
    # 0.3-2 N·m·s/rad: above δ_M·w of (5.9) as section 5.3.4.3 says of the baseline, and not far above
    # what the drive's short-circuit limit (k·n)²/R allows at the end of swing; not in Table 5.3.
    baseline_extension_terminal_damping_nms_rad: DampingNmsRad = Field(
        1.1,
        description="Baseline swing extension: knee damping the rise tends to [N·m·s/rad] (above δ_M·w of (5.9) up to "
        "1.1 m/s with the defaults; not given by the dissertation, README; "
        "the drive's short-circuit limit (k·n)²/R caps it)",
        json_schema_extra=clinical(0.3, 2.0)
    )

    @model_validator(mode="after")
    def _loads_ordered(self) -> "ControllerParams":
        if self.axial_force_f1_n <= self.axial_force_f0_n:
            raise ValueError(
                f"axial_force_f1_n = {self.axial_force_f1_n:g} N must exceed axial_force_f0_n = "
                f"{self.axial_force_f0_n:g} N, or (5.6) divides by zero"
            )
        return self


def clinical_range(name: str) -> Bounds:
    """The clinical range of a `ControllerParams` field, in the unit of its physical bounds."""
    extra = ControllerParams.model_fields[name].json_schema_extra
    assert isinstance(extra, dict), name
    low, high = extra[CLINICAL_RANGE]  # type: ignore[misc]
    unit = bounds_of(get_type_hints(ControllerParams, include_extras=True)[name]).unit
    return Bounds(float(low), float(high), unit)


def outside_clinical_range(params: ControllerParams) -> list[tuple[str, float, Bounds]]:
    """(field, value, clinical range) of every value outside its clinical range, in field order."""
    return [(name, getattr(params, name), clinical_range(name)) for name in ControllerParams.model_fields
            if getattr(params, name) not in clinical_range(name)]
