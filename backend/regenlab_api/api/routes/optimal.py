"""Optimal regeneration (dissertation Appendices I–II).

`GET /api/optimal/servo` answers the Appendix I problem synchronously, from its query alone
(no clinic objects), for the page's sliders: the core's `regenlab_core.optimal.servo.solve_servo`,
a few milliseconds at the default 201 points.  The route is a plain `def` (the threadpool).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from regenlab_core.optimal.servo import solve_servo
from regenlab_schema.optimal import ServoProblem, ServoSolution

from ..deps import CanCompute

router = APIRouter(prefix="/optimal", tags=["optimal"])


@router.get("/servo", response_model=ServoSolution, responses={
    422: {"description": "a parameter is missing or outside its range (the problem names it)"}})
def servo(problem: Annotated[ServoProblem, Query()], _user: CanCompute) -> ServoSolution:
    """The optimal damping B*(t) (5.19) of the mass-damper on a DC motor of Fig 5.14 over the
    horizon T, the current, velocity and position under it, the constant behaviours B_MPT (5.12),
    B_EFF (5.13) and B_E, the regenerated energy (5.15), the cost with kinematic goals (5.21)
    and the eigenvalues (5.20)."""
    return ServoSolution(**solve_servo(problem))
