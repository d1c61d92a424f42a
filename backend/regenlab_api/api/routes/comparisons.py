"""`POST /api/comparisons`: two groups of the clinic's strides compared as dissertation section
5.4 does (Figs 5.8–5.13), by the core's `regenlab_core.comparison.compare`.

A group is one or more analysed trials of the caller's clinic (of one patient), optionally
only the strides of one controller label.  Another clinic's trial id is answered like an
unknown one (404).  The stride records come from the database; the average strides resample
the logs' decoded columns (the column cache, memory-mapped), with the powers derived by the
core from the device profile each trial's analysis applied.  The answer is computed afresh on
every call (it depends on the stored analyses and nothing else, and costs well under a
second); the route is a plain `def`, so the work runs in the threadpool.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import orjson
from fastapi import APIRouter, Response
from sqlalchemy.orm import Session

from regenlab_core.average_stride import StrideSignals
from regenlab_core.comparison import GROUP_NAMES, compare
from regenlab_core.stride_groups import GroupSpec, TrialStrides
from regenlab_schema.comparison import ComparisonRecord
from regenlab_schema.jobs import TrialRef
from regenlab_worker.storage import ColumnsUnavailable

from ... import crud
from ...auth_cache import AuthenticatedUser
from ...comparison_schemas import ComparisonIn, GroupIn
from ...models import Trial, TrialStatus
from ...problems import Problem, invalid_request
from ...services import Services
from ...trial_store import trial_ref, trial_store
from ..deps import CanCompute, ServicesDep, SessionDep, get_owned, not_analysed

router = APIRouter(prefix="/comparisons", tags=["comparisons"])


@dataclass(frozen=True)
class _Stored:
    """What the database says of one trial of a comparison."""

    trial: Trial
    ref: TrialRef
    records: list[dict[str, Any]]


def _stored_trials(session: Session, user: AuthenticatedUser, body: ComparisonIn) -> dict[str, _Stored]:
    """Every trial of both groups, once: the caller's clinic's (404 otherwise), analysed (409
    otherwise), the trials of a group of one patient (422 otherwise)."""
    found: dict[str, _Stored] = {}
    for name in GROUP_NAMES:
        group: GroupIn = getattr(body, name)
        patients = set()
        for k, trial_id in enumerate(group.trial_ids):
            if trial_id not in found:
                trial = get_owned(session, Trial, trial_id, user)
                if trial.status is not TrialStatus.analyzed:
                    raise not_analysed(f"{name}.trial_ids.{k}", trial, "compared")
                rows = crud.stride_json_rows(session, trial_id=trial_id, clinic_id=user.clinic_id) or []
                records = orjson.loads(b"[" + ",".join(rows).encode() + b"]")
                found[trial_id] = _Stored(trial=trial, ref=trial_ref(session, trial), records=records)
            if found[trial_id].trial.patient_id is not None:
                patients.add(found[trial_id].trial.patient_id)
        if len(patients) > 1:
            raise invalid_request(f"{name}.trial_ids", f"the trials of one group must be of one patient; these are of "
                                                       f"{len(patients)} patients")
    return found


def _trial_strides(services: Services, stored: dict[str, _Stored]) -> dict[str, TrialStrides]:
    """Each trial's records and signals (its decoded columns and the drive its analysis used)."""
    store, limits = trial_store(services.settings), services.settings.read_limits
    out = {}
    for trial_id, item in stored.items():
        try:
            columns = store.numeric_columns(item.ref, limits)
        except ColumnsUnavailable:
            raise Problem(503, "Service unavailable", f"the decoded columns of {item.ref.filename} cannot be stored; "
                          "try again", code="column_cache_unavailable") from None
        drive = store.device(item.ref, limits).drive
        out[trial_id] = TrialStrides(trial_id=trial_id, name=item.trial.filename, strides=item.records,
                                     signals=StrideSignals(columns, drive))
    return out


@router.post("", responses={
    200: {"model": ComparisonRecord,
          "description": "Group b against group a: statistics per group and speed bin, differences with 95 % "
                         "intervals and Welch p-values, energy trend lines, average strides with SD bands"},
    404: {"description": "a trial is not one of the caller's clinic's"},
    409: {"description": "a trial is not analysed yet"},
    503: {"description": "the decoded columns of a log cannot be stored"}})
def create_comparison(body: ComparisonIn, user: CanCompute, session: SessionDep, services: ServicesDep) -> Response:
    """Compare group b with group a (see `ComparisonRecord`); the discard-after-switch rule and
    flagged strides are applied to both and counted."""
    stored = _stored_trials(session, user, body)
    session.close()  # the logs' columns are read below: hold no connection meanwhile
    trials = _trial_strides(services, stored)
    specs = {name: GroupSpec(tuple(trials[trial_id] for trial_id in getattr(body, name).trial_ids),
                             getattr(body, name).controller) for name in GROUP_NAMES}
    result = compare(specs["a"], specs["b"], discard_after_switch=body.discard_after_switch,
                     speed_bin_m_s=body.speed_bin_m_s, time_base=body.time_base)
    return Response(orjson.dumps(result), media_type="application/json")
