"""The analysis of one measured trial: gait events -> strides -> energies -> summary."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import LogFormatError
from .gait import GaitEvents, GaitParams, segment_strides
from .samples import REQUIRED_FIELDS, TrialSamples
from .strides import StrideRecord, cumulative_energy, stride_records
from .summary import summarize

__all__ = ["GaitParams", "TrialAnalysis", "analyze"]


@dataclass(frozen=True)
class TrialAnalysis:
    """Strides (flagged ones included), the summary of the unflagged ones, warnings and
    the detected gait events of the whole trial."""

    strides: tuple[StrideRecord, ...]
    summary: dict[str, Any]
    warnings: tuple[str, ...]
    events: GaitEvents

    def to_dict(self) -> dict[str, Any]:
        return {
            "strides": [stride.to_dict() for stride in self.strides],
            "summary": self.summary,
            "warnings": list(self.warnings),
        }


def _check_samples(samples: TrialSamples) -> None:
    n = len(samples)
    for name in REQUIRED_FIELDS:
        column = samples.get(name)
        if column is None:
            raise LogFormatError("missing_field", f"required field {name} is missing", field=name)
        if np.shape(column) != (n,):
            raise LogFormatError(
                "length_mismatch", f"field {name} has {np.shape(column)} samples, t_s has {n}", field=name
            )
    steps = np.diff(samples.t_s)
    if steps.size and not np.all(steps > 0):
        bad = int(np.flatnonzero(~(steps > 0))[0]) + 1
        raise LogFormatError(
            "time_not_increasing", "sample times must be strictly increasing", t_s=float(samples.t_s[bad])
        )


def analyze(samples: TrialSamples, *, params: GaitParams = GaitParams()) -> TrialAnalysis:
    """Segment a trial into strides (the phases of Fig 5.2), account each stride's and phase's
    energy ((5.1)–(5.3), section 5.4.4) and summarise the unflagged strides by controller and
    walking speed, as section 5.4 compares them."""
    _check_samples(samples)
    seg = segment_strides(samples, params)
    warnings = list(seg.warnings)
    strides: tuple[StrideRecord, ...] = ()
    if len(seg):
        energy = cumulative_energy(samples)
        strides = stride_records(samples, seg, params, energy)
        if energy.missing_clutch_fields:
            warnings.append(f"clutch currents not logged ({', '.join(energy.missing_clutch_fields)}): counted as 0 A")
        flagged = sum(1 for stride in strides if stride.flags)
        if flagged:
            warnings.append(f"{flagged} of {len(strides)} strides flagged and left out of the summary")
    summary = summarize(strides, bin_width_m_s=params.speed_bin_width_m_s)
    return TrialAnalysis(strides=strides, summary=summary, warnings=tuple(warnings), events=seg.events)
