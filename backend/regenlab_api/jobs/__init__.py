"""Jobs on the worker pool: rows in the database, leases, a dispatcher, Dask execution."""

from __future__ import annotations

from ..services import JobRunner, Services


def make_job_runner(services: Services) -> JobRunner:
    from .dispatcher import Dispatcher

    return Dispatcher(services)
