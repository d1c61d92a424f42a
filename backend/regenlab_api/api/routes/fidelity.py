"""`GET /api/fidelity`: the fidelity report (`regenlab_core.fidelity`) with the defaults.

The report needs no clinic objects: it is computed once per API process (a few seconds of CPU,
in the threadpool) and its body kept in the response cache; concurrent first requests wait for
the one computation.
"""

from __future__ import annotations

import orjson
from fastapi import APIRouter, Response

from regenlab_core.fidelity import fidelity_report

from ...fidelity_schemas import FidelityReportOut
from ...services import Services
from ..deps import CanRead, ServicesDep

router = APIRouter(tags=["fidelity"])

CACHE_KEY = ("fidelity", "report", "defaults")


def report_body() -> bytes:
    """The report with `DeviceProfile()` and `ControllerParams()`, as JSON."""
    return orjson.dumps(fidelity_report().to_dict())


def cached_report(services: Services) -> bytes:
    return services.response_cache.get_or_build(CACHE_KEY, report_body)


@router.get("/fidelity", response_model=FidelityReportOut)
def fidelity(_user: CanRead, services: ServicesDep) -> Response:
    """Every dissertation figure RegenLab recomputes: the dissertation's value or band with its
    tolerance and reason, RegenLab's value, the residual and the inputs used."""
    return Response(cached_report(services), media_type="application/json",
                    headers={"Cache-Control": "private, no-cache"})
