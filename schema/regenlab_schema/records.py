"""Result records of a trial analysis: what `regenlab analyze --json` prints.

The JSON Schema of these records is `stride_record.schema.json` (one stride, its phases,
and the whole-trial record); a test keeps the two in agreement.  Energies are in joules
with the dissertation's sign convention (positive from the battery towards the joint,
regeneration negative); efficiencies are dimensionless and null where undefined.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


def _energy(what: str) -> Any:
    return Field(description=f"{what} [J]", json_schema_extra={"unit": "J"})


class PhaseEnergyRecord(_Record):
    """Duration and energies of one gait phase of one stride (Fig 5.2, Table 5.1)."""

    duration_s: float = Field(description="Phase duration [s]", json_schema_extra={"unit": "s"})
    joint_mech_j: float = _energy("Joint mechanical energy E_K, integral of P_K = τ_K·θ̇_K (5.1)")
    motor_mech_j: float = _energy("Motor mechanical energy E_M, integral of P_M = n(θ_K)·k·i·θ̇_K")
    electrical_j: float = _energy("Motor electrical energy E_E, integral of P_E (5.3); regeneration negative")
    battery_j: float = _energy("Battery energy, integral of V·I; charging negative")


class StridePhases(_Record):
    """The four phases of a stride (Table 5.1)."""

    stance_support: PhaseEnergyRecord = Field(description="Stance support: heel strike to start of late-stance flexion")
    stance_flexion: PhaseEnergyRecord = Field(description="Stance flexion: late stance, low gear, until toe-off")
    swing_flexion: PhaseEnergyRecord = Field(description="Swing flexion: toe-off to peak swing flexion")
    swing_extension: PhaseEnergyRecord = Field(description="Swing extension: peak swing flexion to heel strike")


def _efficiency(what: str) -> Any:
    return Field(description=f"{what}; null where undefined [1]", json_schema_extra={"unit": "1"})


class StrideRecord(_Record):
    """One stride (heel strike to the next heel strike) of a measured or simulated trial."""

    index: int = Field(description="Stride number within the trial, from 0 [1]", json_schema_extra={"unit": "1"})
    t_start_s: float = Field(description="Heel-strike time starting the stride [s]", json_schema_extra={"unit": "s"})
    t_end_s: float = Field(description="Heel-strike time ending the stride [s]", json_schema_extra={"unit": "s"})
    duration_s: float = Field(description="Stride duration [s]", json_schema_extra={"unit": "s"})
    swing_duration_s: float = Field(description="Toe-off to heel strike [s]", json_schema_extra={"unit": "s"})
    walking_speed_m_s: float = Field(
        description="Walking speed estimate from mean stance shank angular velocity [m/s]",
        json_schema_extra={"unit": "m/s"},
    )
    peak_flexion_rad: float = Field(description="Peak swing knee flexion [rad]", json_schema_extra={"unit": "rad"})
    terminal_swing_velocity_rad_s: float = Field(
        description="Knee angular velocity at heel strike ending the swing [rad/s]",
        json_schema_extra={"unit": "rad/s"},
    )
    controller: str = Field(description="Label of the controller configuration active in this stride (text, no unit)")
    joint_mech_j: float = _energy("Joint mechanical energy E_K over the stride")
    motor_mech_j: float = _energy("Motor mechanical energy E_M over the stride")
    electrical_j: float = _energy("Motor electrical energy E_E over the stride (5.3); regeneration negative")
    battery_j: float = _energy("Battery energy over the stride; charging negative")
    clutch_j: float = _energy("Energy drawn by the clutches over the stride (section 5.4.4)")
    embedded_j: float = _energy("Energy drawn by the embedded system over the stride (section 5.4.4)")
    regen_efficiency: float | None = _efficiency("Regeneration efficiency E_E/E_K (Fig 5.11)")
    reverse_drive_efficiency: float | None = _efficiency("Reverse-drive efficiency E_M/E_K")
    motor_efficiency: float | None = _efficiency("Motor efficiency E_E/E_M")
    flags: list[str] = Field(description="Quality flags, e.g. short, long, stumble (text, no unit)")
    phases: StridePhases = Field(description="Per-phase durations and energies (units per field)")


class TrialAnalysisRecord(_Record):
    """Whole-trial analysis: every stride, free-form summary groups, and warnings."""

    strides: list[StrideRecord] = Field(description="Every complete stride, in time order (units per field)")
    summary: dict[str, Any] = Field(description="Free-form summary groups, each an object of named figures (units in the names)")
    warnings: list[str] = Field(description="Human-readable warnings, e.g. partial strides dropped (text, no unit)")
