"""A parameter suggestion's record (`regenlab_core.optimal.suggestion.suggestion_record`): the
control laws (5.7)/(5.8) and (5.9) fitted to the optimal swing of Appendix II within their
clinical ranges, set beside the current parameters and the baseline laws, with the optima's
trajectories for Figs 5.4–5.5-style plots."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .control import ControllerParams


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class SuggestionParameters(_Record):
    current: ControllerParams = Field(description="The patient's parameters the suggestion is set beside")
    fitted: ControllerParams = Field(description="The laws as fitted without regard to the clinical ranges")
    suggested: ControllerParams = Field(description="The laws fitted within their clinical ranges: the draft revision")


class ConstrainedParameter(_Record):
    """A value the unconstrained fit put outside its clinical range, and the one suggested
    instead (from the fit within the ranges, or the range's nearer end)."""

    name: str
    fitted: float = Field(description="The unconstrained fit's value (the field's unit)")
    suggested: float = Field(description="The value suggested instead, inside the clinical range")
    clinical_range: tuple[float, float] = Field(description="[low, high] (the field's unit)")


class SwingFigures(_Record):
    """Per phase of swing: the predicted electrical energy (negative = regenerated), peak flexion
    and terminal knee velocity."""

    swing_flexion_electrical_j: float = Field(description="Swing flexion electrical energy (5.3) [J]")
    swing_extension_electrical_j: float = Field(description="Swing extension electrical energy (5.3) [J]")
    swing_electrical_j: float = Field(description="Both phases [J]")
    peak_flexion_rad: float = Field(description="Peak knee flexion, the end of swing flexion [rad]")
    terminal_knee_velocity_rad_s: float = Field(description="Knee velocity at heel strike [rad/s]")


class SuggestionFigures(_Record):
    """One case's figures: a reference-gait speed, or the mean over the recorded strides."""

    case: str
    walking_speed_m_s: float = Field(description="The speed, or the strides' mean speed [m/s]")
    n_strides: int
    suggested: SwingFigures
    current: SwingFigures
    baseline: SwingFigures = Field(description="The baseline laws (5.7) with the baseline extension ramp")


class FailedCase(_Record):
    """A stride or speed left out of the fit, and why (a shooting that did not converge: its residual)."""

    case: str
    phase: str | None
    error: str
    boundary_error: float | None = Field(
        description="Sum of squared errors of (5.29) where the shooting stopped (null: not finite, or not shot)")


class OptimalPhaseTrace(_Record):
    """One phase's optimum beside the nominal knee motion (Figs 5.4–5.5), downsampled."""

    case: str
    phase: str
    walking_speed_m_s: float = Field(description="[m/s]")
    t_s: list[float] = Field(description="Time since the phase began [s]")
    knee_angle_rad: list[float] = Field(description="Under the optimal current [rad]")
    nominal_knee_angle_rad: list[float] | None = Field(description="The reference gait's or the recorded one [rad]")
    knee_velocity_rad_s: list[float] = Field(description="[rad/s]")
    nominal_knee_velocity_rad_s: list[float] | None = Field(description="[rad/s]")
    current_a: list[float] = Field(description="The optimal current (5.30) [A]")
    motor_damping_nms_rad: list[float | None] = Field(description="B*/n² at the motor (null where θ̇_K = 0) [N·m·s/rad]")
    energy_j: float = Field(description="Electrical energy of the phase under the optimum [J]")
    boundary_error: float = Field(description="The shooting's sum of squared errors of (5.29)")
    iterations: int = Field(description="Integrations the shooting took")


class OptimalCase(_Record):
    case: str
    phases: list[OptimalPhaseTrace]


class SuggestionRecord(_Record):
    """What a `suggest` job computes, and the draft revision it made."""

    source: Literal["trials", "reference"]
    parameters: SuggestionParameters
    constrained: list[ConstrainedParameter] = Field(
        description="Every value the unconstrained fit put outside its clinical range")
    figures: list[SuggestionFigures]
    cases_solved: int
    cases_failed: list[FailedCase]
    b_e_nms_rad: float = Field(description="B_E = k²/R at the motor: the regenerating band is 0 < B < B_E [N·m·s/rad]")
    optima: list[OptimalCase] = Field(description="The first solved cases' optimal trajectories")
    revision_id: str | None = Field(None, description="The draft revision made of `parameters.suggested`")
