"""Values made storable as JSON."""

from __future__ import annotations

import math


def finite_json(value: object) -> object:
    """The value with every non-finite float as None (JSON, and PostgreSQL's json, have no NaN or ∞)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(item) for item in value]
    return value
