"""`GET /api/health`: liveness and database reachability, no authentication."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from ..deps import PublicRoute, ServicesDep

router = APIRouter(tags=["health"])


@router.get("/health", dependencies=[PublicRoute])
def health(services: ServicesDep) -> dict[str, str]:
    with services.engine.connect() as connection:
        connection.execute(text("SELECT 1"))
    return {"status": "ok", "database": services.engine.dialect.name}
