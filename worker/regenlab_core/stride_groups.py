"""Groups of strides to compare, with the protocol of dissertation section 5.4.1.

A group is the strides of one or more trials, optionally only those of one controller label
(one configuration inside a trial, a whole trial, several trials of one patient).  Of those
strides, in each trial's stride order:

- the first `discard_after_switch` strides after every controller switch are discarded (the
  dissertation ignores the first three strides after each automatic change of configuration).
  A switch is a stride whose controller label differs from the previous stride's in the same
  trial, whatever group either belongs to; the first stride of a trial follows no switch;
- of the rest, strides the analysis flagged (short, long, stumble, ...) are left out;
- the remaining strides are the group's.

Both kinds of exclusion are counted, so a reader sees what the statistics stand on.
Records are the contract's stride records (`regenlab_schema.StrideRecord` as JSON: what
`GET /api/trials/{id}/strides` and `regenlab analyze --json` give).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .errors import ParameterError

__all__ = ["DEFAULT_DISCARD_AFTER_SWITCH", "DISCARDED", "FLAGGED", "INCLUDED", "GroupSpec", "StrideGroup",
           "TrialMembers", "TrialStrides", "select_group", "stride_statuses"]

DEFAULT_DISCARD_AFTER_SWITCH = 3  #: strides ignored after each controller switch (section 5.4.1)
INCLUDED, DISCARDED, FLAGGED = "included", "discarded_after_switch", "flagged"

StrideRecordJson = Mapping[str, Any]


@dataclass(frozen=True)
class TrialStrides:
    """One trial's part in a comparison: its id and display name, its stride records in index
    order, and (for the average strides) its signals, an `average_stride.StrideSignals`; None
    when the samples are not at hand."""

    trial_id: str
    name: str
    strides: Sequence[StrideRecordJson]
    signals: Any = None


@dataclass(frozen=True)
class GroupSpec:
    """What a group is: the strides of `trials`, only those labelled `controller` if given."""

    trials: tuple[TrialStrides, ...]
    controller: str | None = None


@dataclass(frozen=True)
class TrialMembers:
    """Which strides of one trial (by stride index) a group holds, and which it left out."""

    trial_id: str
    name: str
    included: tuple[int, ...]
    discarded_after_switch: tuple[int, ...]
    flagged: tuple[int, ...]


@dataclass(frozen=True)
class StrideGroup:
    """A selected group: per trial its members, and the included records in trial then stride
    order, each with the trial it came from."""

    controller: str | None
    members: tuple[TrialMembers, ...]
    records: tuple[StrideRecordJson, ...]
    trials_of_records: tuple[TrialStrides, ...]
    excluded_by_flag: dict[str, int] = field(default_factory=dict)

    @property
    def n_selected(self) -> int:
        """Strides of the group's trials (and controller) before any exclusion."""
        return sum(len(m.included) + len(m.discarded_after_switch) + len(m.flagged) for m in self.members)

    @property
    def n_discarded_after_switch(self) -> int:
        return sum(len(m.discarded_after_switch) for m in self.members)

    @property
    def n_flagged(self) -> int:
        return sum(len(m.flagged) for m in self.members)


def stride_statuses(strides: Sequence[StrideRecordJson], discard_after_switch: int) -> list[str]:
    """INCLUDED, DISCARDED or FLAGGED for each stride of one trial (in index order): discarded
    when it is one of the first `discard_after_switch` strides since a controller switch (the
    switching stride counts as the first), else flagged when the analysis flagged it."""
    if discard_after_switch < 0:
        raise ParameterError("discard_after_switch", f"must be 0 or more, got {discard_after_switch}")
    out = []
    since_switch = discard_after_switch  # the first stride of a trial follows no switch
    previous: str | None = None
    for stride in strides:
        label = stride["controller"]
        if previous is not None and label != previous:
            since_switch = 0
        previous = label
        if since_switch < discard_after_switch:
            out.append(DISCARDED)
        elif stride["flags"]:
            out.append(FLAGGED)
        else:
            out.append(INCLUDED)
        since_switch += 1
    return out


def select_group(spec: GroupSpec, discard_after_switch: int = DEFAULT_DISCARD_AFTER_SWITCH) -> StrideGroup:
    """The strides `spec` stands for, with the discard rule applied and flagged strides left out.

    ParameterError("trials") for no trial or a trial listed twice, ("controller") when no
    stride of the trials carries the label asked for."""
    if not spec.trials:
        raise ParameterError("trials", "a group needs at least one trial")
    ids = [trial.trial_id for trial in spec.trials]
    twice = sorted({trial_id for trial_id in ids if ids.count(trial_id) > 1})
    if twice:
        raise ParameterError("trials", f"listed twice: {', '.join(twice)}")
    members, records, owners = [], [], []
    excluded: dict[str, int] = {}
    labels: set[str] = set()
    for trial in spec.trials:
        statuses = stride_statuses(trial.strides, discard_after_switch)
        chosen: dict[str, list[int]] = {INCLUDED: [], DISCARDED: [], FLAGGED: []}
        for stride, status in zip(trial.strides, statuses, strict=True):
            labels.add(stride["controller"])
            if spec.controller is not None and stride["controller"] != spec.controller:
                continue
            chosen[status].append(int(stride["index"]))
            if status == INCLUDED:
                records.append(stride)
                owners.append(trial)
            elif status == FLAGGED:
                for flag in stride["flags"]:
                    excluded[flag] = excluded.get(flag, 0) + 1
        members.append(TrialMembers(trial_id=trial.trial_id, name=trial.name, included=tuple(chosen[INCLUDED]),
                                    discarded_after_switch=tuple(chosen[DISCARDED]), flagged=tuple(chosen[FLAGGED])))
    if spec.controller is not None and spec.controller not in labels:
        known = ", ".join(repr(label) for label in sorted(labels)) or "none (no strides)"
        raise ParameterError("controller", f"no stride of these trials has the controller {spec.controller!r}; "
                                           f"their controllers: {known}")
    return StrideGroup(controller=spec.controller, members=tuple(members), records=tuple(records),
                       trials_of_records=tuple(owners), excluded_by_flag=dict(sorted(excluded.items())))
