"""`POST /api/trials/{trial_id}/predict`: every swing of an analysed trial re-simulated under
other control-law parameters, driven by each stride's own recorded inputs (issue: clinician
tuning; the core's `regenlab_core.predict`, laws (5.5)–(5.9) in the swing model (5.4)).

The trial's swings come from what its analysis stored: the stride records in the database and
the log's decoded columns (the column cache, memory-mapped), with the device profile the
analysis applied, so the log is never re-analysed.  What does not depend on the parameters (the
recorded swings' exogenous inputs, `PredictionBasis`) is kept per trial in the process
(`Services.prediction_bases`), so a tuning session's later requests only re-simulate.  The
route is a plain `def`: the work runs in the threadpool.
"""

from __future__ import annotations

import hashlib

import orjson
from fastapi import APIRouter, Response
from sqlalchemy.orm import Session

from regenlab_core.errors import ParameterError
from regenlab_core.predict import PredictionBasis, predict_basis, prediction_basis
from regenlab_schema.jobs import TrialRef
from regenlab_schema.prediction import PredictionRecord
from regenlab_schema.pwm_drive import knee_drive_preset
from regenlab_worker.storage import ColumnsUnavailable

from ... import crud
from ...auth_cache import AuthenticatedUser
from ...models import Trial, TrialStatus
from ...prediction_schemas import PredictionIn
from ...problems import Problem
from ...services import Services
from ...trial_store import trial_ref, trial_store
from ..deps import CanCompute, ServicesDep, SessionDep, get_owned, not_analysed

router = APIRouter(prefix="/trials", tags=["predictions"])

BasisKey = tuple[str, str, int, str]


def _basis_key(trial: Trial, ref: TrialRef) -> BasisKey:
    """What a trial's basis is built from: its log, its stored analysis (results version) and
    the device profile that applies (the log's own record when none is named)."""
    device = "" if ref.device is None else hashlib.sha256(ref.device.model_dump_json().encode()).hexdigest()
    return (trial.blob_sha256, trial.id, trial.results_version, device)


def _build_basis(services: Services, session: Session, user: AuthenticatedUser, trial: Trial,
                 ref: TrialRef) -> PredictionBasis:
    """The recorded swings of the trial from its stored stride records and decoded columns."""
    rows = crud.stride_json_rows(session, trial_id=trial.id, clinic_id=user.clinic_id) or []
    records = orjson.loads(b"[" + ",".join(rows).encode() + b"]")
    session.close()  # the log's columns are read below: hold no connection meanwhile
    store, limits = trial_store(services.settings), services.settings.read_limits
    try:
        columns = store.numeric_columns(ref, limits)
    except ColumnsUnavailable:
        raise Problem(503, "Service unavailable", f"the decoded columns of {ref.filename} cannot be stored; "
                      "try again", code="column_cache_unavailable") from None
    return prediction_basis(columns, records, store.device(ref, limits))


def trial_basis(services: Services, session: Session, user: AuthenticatedUser, trial: Trial) -> PredictionBasis:
    """The analysed trial's prediction basis, built once per log, analysis and device (then kept)."""
    ref = trial_ref(session, trial)
    return services.prediction_bases.get_or_build(
        _basis_key(trial, ref), lambda: _build_basis(services, session, user, trial, ref))


def predict_on(basis: PredictionBasis, body: PredictionIn) -> dict:
    """`predict_basis` under the request's parameters, configuration, drive and limits."""
    try:
        return predict_basis(basis, body.parameters, configuration=body.configuration,
                             drive_model=knee_drive_preset(body.drive), limits=body.limits)
    except ParameterError as error:
        if error.parameter == "drive_model":  # the core's name of what the request calls `drive`
            raise ParameterError("drive", error.message) from None
        raise


@router.post("/{trial_id}/predict", responses={
    200: {"model": PredictionRecord,
          "description": "Every complete stride's swing under the parameters: predicted kinematics, damping and "
                         "energies per swing phase, the predicted-against-recorded summary and the warnings"},
    404: {"description": "no such trial in the caller's clinic"},
    409: {"description": "the trial is not analysed yet"},
    503: {"description": "the decoded columns of the log cannot be stored"}})
def predict(trial_id: str, body: PredictionIn, user: CanCompute, session: SessionDep,
                  services: ServicesDep) -> Response:
    """Predict the trial's swings under `parameters` (see `PredictionRecord`); each stride keeps
    its recorded controller unless `configuration` names one."""
    trial = get_owned(session, Trial, trial_id, user)
    if trial.status is not TrialStatus.analyzed:
        raise not_analysed("trial_id", trial, "predicted on")
    basis = trial_basis(services, session, user, trial)
    session.close()
    return Response(orjson.dumps(predict_on(basis, body)), media_type="application/json")
