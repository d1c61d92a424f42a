"""The OpenAPI document: FastAPI's, plus the contract models that no route carries yet.

A parameter set the UI draws a form for before any route takes it as a body (`ControllerParams`,
for the controller tuning form; `ServoProblem`, which `GET /api/optimal/servo` takes as its query,
where FastAPI lists the fields as parameters without the model's labels) still belongs in the document the UI's types and field metadata
are generated from (`frontend/src/api/schema.d.ts`, `fields.ts`).  Its schema goes under
`components.schemas` with its bounds and `x-label`, `x-symbol`, `x-unit`, exactly as a route
taking it would put it there; once a route does, FastAPI's own entry stands.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from regenlab_schema import ControllerParams
from regenlab_schema.optimal import ServoProblem

CONTRACT_MODELS: tuple[type[BaseModel], ...] = (ControllerParams, ServoProblem)
_REF_TEMPLATE = "#/components/schemas/{model}"


def install_openapi(app: FastAPI) -> None:
    """Make `app.openapi()` add the schemas of `CONTRACT_MODELS` that the routes left out."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            document = build()
            _, top = models_json_schema([(model, "validation") for model in CONTRACT_MODELS],
                                        ref_template=_REF_TEMPLATE)
            schemas = document.setdefault("components", {}).setdefault("schemas", {})
            for name, schema in top.get("$defs", {}).items():
                schemas.setdefault(name, schema)
            app.openapi_schema = document
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
