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


def _field_value(stride: StrideRecord, name: str) -> float | None:
    phase, _, field = name.partition(".")
    if field:
        return getattr(stride.phases[phase], field)
    return getattr(stride, name)


def _decimals(width: float) -> int:
    text = f"{width:.10f}".rstrip("0")
    return len(text.partition(".")[2])


def speed_bin(speed_m_s: float, bin_width_m_s: float = 0.1) -> str:
    """Label of the bin centred on the nearest multiple of the width, e.g. 0.97 -> "1.0"."""
    centre = math.floor(speed_m_s / bin_width_m_s + 0.5 + _BIN_EPS) * bin_width_m_s
    return f"{centre:.{_decimals(bin_width_m_s)}f}"


def _group(strides: Sequence[StrideRecord], names: tuple[str, ...]) -> dict[str, Any]:
    mean: dict[str, float | None] = {}
    sd: dict[str, float | None] = {}
    for name in names:
        values = np.array([v for v in (_field_value(s, name) for s in strides) if v is not None], dtype=np.float64)
        values = values[np.isfinite(values)]
        mean[name] = float(np.mean(values)) if values.size else None
        sd[name] = float(np.std(values, ddof=1)) if values.size > 1 else None
    return {"n": len(strides), "mean": mean, "sd": sd}


def _controller_groups(strides: Sequence[StrideRecord], width: float, names: tuple[str, ...]) -> dict[str, Any]:
    bins: dict[str, list[StrideRecord]] = {}
    for stride in strides:
        if stride.walking_speed_m_s is not None and math.isfinite(stride.walking_speed_m_s):
            bins.setdefault(speed_bin(stride.walking_speed_m_s, width), []).append(stride)
    ordered = sorted(bins.items(), key=lambda item: float(item[0]))
    return {"overall": _group(strides, names), "speed_bins": {label: _group(group, names) for label, group in ordered}}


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
