"""The crank-slider actuator of the crank-slider paper: a design evaluated on a stride, and BBO
runs of the design as jobs on the worker pool (`regenlab actuator evaluate|optimize` over HTTP).

`POST /actuator/evaluate` computes from its body alone, synchronously (a few tenths of a second:
every input is bounded and the stride's grid is fixed), in one of the designers' compute slots.
An infeasible design is an answer, not an error: 200 with `feasible: false` and the reason, as the
command line prints it.  An optimisation is an `actuator_optimize` job: its id is the job's, its
progress the job's (`/api/jobs/{id}/events`: generation k of N and the best cost), its record the
job's stored result.  Another clinic's run is answered as an unknown one (404).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from sqlalchemy.orm import Session

from regenlab_core.jsonable import finite_json
from regenlab_core.crank_slider.explorer import explore_design
from regenlab_core.crank_slider.gait_input import winter_knee_gait
from regenlab_schema.jobs import ActuatorOptimizeParams

from ... import crud
from ...actuator_schemas import ActuatorEvaluateIn, ActuatorEvaluateOut, ActuatorOptimizationOut
from ...auth_cache import AuthenticatedUser
from ...models import Job, JobState
from ...problems import not_found
from ..deps import CanCompute, CanRead, ServicesDep, SessionDep
from .drive import compute_slot

router = APIRouter(prefix="/actuator", tags=["actuator"])


@router.post("/evaluate", response_model=ActuatorEvaluateOut)
def evaluate(body: ActuatorEvaluateIn, _user: CanCompute, services: ServicesDep) -> dict[str, Any]:
    """u-inversion (W13)–(W17) of the design, its simulation, every element's energy, (W19) tracking,
    peak (W20) force, and the mechanism of Fig 2 over the stride's knee angles."""
    with compute_slot(services, "the actuator designer"):
        gait = winter_knee_gait(body.cadence, body.body_mass_kg)
        exploration = explore_design(body.model, body.design, gait, body.fixed, body.ballscrew)
    return finite_json(exploration.to_dict())  # type: ignore[return-value]


def _optimization(session: Session, optimization_id: str, user: AuthenticatedUser) -> Job:
    found = crud.owned_actuator_optimization(session, optimization_id=optimization_id, clinic_id=user.clinic_id)
    if found is None:
        raise not_found("actuator optimization", optimization_id)
    return found


def _out(job: Job, *, with_result: bool = True) -> ActuatorOptimizationOut:
    result = job.result if job.state is JobState.succeeded else None
    return ActuatorOptimizationOut(
        id=job.id, state=job.state, progress=job.progress, message=job.message, error=job.error,
        created_at=job.created_at, finished_at=job.finished_at,
        params=ActuatorOptimizeParams.model_validate(job.params or {}),
        best_cost_c=result.get("best_cost_c") if result else None, result=result if with_result else None)


@router.post("/optimizations", response_model=ActuatorOptimizationOut, status_code=202)
def start_optimization(body: ActuatorOptimizeParams, user: CanCompute, session: SessionDep,
                       services: ServicesDep) -> ActuatorOptimizationOut:
    """Queue a BBO run (Table I's settings by default) of the model's design over Table II, cost (W18)."""
    job = crud.queue_actuator_optimization(session, clinic_id=user.clinic_id, params=body,
                                           max_attempts=services.settings.regenlab_job_max_attempts)
    session.commit()
    services.wake_jobs()
    return _out(job)


@router.get("/optimizations", response_model=list[ActuatorOptimizationOut])
def list_optimizations(user: CanRead, session: SessionDep) -> list[ActuatorOptimizationOut]:
    """The clinic's newest runs (at most 50), newest first, without their records (`best_cost_c` says how good)."""
    return [_out(job, with_result=False) for job in crud.actuator_optimizations(session, clinic_id=user.clinic_id)]


@router.get("/optimizations/{optimization_id}", response_model=ActuatorOptimizationOut)
def get_optimization(optimization_id: str, user: CanRead, session: SessionDep) -> ActuatorOptimizationOut:
    return _out(_optimization(session, optimization_id, user))
