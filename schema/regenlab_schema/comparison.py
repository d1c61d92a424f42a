"""The comparison of two groups of strides: what `POST /api/comparisons` answers and
`regenlab compare --json` prints (`regenlab_core.comparison.compare` builds it).

A compared field is a stride field (`electrical_j`) or `<phase>.<field>`
(`swing_flexion.electrical_j`), as in the trial summary; its label, symbol and unit are in
`fields`.  A mean, SD, interval or difference is in its field's unit, a trend slope in the
field's unit per m/s.  Differences are group b minus group a.  A figure the data cannot give
(an SD or interval of one stride, a test with a group of fewer than two strides or no
spread) is null.  Numbers whose unit is not the one their name ends in (`mean_a` is not in
amperes) carry no `x-unit`: their unit is the row's field's.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .metadata import labelled

TimeBase = Literal["stride", "toe_off"]


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


def _shown(**fields: tuple[str, str]) -> ConfigDict:
    return ConfigDict(frozen=True, extra="forbid", strict=True, json_schema_extra=labelled(**fields))


Interval = list[float]  #: [low, high] of a 95 % confidence interval


class FieldInfo(_Record):
    """How a compared field is shown: label, symbol and SI unit, from the stride record's metadata."""

    label: str = Field(description="Short name, e.g. 'swing flexion electrical energy' (text, no unit)")
    symbol: str = Field(description="Symbol in the dissertation's notation, e.g. 'E_E' (text, no unit)")
    unit: str = Field(description="SI unit of the field's values, '1' when dimensionless (text, no unit)")


class FieldStats(_Record):
    """One field over a group of strides: n (strides with a value), mean, sample SD (ddof = 1)
    and the 95 % t-interval of the mean, in the field's unit."""

    n: int = Field(description="Strides with a value of this field [1]")
    mean: float | None = Field(description="Mean; null without values (field's unit)")
    sd: float | None = Field(description="Sample standard deviation; null below two values (field's unit)")
    ci95: Interval | None = Field(description="95 % confidence interval of the mean [low, high]; null below two "
                                              "values (field's unit)")


class GroupStats(_Record):
    """Every compared field over a set of strides."""

    model_config = _shown(n=("strides", "n"))

    n: int = Field(description="Strides [1]")
    fields: dict[str, FieldStats] = Field(description="Per compared field, in field order (units per field)")


class TrialBinMembers(_Record):
    """Which of one trial's compared strides (by stride index) fall in a walking-speed bin."""

    trial_id: str = Field(description="The trial (its id in the service, the log's path on the command line)")
    included: list[int] = Field(description="Indices of the trial's compared strides in the bin, in stride order [1]")


class SpeedBinStats(GroupStats):
    """Every compared field over the strides of one walking-speed bin, and which strides those are."""

    model_config = _shown(speed_bin_m_s=("walking-speed bin", "w"), n=("strides", "n"))

    speed_bin_m_s: float = Field(description="Centre of the bin [m/s]: speeds within half a bin width of it")
    trials: list[TrialBinMembers] = Field(
        description="The bin's strides per trial: the trials of the group with a stride in the bin, in the group's "
                    "trial order; their included lists together hold the bin's n strides (stride indices)")


class Trend(_Record):
    """Least-squares line of a field against walking speed, field = intercept + slope·w."""

    n: int = Field(description="Strides on the line [1]")
    slope: float | None = Field(description="Slope (field's unit per m/s); null below two distinct speeds")
    intercept: float | None = Field(description="Value at w = 0 (field's unit); null with the slope")
    slope_ci95: Interval | None = Field(description="95 % confidence interval of the slope (t, n − 2); null below "
                                                    "three strides (field's unit per m/s)")


class TrialMembers(_Record):
    """Which strides of one trial (by stride index) a group holds and which it left out."""

    trial_id: str = Field(description="The trial (its id in the service, the log's path on the command line)")
    name: str = Field(description="The trial's file name (text, no unit)")
    included: list[int] = Field(description="Indices of the strides the statistics stand on [1]")
    discarded_after_switch: list[int] = Field(
        description="Indices of strides among the first after a controller switch, discarded [1]")
    flagged: list[int] = Field(description="Indices of strides the analysis flagged, left out [1]")


class GroupDefinition(_Record):
    """What a group is: the strides of these trials, only those of `controller` if it is given."""

    controller: str | None = Field(description="Controller label the strides must carry; null: every stride")
    trials: list[TrialMembers] = Field(description="The group's trials, in the order asked for")


class ComparisonGroup(_Record):
    """One group: its definition, its counts, its statistics overall and per walking-speed bin,
    and the trend lines of its energies against walking speed."""

    model_config = _shown(n_selected=("strides selected", "N"),
                          n_discarded_after_switch=("strides discarded after a switch", "N_d"),
                          n_flagged=("strides flagged", "N_f"), n=("strides compared", "n"))

    definition: GroupDefinition = Field(description="Trials, controller and the strides kept and left out")
    n_selected: int = Field(description="Strides of the trials (and controller) before any exclusion [1]")
    n_discarded_after_switch: int = Field(description="Strides discarded after a controller switch [1]")
    n_flagged: int = Field(description="Flagged strides left out (not counting discarded ones) [1]")
    excluded_by_flag: dict[str, int] = Field(
        description="Flagged strides per flag; a stride with two flags counts under both [1]")
    n: int = Field(description="Strides compared: selected, less discarded and flagged ones [1]")
    controllers: list[str] = Field(description="Controller labels among the compared strides (text, no unit)")
    overall: GroupStats = Field(description="Every compared stride (units per field)")
    speed_bins: list[SpeedBinStats] = Field(description="By walking-speed bin, in speed order (units per field)")
    trends: dict[str, Trend] = Field(description="Per energy field, its line against walking speed (units per field)")


class ComparisonGroups(_Record):
    a: ComparisonGroup = Field(description="Group a, the reference (units per field)")
    b: ComparisonGroup = Field(description="Group b, compared with a (units per field)")


class Difference(_Record):
    """One field, over all speeds or in one speed bin: the groups' means, mean_b − mean_a with
    its 95 % interval and the two-sided p-value of Welch's t-test (in the field's unit)."""

    speed_bin_m_s: float | None = Field(description="Centre of the walking-speed bin [m/s]; null: all speeds")
    field: str = Field(description="The compared field (see `fields`; text, no unit)")
    mean_a: float | None = Field(description="Mean of group a; null without values (field's unit)")
    mean_b: float | None = Field(description="Mean of group b; null without values (field's unit)")
    mean_diff: float | None = Field(description="mean_b − mean_a; null when either is (field's unit)")
    ci95: Interval | None = Field(description="95 % confidence interval of mean_diff (Welch–Satterthwaite); null "
                                              "when the test is undefined (field's unit)")
    welch_p: float | None = Field(description="Two-sided p-value of Welch's t-test; null when a group has fewer "
                                              "than two values or neither has spread [1]")
    n_a: int = Field(description="Strides of group a with a value [1]")
    n_b: int = Field(description="Strides of group b with a value [1]")


class ChannelAverage(_Record):
    """One channel's average stride: mean and SD band at each normalised instant."""

    mean: list[float | None] = Field(description="Mean at each instant of `stride_percent` (channel's unit)")
    sd: list[float | None] | None = Field(description="Sample SD at each instant; null below two strides "
                                                      "(channel's unit)")


class AverageStride(_Record):
    """The average stride of a set of strides, channel by channel."""

    model_config = _shown(n=("strides", "n"), toe_off_percent=("toe-off", "t_TO"))

    n: int = Field(description="Strides averaged [1]")
    toe_off_percent: float | None = Field(
        description="Toe-off in percent of the stride: the strides' mean, or where every stride's is put with the "
                    "toe_off time base; null without strides [1]")
    channels: dict[str, ChannelAverage] = Field(
        description="knee_angle_rad, commanded_damping_nms_rad, joint_power_w, motor_power_w, electrical_power_w, "
                    "battery_power_w: those the logs have (units in the names)")


class AverageStrideBin(AverageStride):
    model_config = _shown(speed_bin_m_s=("walking-speed bin", "w"), n=("strides", "n"),
                          toe_off_percent=("toe-off", "t_TO"))

    speed_bin_m_s: float = Field(description="Centre of the walking-speed bin [m/s]")


class GroupAverageStrides(_Record):
    overall: AverageStride = Field(description="Every compared stride of the group (units in the channel names)")
    speed_bins: list[AverageStrideBin] = Field(description="By walking-speed bin, in speed order")


class AverageStrideGroups(_Record):
    a: GroupAverageStrides = Field(description="Group a (units in the channel names)")
    b: GroupAverageStrides = Field(description="Group b (units in the channel names)")


class AverageStrides(_Record):
    """Average strides on a normalised time base with their SD bands (Fig 5.8)."""

    model_config = _shown(stride_percent=("time in stride", "t"))

    time_base: TimeBase = Field(description="'stride': percent of each stride from heel strike; 'toe_off': stance "
                                            "and swing stretched so that toe-off falls at `toe_off_percent`")
    stride_percent: list[float] = Field(description="The normalised instants, 0 to 100 % of the stride [1]")
    groups: AverageStrideGroups = Field(description="Per group (units in the channel names)")


class ComparisonSettings(_Record):
    """How the groups were formed and binned."""

    model_config = _shown(discard_after_switch=("strides discarded after a switch", "N_d"),
                          speed_bin_m_s=("speed bin width", "Δw"))

    discard_after_switch: int = Field(description="Strides ignored after each controller switch [1]")
    speed_bin_m_s: float = Field(description="Width of the walking-speed bins [m/s]")
    time_base: TimeBase = Field(description="Time base of the average strides")


class ComparisonRecord(_Record):
    """Group b compared with group a: per-group statistics, their differences, average strides."""

    groups: ComparisonGroups = Field(description="The two groups (units per field)")
    differences: list[Difference] = Field(
        description="Every compared field over all speeds, then per speed bin of either group (units per field)")
    average_strides: AverageStrides = Field(description="Average strides with SD bands (units in the channel names)")
    settings: ComparisonSettings = Field(description="Discard rule, speed bins and time base used")
    fields: dict[str, FieldInfo] = Field(description="Label, symbol and unit of every compared field, in field order")
