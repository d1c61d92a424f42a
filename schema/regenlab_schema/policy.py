"""A clinic's policy for approving parameter revisions: whether two people must be involved, and
the limits a revision's predicted swings must keep to over the patient's recorded strides."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .metadata import labelled
from .prediction import PredictionLimits
from .quantities import SwingDurationS


class ClinicPolicy(BaseModel):
    """What approving a revision needs in one clinic (the defaults until an admin sets it)."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_serialization_defaults_required=True,
                              json_schema_extra=labelled(
                                  swing_duration_min_s=("shortest swing", "t_sw,min"),
                                  swing_duration_max_s=("longest swing", "t_sw,max")))

    two_person_approval: bool = Field(False, description="The approver of a revision must not be its author")
    prediction_limits: PredictionLimits = Field(
        default_factory=PredictionLimits,
        description="Peak swing flexion window and terminal extension speed limit of the predicted swings")
    swing_duration_min_s: SwingDurationS = Field(
        0.3, description="Shortest predicted swing, toe-off to heel strike [s] (Fig 5.9: about 0.4-0.5 s)")
    swing_duration_max_s: SwingDurationS = Field(
        0.7, description="Longest predicted swing, toe-off to heel strike [s] (Fig 5.9: about 0.4-0.5 s)")

    @model_validator(mode="after")
    def _swing_window_is_ordered(self) -> ClinicPolicy:
        if self.swing_duration_min_s >= self.swing_duration_max_s:
            raise ValueError(f"swing_duration_min_s = {self.swing_duration_min_s:g} s must be below "
                             f"swing_duration_max_s = {self.swing_duration_max_s:g} s")
        return self
