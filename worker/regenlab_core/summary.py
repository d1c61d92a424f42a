"""Trial summary: unflagged strides grouped by controller and walking-speed bin.

Bins are `bin_width_m_s` wide and centred on its multiples: with 0.1 m/s, "1.0" holds
speeds in [0.95, 1.05).  Each group reports n and, per field, the mean and the sample
standard deviation (ddof = 1; None below two values) over the strides where the field is
defined and finite (efficiencies may be None).  Strides without a finite speed count only
in their controller's "overall" group.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import ParameterError
from .gait import PHASES
from .strides import EFFICIENCY_FIELDS, ENERGY_FIELDS, KINEMATIC_FIELDS, PHASE_FIELDS, StrideRecord

_BIN_EPS = 1e-9


def summary_fields() -> tuple[str, ...]:
    """Every summarised field: stride fields, then "<phase>.<field>" of each phase."""
    phase_fields = tuple(f"{phase}.{name}" for phase in PHASES for name in PHASE_FIELDS)
    return KINEMATIC_FIELDS + ENERGY_FIELDS + EFFICIENCY_FIELDS + phase_fields


def _value_table(strides: Sequence[StrideRecord], names: tuple[str, ...]) -> np.ndarray:
    """(stride, field) float64 table of every summarised value; None becomes NaN."""
    top = [name for name in names if "." not in name]
    nested = [name.partition(".")[::2] for name in names if "." in name]
    rows = [
        [getattr(stride, name) for name in top] + [getattr(stride.phases[phase], field) for phase, field in nested]
        for stride in strides
    ]
    return np.array(rows, dtype=np.float64).reshape(len(strides), len(names))


def _decimals(width: float) -> int:
    text = f"{width:.10f}".rstrip("0")
    return len(text.partition(".")[2])


def speed_bin(speed_m_s: float, bin_width_m_s: float = 0.1) -> str:
    """Label of the bin centred on the nearest multiple of the width, e.g. 0.97 -> "1.0"."""
    centre = math.floor(speed_m_s / bin_width_m_s + 0.5 + _BIN_EPS) * bin_width_m_s
    return f"{centre:.{_decimals(bin_width_m_s)}f}"


def _group(table: np.ndarray, names: tuple[str, ...]) -> dict[str, Any]:
    finite = np.isfinite(table)
    count = finite.sum(axis=0)
    filled = np.where(finite, table, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = filled.sum(axis=0) / count
        squares = np.where(finite, table - mean, 0.0) ** 2
        sd = np.sqrt(squares.sum(axis=0) / (count - 1))
    return {
        "n": int(table.shape[0]),
        "mean": {name: float(mean[j]) if count[j] else None for j, name in enumerate(names)},
        "sd": {name: float(sd[j]) if count[j] > 1 else None for j, name in enumerate(names)},
    }


def _controller_groups(strides: Sequence[StrideRecord], width: float, names: tuple[str, ...]) -> dict[str, Any]:
    table = _value_table(strides, names)
    bins: dict[str, list[int]] = {}
    for row, stride in enumerate(strides):
        if stride.walking_speed_m_s is not None and math.isfinite(stride.walking_speed_m_s):
            bins.setdefault(speed_bin(stride.walking_speed_m_s, width), []).append(row)
    ordered = sorted(bins.items(), key=lambda item: float(item[0]))
    return {"overall": _group(table, names),
            "speed_bins": {label: _group(table[rows], names) for label, rows in ordered}}


def summarize(strides: Sequence[StrideRecord], *, bin_width_m_s: float = 0.1) -> dict[str, Any]:
    """JSON-ready summary of the unflagged strides (flagged ones are only counted)."""
    if not (math.isfinite(bin_width_m_s) and bin_width_m_s > 0):
        raise ParameterError("bin_width_m_s", f"must be a positive finite number, got {bin_width_m_s!r}")
    included = [s for s in strides if not s.flags]
    excluded: dict[str, int] = {}
    for stride in strides:
        for flag in stride.flags:
            excluded[flag] = excluded.get(flag, 0) + 1
    by_controller: dict[str, list[StrideRecord]] = {}
    for stride in included:
        by_controller.setdefault(stride.controller, []).append(stride)
    names = summary_fields()
    return {
        "bin_width_m_s": bin_width_m_s,
        "n_strides": len(strides),
        "n_included": len(included),
        "n_excluded": len(strides) - len(included),
        "excluded_by_flag": dict(sorted(excluded.items())),
        "controllers": {
            label: _controller_groups(group, bin_width_m_s, names) for label, group in sorted(by_controller.items())
        },
    }
