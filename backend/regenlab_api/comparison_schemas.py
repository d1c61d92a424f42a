"""Request model of `POST /api/comparisons`; the answer is the contract's
`regenlab_schema.comparison.ComparisonRecord`, built by the core.

The bounds are the core's: a walking-speed bin width within `SpeedBinWidthMS`, a discard count
within `MAX_DISCARD_AFTER_SWITCH`, at most `MAX_GROUP_TRIALS` trials in a group (each listed
once), so one request stays within a second or so of CPU.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from regenlab_core.comparison import MAX_DISCARD_AFTER_SWITCH
from regenlab_core.stride_groups import DEFAULT_DISCARD_AFTER_SWITCH
from regenlab_schema.comparison import TimeBase
from regenlab_schema.metadata import labelled
from regenlab_schema.quantities import SpeedBinWidthMS

MAX_GROUP_TRIALS = 20  #: trials in one group (several trials of one patient)

TrialId = Annotated[str, Field(min_length=1, max_length=64, description="Id of one of the clinic's analysed trials")]
ControllerLabel = Annotated[str, Field(min_length=1, max_length=200,
                                       description="Controller label as the log records it, e.g. 'baseline'")]


def _each_once(trial_ids: list[str]) -> list[str]:
    twice = sorted({trial_id for trial_id in trial_ids if trial_ids.count(trial_id) > 1})
    if twice:
        raise ValueError(f"each trial once: listed twice {', '.join(twice)}")
    return trial_ids


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True)


class GroupIn(_In):
    """A group of strides: those of the trials (of one patient), only those of `controller` if given."""

    trial_ids: Annotated[list[TrialId], AfterValidator(_each_once)] = Field(
        min_length=1, max_length=MAX_GROUP_TRIALS, description="The group's trials, each once")
    controller: ControllerLabel | None = Field(None, description="Only strides of this controller; null: every stride")


class ComparisonIn(_In):
    """Two groups to compare (b against a), and how to form and bin them."""

    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True,
                              json_schema_extra=labelled(
                                  discard_after_switch=("strides discarded after a switch", "N_d"),
                                  speed_bin_m_s=("speed bin width", "Δw")))

    a: GroupIn = Field(description="Group a, the reference")
    b: GroupIn = Field(description="Group b, compared with a")
    discard_after_switch: int = Field(
        DEFAULT_DISCARD_AFTER_SWITCH, ge=0, le=MAX_DISCARD_AFTER_SWITCH,
        description="Strides ignored after each controller switch (3 in the dissertation's protocol) [1]")
    speed_bin_m_s: SpeedBinWidthMS = Field(0.1, description="Width of the walking-speed bins [m/s]")
    time_base: TimeBase = Field("stride", description="Average strides over percent of stride, or aligned at toe-off")
