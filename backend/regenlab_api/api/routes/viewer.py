"""`POST /api/trials/{trial_id}/viewer`: a 3D replay session of an analysed trial, owned by the
caller; `POST /api/actuator/viewer`: one of a crank-slider design on Winter's stride;
`/api/viewer-sessions/{session_id}/cursor` to move it and read where it is (the
page's plots and the viewer share one time cursor), and `DELETE /api/viewer-sessions/{session_id}`
to end it (a page replacing its replay).  The session itself is served under
`/viewer/{session_id}/` (`viewer.proxy`)."""

from __future__ import annotations

from typing import Annotated, Literal

import orjson
from fastapi import APIRouter, Response
from pydantic import BaseModel, ConfigDict, Field

from regenlab_schema.metadata import labelled

from regenlab_worker.storage import ColumnsUnavailable

from regenlab_core.crank_slider.design import simulate_design
from regenlab_core.crank_slider.gait_input import winter_knee_gait

from ... import crud
from ...actuator_schemas import ActuatorViewerIn
from ...models import Trial, TrialStatus
from ...prediction_schemas import PredictionIn
from ...problems import Problem, invalid_request, not_found
from ...trial_store import trial_ref, trial_store
from ...viewer.process import ViewerUnavailable
from ...viewer.replay import PredictedSwing, Replay, build_design_replay, build_replay
from ..deps import CanCompute, CanRead, ServicesDep, SessionDep, get_owned, not_analysed
from .drive import compute_slot
from .predictions import predict_on, trial_basis

router = APIRouter(tags=["viewer"])

StrideIndex = Annotated[int, Field(ge=0, le=1_000_000)]
StrideList = Annotated[list[StrideIndex], Field(min_length=1, max_length=1000)]


class ViewerIn(BaseModel):
    """Which strides to replay: one index (that recorded stride), several (their average), none
    (the average of the trial's unflagged strides); `comparison_strides` adds a translucent leg.
    With `prediction` (the tuning page's request) one stride (the first given, else the first
    unflagged) replays its swing as predicted, the recorded stride the translucent leg."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=labelled(
        strides=("strides replayed", "#"), comparison_strides=("strides of the comparison leg", "#")))
    strides: StrideList | None = Field(None, description="Stride indices to replay (their average if several)")
    comparison_strides: StrideList | None = Field(None, description="Stride indices of the comparison leg")
    prediction: PredictionIn | None = Field(None, description="Replay the stride's swing as predicted under these "
                                            "parameters (see POST /api/trials/{trial_id}/predict)")


class ViewerOut(BaseModel):
    model_config = ConfigDict(json_schema_extra=labelled(frames=("frames", "n"), duration_s=("stride duration", "T")))
    viewer_url: str = Field(description="Where the session is served (this site, the login cookie)")
    session_id: str
    frames: int = Field(description="Frames of the replayed stride")
    duration_s: float = Field(description="Duration of the replayed stride [s]")


class CursorIn(BaseModel):
    """`seek` to `time_s`, `play`, `pause`, or set the `speed`."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=labelled(
        time_s=("time into the stride", "t"), speed=("playback speed", "×")))
    action: Literal["seek", "play", "pause", "speed"]
    time_s: float | None = Field(None, ge=0.0, le=100.0, description="seek: time into the stride [s]")
    speed: float | None = Field(None, ge=0.1, le=2.0, description="speed: playback speed, 0.1–2 [1]")


class CursorOut(BaseModel):
    model_config = ConfigDict(json_schema_extra=labelled(cursor_s=("time into the stride", "t"),
                                                         speed=("playback speed", "×"),
                                                         frames_sent=("frames posed", "n")))
    cursor_s: float = Field(description="The viewer's time into the stride [s]")
    playing: bool
    speed: float = Field(description="Playback speed [×]")
    frames_sent: int = Field(description="Frames the session has posed since it opened")


def _unavailable(error: ViewerUnavailable) -> Problem:
    return Problem(503, "Service unavailable", f"the 3D viewer is not available: {error}", code="viewer_unavailable")


@router.post("/trials/{trial_id}/viewer", response_model=ViewerOut, status_code=201, responses={
    404: {"description": "no such trial in the caller's clinic"}, 409: {"description": "the trial is not analysed yet"},
    422: {"description": "a stride the trial does not have"}, 503: {"description": "the viewer is not available"}})
def open_viewer(trial_id: str, user: CanRead, session: SessionDep, services: ServicesDep,
                body: ViewerIn | None = None) -> ViewerOut:
    """Open a replay of the trial's strides for the caller (see `ViewerIn`); a reload opens a new one."""
    body = body or ViewerIn()
    trial = get_owned(session, Trial, trial_id, user)
    if trial.status is not TrialStatus.analyzed:
        raise not_analysed("trial_id", trial, "replayed")
    ref = trial_ref(session, trial)
    rows = crud.stride_json_rows(session, trial_id=trial.id, clinic_id=user.clinic_id) or []
    records = orjson.loads(b"[" + ",".join(row for row in rows if row).encode() + b"]")
    predicted = None if body.prediction is None else _predicted_swing(services, session, user, trial, records, body)
    session.close()
    store, limits = trial_store(services.settings), services.settings.read_limits
    try:
        columns = store.numeric_columns(ref, limits)
    except ColumnsUnavailable:
        raise Problem(503, "Service unavailable", f"the decoded columns of {ref.filename} cannot be stored; try again",
                      code="column_cache_unavailable") from None
    replay = build_replay(columns, records, store.device(ref, limits), body.strides, body.comparison_strides, predicted)
    return _open(services, user, replay)


@router.post("/actuator/viewer", response_model=ViewerOut, status_code=201, responses={
    422: {"description": "a value out of range, or a design that cannot be simulated (the reason)"},
    503: {"description": "the viewer is not available"}})
def open_actuator_viewer(body: ActuatorViewerIn, user: CanCompute, services: ServicesDep) -> ViewerOut:
    """Open a replay of a crank-slider design: the leg walking Winter's cadence average, the knee
    as simulated under the design's u (W13)–(W17), the links placed by (W1)–(W2)."""
    with compute_slot(services, "the actuator designer"):
        gait = winter_knee_gait(body.cadence, body.body_mass_kg)
        evaluation, simulation = simulate_design(body.model, body.design, gait, body.fixed, body.ballscrew)
    if simulation is None:
        raise invalid_request("design", f"the design cannot be replayed: it is infeasible ({evaluation.reason})",
                              "infeasible_design")
    return _open(services, user, build_design_replay(body.design, body.model, gait, simulation, body.fixed,
                                                     body.hip_height_m))


def _open(services, user, replay: Replay) -> ViewerOut:
    try:
        info = services.viewer.open(replay, user_id=user.id, clinic_id=user.clinic_id)
    except ViewerUnavailable as error:
        raise _unavailable(error) from None
    return ViewerOut(viewer_url=f"/viewer/{info.session_id}/", session_id=info.session_id, frames=info.frames,
                     duration_s=info.duration_s)


def _predicted_swing(services, session, user, trial: Trial, records: list, body: ViewerIn) -> PredictedSwing:
    """The swing of the stride to replay (the first given, else the first unflagged) as predicted."""
    unflagged = [record["index"] for record in records if not record.get("flags")] or [r["index"] for r in records]
    index = body.strides[0] if body.strides else (unflagged[0] if unflagged else None)
    if index is None:
        raise invalid_request("strides", "the trial has no complete stride to replay", "no_strides")
    assert body.prediction is not None
    predicted = predict_on(trial_basis(services, session, user, trial), body.prediction)["strides"]
    found = next((stride for stride in predicted if stride["index"] == index), None)
    if found is None:
        raise invalid_request("strides[0]", f"the trial has no stride {index} with a swing to predict", "unknown_stride")
    return PredictedSwing(index=index, t_s=found["t_s"], knee_angle_rad=found["knee_angle_rad"])


def _own(services, user, session_id: str):
    try:
        info = services.viewer.lookup(session_id)
    except ViewerUnavailable as error:
        raise _unavailable(error) from None
    if info is None or info.user_id != user.id or info.clinic_id != user.clinic_id:
        raise not_found("viewer session", session_id)
    return info


@router.get("/viewer-sessions/{session_id}/cursor", response_model=CursorOut,
            responses={404: {"description": "no such session of the caller's"}})
def get_cursor(session_id: str, user: CanRead, services: ServicesDep) -> CursorOut:
    """Where the session's time cursor is, and whether it plays."""
    _own(services, user, session_id)
    state = services.viewer.command(session_id, "state")
    if state is None:  # ended since the lookup
        raise not_found("viewer session", session_id)
    return CursorOut(**state)


@router.post("/viewer-sessions/{session_id}/cursor", response_model=CursorOut,
             responses={404: {"description": "no such session of the caller's"}})
def move_cursor(session_id: str, body: CursorIn, user: CanRead, services: ServicesDep) -> CursorOut:
    """Seek (to `time_s`), play, pause or set the `speed` (0.1–2×) of the session."""
    _own(services, user, session_id)
    needed = {"seek": ("time_s", body.time_s), "speed": ("speed", body.speed)}.get(body.action)
    if needed is not None and needed[1] is None:
        raise invalid_request(needed[0], f"{body.action} needs {needed[0]}")
    state = services.viewer.command(session_id, body.action, None if needed is None else needed[1])
    if state is None:
        raise not_found("viewer session", session_id)
    return CursorOut(**state)


@router.delete("/viewer-sessions/{session_id}", status_code=204,
               responses={404: {"description": "no such session of the caller's"}})
def end_viewer(session_id: str, user: CanRead, services: ServicesDep) -> Response:
    """End the session now (its connections close); a page does so when it replaces its replay."""
    _own(services, user, session_id)
    try:
        ended = services.viewer.close(session_id)
    except ViewerUnavailable as error:
        raise _unavailable(error) from None
    if not ended:
        raise not_found("viewer session", session_id)
    return Response(status_code=204)
