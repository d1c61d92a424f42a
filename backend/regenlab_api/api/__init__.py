"""HTTP routes, mounted under /api.

Each route's access rule (see `permissions`) is published in its OpenAPI operation as
`x-regenlab-permission`; a route that declares none (or several) publishes none, which the
role-inventory test refuses.
"""

from fastapi import APIRouter
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute

from ..permissions import OPENAPI_KEY
from .deps import AccessRule
from .routes import (actuator, auth, comparisons, devices, drive, fidelity, health, identifications, jobs, optimal,
                     parameter_sets, patients, predictions, strides, suggestions, timeseries, trials, uploads, users,
                     viewer)


def access_rules(dependant: Dependant) -> list[str]:
    """The access rules a route's dependency tree declares (a well-declared route has one)."""
    found = [dependant.call.rule] if isinstance(dependant.call, AccessRule) else []
    for sub in dependant.dependencies:
        found += access_rules(sub)
    return sorted(set(found))


def publish_access_rules(router: APIRouter) -> APIRouter:
    """Write each route's rule into its OpenAPI operation (before the router is included:
    FastAPI copies `openapi_extra` when it includes a route)."""
    for route in router.routes:
        if isinstance(route, APIRoute) and route.dependant is not None:
            rules = access_rules(route.dependant)
            extra = {key: value for key, value in (route.openapi_extra or {}).items() if key != OPENAPI_KEY}
            if len(rules) == 1:
                extra[OPENAPI_KEY] = rules[0]
            route.openapi_extra = extra or None
    return router


api_router = APIRouter()
for _module in (health, auth, users, patients, devices, parameter_sets, uploads, trials, strides, timeseries, comparisons,
                predictions, jobs, drive, fidelity, optimal, identifications, suggestions, actuator, viewer):
    api_router.include_router(publish_access_rules(_module.router))
