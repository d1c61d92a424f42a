"""Long-running processes: the API server (with its dispatcher) and a worker for an external scheduler."""

from __future__ import annotations

import asyncio
import logging
import signal

import uvicorn
from distributed import Nanny

from .app import create_app
from .config import Settings

log = logging.getLogger("regenlab.serve")
GRACEFUL_SHUTDOWN_S = 10


def serve(host: str, port: int, settings: Settings | None = None) -> None:
    """Run the API on host:port until SIGINT/SIGTERM; the app's lifespan starts and stops the dispatcher
    (and with it the embedded Dask cluster unless `REGENLAB_SCHEDULER_ADDRESS` is set)."""
    app = create_app(settings or Settings())
    uvicorn.run(app, host=host, port=port, log_level="info", timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S)


def run_worker(settings: Settings | None = None, *, nthreads: int = 1, name: str | None = None) -> None:
    """Run one Dask worker (under a nanny that restarts it if it dies) for the configured scheduler,
    until SIGINT/SIGTERM or until the scheduler closes it."""
    settings = settings or Settings()
    address = settings.regenlab_scheduler_address
    if not address:
        raise SystemExit("regenlab worker: set REGENLAB_SCHEDULER_ADDRESS (tcp://host:port) of the Dask scheduler")
    local_dir = settings.regenlab_data_dir.resolve() / "dask"
    local_dir.mkdir(parents=True, exist_ok=True)
    asyncio.run(_run_worker(address, nthreads=nthreads, name=name, local_directory=str(local_dir)))


async def _run_worker(address: str, *, nthreads: int, name: str | None, local_directory: str) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    async with Nanny(address, nthreads=nthreads, name=name, local_directory=local_directory) as nanny:
        log.info("worker %s connected to %s", nanny.worker_address, address)
        finished = asyncio.ensure_future(nanny.finished())
        stopped = asyncio.ensure_future(stop.wait())
        await asyncio.wait({finished, stopped}, return_when=asyncio.FIRST_COMPLETED)
        for pending in (finished, stopped):
            pending.cancel()
