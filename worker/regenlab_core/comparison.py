"""Two groups of strides compared, as dissertation section 5.4 does (Figs 5.8–5.13).

`compare(a, b)` selects each group (`stride_groups`: the discard-after-switch rule, flagged
strides left out and counted), then gives, as a JSON-ready dict of the shape of
`regenlab_schema.comparison.ComparisonRecord` (what `POST /api/comparisons` answers and
`regenlab compare --json` prints):

- `groups`: per group its definition and members, the counts, and for every stride field
  (`summary.summary_fields`: kinematics, energies, efficiencies, per-phase durations and
  energies) n, mean, SD and the 95 % interval of the mean, over all its strides and per
  walking-speed bin (`summary.speed_bin`: bins centred on multiples of the width), each bin
  with the strides of each trial in it (what the comparison page replays at that speed); the
  trend line of every energy against walking speed with the slope's interval;
- `differences`: per field, over all speeds (`speed_bin_m_s` null) and per speed bin, mean_b −
  mean_a with its 95 % interval and Welch's p-value (`stats.welch_columns`);
- `average_strides`: per group and speed bin, the average stride of each channel with its SD
  band (`average_stride`).

Figures a group's data cannot give are null (an SD or interval of one stride, a test with an
empty or one-stride group), never an error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_schema.metadata import LABEL, SYMBOL, UNIT, unit_of_name
from regenlab_schema.quantities import SpeedBinWidthMS, bounds_of
from regenlab_schema.records import PhaseEnergyRecord, StridePhases, StrideRecord

from . import average_stride
from .errors import ParameterError
from .stats import DescriptionColumns, describe_columns, trend_columns, welch_columns
from .stride_groups import DEFAULT_DISCARD_AFTER_SWITCH, GroupSpec, StrideGroup, select_group
from .summary import _BIN_EPS, speed_bin, summary_fields

__all__ = ["GROUP_NAMES", "MAX_DISCARD_AFTER_SWITCH", "SPEED_BIN_BOUNDS", "compare", "compared_fields", "field_info",
           "trend_fields"]

FloatArray = npt.NDArray[np.float64]

GROUP_NAMES = ("a", "b")
SPEED_BIN_BOUNDS = bounds_of(SpeedBinWidthMS)  #: allowed walking-speed bin widths [m/s]
MAX_DISCARD_AFTER_SWITCH = 1000  #: strides; more than any protocol switches after
_SPEED = "walking_speed_m_s"


def compared_fields() -> tuple[str, ...]:
    """Every field compared: the trial summary's (stride fields, then "<phase>.<field>")."""
    return summary_fields()


def trend_fields() -> tuple[str, ...]:
    """The fields given a trend line against walking speed: every energy [J]."""
    return tuple(name for name in compared_fields() if name.endswith("_j"))


@lru_cache(maxsize=1)
def _schema_fields() -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    return (StrideRecord.model_json_schema()["properties"], PhaseEnergyRecord.model_json_schema()["properties"],
            StridePhases.model_json_schema()["properties"])


def field_info(name: str) -> dict[str, str]:
    """Label, symbol and unit of a compared field from the contract's metadata: "electrical_j"
    → electrical energy, E_E, J; "swing_flexion.electrical_j" → swing flexion electrical energy."""
    stride, phase_fields, phases = _schema_fields()
    phase, _, field = name.rpartition(".")
    prop = phase_fields[field] if phase else stride[field]
    label = f"{phases[phase][LABEL]} {prop[LABEL]}" if phase else prop[LABEL]
    return {"label": label, "symbol": prop.get(SYMBOL, ""), "unit": prop.get(UNIT, unit_of_name(field))}


def value_table(records: Sequence[Mapping[str, Any]], names: Sequence[str]) -> FloatArray:
    """(stride, field) float64 table of stride records (JSON form); a null value is NaN."""
    phases = {name.partition(".")[0] for name in names if "." in name}
    of_phase = {phase: [record["phases"][phase] for record in records] for phase in phases}

    def column(name: str) -> list[Any]:
        phase, _, field = name.rpartition(".")
        return [item[field] for item in (of_phase[phase] if phase else records)]

    table = np.array([column(name) for name in names], dtype=np.float64)  # None becomes NaN
    return table.T.reshape(len(records), len(names))


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _interval(low: float, high: float) -> list[float] | None:
    return [float(low), float(high)] if math.isfinite(low) and math.isfinite(high) else None


def _stats(names: Sequence[str], described: DescriptionColumns) -> dict[str, dict[str, Any]]:
    return {name: {"n": int(described.n[j]), "mean": _finite(described.mean[j]), "sd": _finite(described.sd[j]),
                   "ci95": _interval(described.ci_low[j], described.ci_high[j])} for j, name in enumerate(names)}


def _bins(table: FloatArray, names: Sequence[str], width: float) -> dict[float, npt.NDArray[np.intp]]:
    """Rows of each walking-speed bin, keyed by the bin centre [m/s] (as `summary.speed_bin`
    labels it); rows without a finite speed are in none."""
    speeds = table[:, list(names).index(_SPEED)]
    rows = np.flatnonzero(np.isfinite(speeds))
    if rows.size == 0:
        return {}
    # the bin index of summary.speed_bin, for every stride at once
    index = np.floor(speeds[rows] / width + 0.5 + _BIN_EPS).astype(np.int64)
    out = {}
    for k in np.unique(index).tolist():
        out[float(speed_bin(k * width, width))] = rows[index == k]
    return dict(sorted(out.items()))


def _bin_members(group: StrideGroup, rows: npt.NDArray[np.intp]) -> list[dict[str, Any]]:
    """The strides of a bin's rows (of `group.records`) per trial, in the group's trial order,
    only trials with a stride in the bin."""
    per_trial: dict[str, list[int]] = {member.trial_id: [] for member in group.members}
    for row in rows.tolist():
        per_trial[group.trials_of_records[row].trial_id].append(int(group.records[row]["index"]))
    return [{"trial_id": trial_id, "included": sorted(indices)} for trial_id, indices in per_trial.items() if indices]


def _group_record(group: StrideGroup, table: FloatArray, names: Sequence[str],
                  bins: Mapping[float, npt.NDArray[np.intp]]) -> dict[str, Any]:
    speeds = table[:, list(names).index(_SPEED)]
    fields = trend_fields()
    lines = trend_columns(speeds, table[:, [list(names).index(field) for field in fields]])
    trends = {field: {"n": int(lines.n[j]), "slope": _finite(lines.slope[j]), "intercept": _finite(lines.intercept[j]),
                      "slope_ci95": _interval(lines.slope_ci_low[j], lines.slope_ci_high[j])}
              for j, field in enumerate(fields)}
    return {
        "definition": {
            "controller": group.controller,
            "trials": [{"trial_id": m.trial_id, "name": m.name, "included": list(m.included),
                        "discarded_after_switch": list(m.discarded_after_switch), "flagged": list(m.flagged)}
                       for m in group.members],
        },
        "n_selected": group.n_selected,
        "n_discarded_after_switch": group.n_discarded_after_switch,
        "n_flagged": group.n_flagged,
        "excluded_by_flag": group.excluded_by_flag,
        "n": len(group.records),
        "controllers": sorted({record["controller"] for record in group.records}),
        "overall": {"n": len(group.records), "fields": _stats(names, describe_columns(table))},
        "speed_bins": [{"speed_bin_m_s": centre, "n": int(rows.shape[0]),
                        "fields": _stats(names, describe_columns(table[rows])), "trials": _bin_members(group, rows)}
                       for centre, rows in bins.items()],
        "trends": trends,
    }


def _differences(tables: Mapping[str, FloatArray], bins: Mapping[str, Mapping[float, npt.NDArray[np.intp]]],
                 names: Sequence[str]) -> list[dict[str, Any]]:
    empty = np.empty((0, len(names)))
    parts: list[tuple[float | None, FloatArray, FloatArray]] = [(None, tables["a"], tables["b"])]
    for centre in sorted(set(bins["a"]) | set(bins["b"])):
        rows_a, rows_b = bins["a"].get(centre), bins["b"].get(centre)
        parts.append((centre, empty if rows_a is None else tables["a"][rows_a],
                      empty if rows_b is None else tables["b"][rows_b]))
    rows = []
    for centre, table_a, table_b in parts:
        tested = welch_columns(table_a, table_b)
        for j, name in enumerate(names):
            rows.append({"speed_bin_m_s": centre, "field": name, "mean_a": _finite(tested.mean_a[j]),
                         "mean_b": _finite(tested.mean_b[j]), "mean_diff": _finite(tested.mean_diff[j]),
                         "ci95": _interval(tested.ci_low[j], tested.ci_high[j]), "welch_p": _finite(tested.p[j]),
                         "n_a": int(tested.n_a[j]), "n_b": int(tested.n_b[j])})
    return rows


def _average_group(group: StrideGroup, channels: tuple[str, ...], block: FloatArray, percents: FloatArray,
                   rows: npt.NDArray[np.intp] | None, toe_off: float | None) -> dict[str, Any]:
    """The average stride of the group's strides in `rows` (all of them if None) from the
    group's (channel, stride, POINTS) block."""
    picked = slice(None) if rows is None else rows
    n = len(group.records) if rows is None else int(rows.shape[0])
    shown_toe_off = toe_off if toe_off is not None else (_finite(float(percents[picked].mean())) if n else None)
    return {"n": n, "toe_off_percent": shown_toe_off,
            "channels": average_stride.averages(channels, block[:, picked])}


def _average_strides(groups: Mapping[str, StrideGroup], bins: Mapping[str, Mapping[float, npt.NDArray[np.intp]]],
                     time_base: str) -> dict[str, Any]:
    percents = {name: average_stride.toe_off_percents(group.records) for name, group in groups.items()}
    toe_off = None
    if time_base == "toe_off":
        every = np.concatenate(list(percents.values()))
        toe_off = float(every.mean()) if every.size else None
    out = {}
    for name, group in groups.items():
        signals = [trial.signals for trial in group.trials_of_records]
        channels, block = (((), np.empty((0, len(group.records), average_stride.POINTS)))
                           if any(owner is None for owner in signals) else
                           average_stride.resample(group.records, signals, average_stride.CHANNELS,
                                                   time_base=time_base, toe_off_percent=toe_off))
        out[name] = {"overall": _average_group(group, channels, block, percents[name], None, toe_off),
                     "speed_bins": [{"speed_bin_m_s": centre,
                                     **_average_group(group, channels, block, percents[name], rows, toe_off)}
                                    for centre, rows in bins[name].items()]}
    return {"time_base": time_base, "stride_percent": average_stride.stride_percent().tolist(), "groups": out}


def _check_settings(discard_after_switch: int, speed_bin_m_s: float, time_base: str) -> None:
    if not (isinstance(discard_after_switch, int) and 0 <= discard_after_switch <= MAX_DISCARD_AFTER_SWITCH):
        raise ParameterError("discard_after_switch",
                             f"must be a whole number of strides in [0, {MAX_DISCARD_AFTER_SWITCH}], "
                             f"got {discard_after_switch!r}")
    if speed_bin_m_s not in SPEED_BIN_BOUNDS:
        raise ParameterError("speed_bin_m_s", SPEED_BIN_BOUNDS.message(speed_bin_m_s))
    if time_base not in average_stride.TIME_BASES:
        raise ParameterError("time_base", f"must be one of {', '.join(average_stride.TIME_BASES)}, got {time_base!r}")


def compare(a: GroupSpec, b: GroupSpec, *, discard_after_switch: int = DEFAULT_DISCARD_AFTER_SWITCH,
            speed_bin_m_s: float = 0.1, time_base: str = "stride") -> dict[str, Any]:
    """Group b against group a (see the module docstring); a ParameterError names the group
    ("a.controller", "b.trials") or the setting that is wrong."""
    _check_settings(discard_after_switch, speed_bin_m_s, time_base)
    groups: dict[str, StrideGroup] = {}
    for name, spec in zip(GROUP_NAMES, (a, b), strict=True):
        try:
            groups[name] = select_group(spec, discard_after_switch)
        except ParameterError as error:
            raise error.within(name) from None
    names = compared_fields()
    tables = {name: value_table(group.records, names) for name, group in groups.items()}
    bins = {name: _bins(table, names, speed_bin_m_s) for name, table in tables.items()}
    return {
        "groups": {name: _group_record(groups[name], tables[name], names, bins[name]) for name in GROUP_NAMES},
        "differences": _differences(tables, bins, names),
        "average_strides": _average_strides(groups, bins, time_base),
        "settings": {"discard_after_switch": discard_after_switch, "speed_bin_m_s": speed_bin_m_s,
                     "time_base": time_base},
        "fields": {name: field_info(name) for name in names},
    }
