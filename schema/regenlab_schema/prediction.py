"""What a prediction on recorded strides is warned against: the clinic's window of peak swing
flexion and its limit of the knee's terminal extension velocity (`regenlab_core.predict`)."""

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
