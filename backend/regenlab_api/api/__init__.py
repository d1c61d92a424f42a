"""HTTP routes, mounted under /api."""

import importlib
import importlib.util

from fastapi import APIRouter

from .routes import auth, devices, health, patients, trials

api_router = APIRouter()
for _module in (health, auth, patients, devices, trials):
    api_router.include_router(_module.router)

# The jobs routes are built separately; include them once the module exists.
if importlib.util.find_spec(f"{__name__}.routes.jobs") is not None:
    api_router.include_router(importlib.import_module(f"{__name__}.routes.jobs").router)
api_router.include_router(importlib.import_module(f"{__name__}.routes.drive").router)
