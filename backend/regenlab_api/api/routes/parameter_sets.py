"""Controller parameter sets: the schema the tuning form is drawn from, and a patient's revisions.

`GET /api/parameter-schema` is `ControllerParams`'s JSON Schema: for every field its unit
(`x-unit`), default, physical bounds (`minimum`/`maximum`), clinical range
(`x-clinical-range`), label, symbol and one-line meaning (`description`).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from regenlab_schema import ControllerParams

from ..deps import SignedIn

router = APIRouter(tags=["parameter-sets"])


@router.get("/parameter-schema", responses={200: {"description": "ControllerParams as a JSON Schema with units, "
                                                                 "defaults, physical bounds and clinical ranges"}})
def get_parameter_schema(_user: SignedIn) -> dict[str, Any]:
    """The control-law parameters' JSON Schema (`x-clinical-range`: [low, high] in the field's unit)."""
    return ControllerParams.model_json_schema()
