"""Result records of a trial analysis: what `regenlab analyze --json` prints.

The JSON Schema of these records, `stride_record.schema.json` (one stride, its phases, the
whole-trial record and the summary), is written from these models (`regenlab_schema.json_schemas`).
Energies are in joules with the dissertation's sign convention (positive from the battery
towards the joint, regeneration negative); efficiencies are dimensionless and null where
undefined.  Each model names its numbers' labels and symbols (`metadata.labelled`); their units
are the ones their names end in.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from .metadata import labelled

_ENERGIES = {"joint_mech_j": ("joint energy", "E_K"), "motor_mech_j": ("motor energy", "E_M"),
             "electrical_j": ("electrical energy", "E_E"), "battery_j": ("battery energy", "E_B")}


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


def _shown(**fields: tuple[str, str]) -> ConfigDict:
    return ConfigDict(json_schema_extra=labelled(**fields))


def _energy(what: str) -> Any:
    return Field(description=f"{what} [J]")


class PhaseEnergyRecord(_Record):
    """Duration and energies of one gait phase of one stride (Fig 5.2, Table 5.1)."""

    model_config = _shown(duration_s=("duration", "T"), **_ENERGIES)

    duration_s: float = Field(description="Phase duration [s]")
    joint_mech_j: float = _energy("Joint mechanical energy E_K, integral of P_K = τ_K·θ̇_K (5.1)")
    motor_mech_j: float = _energy("Motor mechanical energy E_M, integral of P_M = n(θ_K)·k·i·θ̇_K")
    electrical_j: float = _energy("Motor electrical energy E_E, integral of P_E (5.3); regeneration negative")
    battery_j: float = _energy("Battery energy, integral of V·I; charging negative")


class StridePhases(_Record):
    """The four phases of a stride (Table 5.1)."""

    model_config = _shown(stance_support=("stance support", ""), stance_flexion=("stance flexion", ""),
                          swing_flexion=("swing flexion", ""), swing_extension=("swing extension", ""))

    stance_support: PhaseEnergyRecord = Field(description="Stance support: heel strike to start of late-stance flexion")
    stance_flexion: PhaseEnergyRecord = Field(description="Stance flexion: late stance, low gear, until toe-off")
    swing_flexion: PhaseEnergyRecord = Field(description="Swing flexion: toe-off to peak swing flexion")
    swing_extension: PhaseEnergyRecord = Field(description="Swing extension: peak swing flexion to heel strike")


def _efficiency(what: str) -> Any:
    return Field(description=f"{what}; null where undefined [1]")


class StrideRecord(_Record):
    """One stride (heel strike to the next heel strike) of a measured or simulated trial."""

    model_config = _shown(
        index=("stride", "#"), t_start_s=("start", "t_0"), t_end_s=("end", "t_1"), duration_s=("duration", "T"),
        swing_duration_s=("swing duration", "T_sw"), walking_speed_m_s=("walking speed", "w"),
        peak_flexion_rad=("peak flexion", "θ_K,max"),
        terminal_swing_velocity_rad_s=("terminal swing velocity", "θ̇_K,HS"),
        **_ENERGIES, clutch_j=("clutch energy", "E_C"), embedded_j=("embedded-system energy", "E_ES"),
        regen_efficiency=("regeneration efficiency", "η_R"),
        reverse_drive_efficiency=("reverse-drive efficiency", "η_RD"), motor_efficiency=("motor efficiency", "η_M"))

    index: int = Field(description="Stride number within the trial, from 0 [1]")
    t_start_s: float = Field(description="Heel-strike time starting the stride [s]")
    t_end_s: float = Field(description="Heel-strike time ending the stride [s]")
    duration_s: float = Field(description="Stride duration [s]")
    swing_duration_s: float = Field(description="Toe-off to heel strike [s]")
    walking_speed_m_s: float = Field(description="Walking speed estimate from mean stance shank angular velocity [m/s]")
    peak_flexion_rad: float = Field(description="Peak swing knee flexion [rad]")
    terminal_swing_velocity_rad_s: float = Field(
        description="Knee angular velocity at heel strike ending the swing [rad/s]")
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
    summary: dict[str, Any] = Field(
        description="Free-form summary groups, each an object of named figures (units in the names); "
                    "`regenlab analyze` writes an AnalysisSummary")
    warnings: list[str] = Field(description="Human-readable warnings, e.g. partial strides dropped (text, no unit)")


class SummaryGroup(_Record):
    """One group of unflagged strides: their count and, per summarised field (a stride field such
    as `electrical_j`, or `<phase>.<field>` such as `swing_flexion.electrical_j`, its unit the
    one its name ends in), the mean and the sample standard deviation (ddof = 1)."""

    model_config = _shown(n=("strides", "n"))

    n: int = Field(description="Strides in the group [1]")
    mean: dict[str, float | None] = Field(
        description="Mean per field; null where no stride has a finite value (units per field name)")
    sd: dict[str, float | None] = Field(
        description="Sample standard deviation per field; null below two finite values (units per field name)")


class ControllerSummary(_Record):
    """The unflagged strides of one controller configuration: all of them, and by walking speed."""

    overall: SummaryGroup = Field(description="Every unflagged stride of the controller (units per field)")
    speed_bins: dict[str, SummaryGroup] = Field(
        description='By walking-speed bin, keyed by the bin centre in m/s ("1.0"), in speed order (units per field)')


class AnalysisSummary(_Record):
    """What `regenlab_core.summary.summarize` makes of a trial's strides: counts, and the
    unflagged strides grouped by controller and walking-speed bin."""

    model_config = _shown(bin_width_m_s=("speed bin width", "Δw"), n_strides=("strides", "N"),
                          n_included=("strides summarised", "N_in"), n_excluded=("strides left out", "N_out"))

    bin_width_m_s: float = Field(description="Width of the walking-speed bins [m/s]")
    n_strides: int = Field(description="Complete strides, flagged or not [1]")
    n_included: int = Field(description="Unflagged strides, the ones summarised [1]")
    n_excluded: int = Field(description="Flagged strides, left out of the groups [1]")
    excluded_by_flag: dict[str, int] = Field(
        description="Flagged strides per flag, in flag order; a stride with two flags counts under both [1]")
    controllers: dict[str, ControllerSummary] = Field(description="Per controller label, in label order "
                                                                  "(units per field)")
