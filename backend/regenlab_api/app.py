"""The FastAPI application factory.  Nothing is built at import time."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.routing import APIRoute

from .config import Settings
from .db import make_engine, make_session_factory
from .migrate import upgrade_to_head
from .problems import install_problem_handlers
from .services import Services


def _operation_id(route: APIRoute) -> str:
    tag = route.tags[0] if route.tags else "default"
    return f"{tag}-{route.name}"


def sweep_leftovers(settings: Settings) -> None:
    """What processes that died left half-written: staged uploads and column-cache builds."""
    from regenlab_worker.column_cache import ColumnCache

    from .blobs import BlobStore

    BlobStore(settings.blob_dir).sweep_staging()
    ColumnCache.in_data_dir(settings.regenlab_data_dir).sweep_unfinished()


def create_app(settings: Settings | None = None, *, run_jobs: bool = True, viewer: Any = None) -> FastAPI:
    """Build the app.  `run_jobs=False` leaves job dispatch to another process (or a test);
    `viewer` is the viewer process's client (`regenlab serve`), else the app keeps its own sessions."""
    settings = settings or Settings()
    engine = make_engine(settings)
    upgrade_to_head(engine)
    services = Services(settings=settings, engine=engine, session_factory=make_session_factory(engine))
    sweep_leftovers(settings)
    if run_jobs:
        from .jobs import make_job_runner

        services.job_runner = make_job_runner(services)
    own_viewer = viewer is None
    if own_viewer:
        from .viewer.hub import ViewerHub

        viewer = ViewerHub()
    services.viewer = viewer

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        if services.job_runner is not None:
            services.job_runner.start()
        try:
            yield
        finally:
            if services.job_runner is not None:
                services.job_runner.stop()
            if own_viewer:
                services.viewer.stop()
            engine.dispose()

    app = FastAPI(title="RegenLab", version="0.1.0", lifespan=lifespan, generate_unique_id_function=_operation_id)
    app.state.services = services
    install_problem_handlers(app)
    from .api import api_router

    app.include_router(api_router, prefix="/api")
    from .openapi import install_openapi

    install_openapi(app)
    from .api.fast_paths import StridesFastPath

    app.add_middleware(StridesFastPath)
    from .security_headers import SecurityHeaders

    app.add_middleware(SecurityHeaders, production=settings.regenlab_env == "production")  # outermost
    from .viewer.proxy import mount_viewer

    mount_viewer(app)
    from .frontend import mount_frontend

    mount_frontend(app)
    return app
