"""Long-running processes: the API server (with its dispatcher) and a worker for an external scheduler.

`serve` is one supervising process and N HTTP worker processes sharing one listening socket.
The supervisor runs the machine's one job dispatcher (and with it the embedded Dask cluster
unless `REGENLAB_SCHEDULER_ADDRESS` is set) and restarts workers that die; the workers only
serve HTTP, and wake the dispatcher with a loopback datagram when they queue or cancel a job.
The 3D viewer's sessions live in one more process beside them (`viewer.process`).
"""

from __future__ import annotations

import ctypes
import functools
import logging
import os
import signal
import sys

import uvicorn
from fastapi import FastAPI
from uvicorn.supervisors import Multiprocess

from regenlab_worker import pool as worker_pool
from regenlab_worker.pool import tls_security

from .app import create_app
from .config import Settings
from .db import make_engine, make_session_factory
from .jobs import make_job_runner
from .jobs.wake import RemoteWake, WakeListener
from .migrate import upgrade_to_head
from .services import Services
from .viewer.process import RemoteViewer, ViewerProcess

log = logging.getLogger("regenlab.serve")
GRACEFUL_SHUTDOWN_S = 10
# uvicorn pings each HTTP worker and kills one that has not answered within this; a worker
# importing the app on a loaded machine can take longer than uvicorn's 5 s default, and was
# then killed and restarted over and over before it ever served.
WORKER_HEALTHCHECK_TIMEOUT_S = 60.0
MAX_DEFAULT_WORKERS = 4
_PR_SET_PDEATHSIG = 1


def default_workers() -> int:
    """HTTP worker processes when none are asked for: one per CPU this process may use, at
    least 2 (an upload's validation parse then never holds up every other request) and at most
    `MAX_DEFAULT_WORKERS` (the analysis runs in the Dask workers, not here)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(2, min(cpus, MAX_DEFAULT_WORKERS))


def serve(host: str, port: int, settings: Settings | None = None, *, workers: int | None = None,
          access_log: bool = False) -> None:
    """Run the API on host:port with `workers` HTTP processes (default `default_workers()`) and
    this process's dispatcher, until SIGINT/SIGTERM; running jobs are handed back on the way out."""
    settings = settings or Settings()
    engine = make_engine(settings)
    upgrade_to_head(engine)  # once, before any worker starts
    services = Services(settings=settings, engine=engine, session_factory=make_session_factory(engine))
    dispatcher = make_job_runner(services)
    waker = WakeListener(dispatcher.notify)
    viewer = ViewerProcess()
    app_factory = functools.partial(worker_app, settings, waker.address, os.getpid(), viewer.address, viewer.authkey)
    config = uvicorn.Config(app_factory, factory=True, host=host, port=port, workers=workers or default_workers(),
                            log_level="info", access_log=access_log, timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
                            timeout_worker_healthcheck=WORKER_HEALTHCHECK_TIMEOUT_S,
                            server_header=False)  # no "server: uvicorn" banner
    # A port in use ends this here, before any job is claimed; from here SIGINT/SIGTERM are queued
    # for the supervisor, so a stop during the cluster's start-up still hands the jobs back.
    supervisor = Multiprocess(config, sockets=[config.bind_socket()])
    viewer.start()
    dispatcher.start()
    waker.start()
    try:
        supervisor.run()
    finally:
        waker.stop()
        dispatcher.stop()
        viewer.stop()
        engine.dispose()


def worker_app(settings: Settings, wake_address: str, supervisor_pid: int, viewer_address: str,
               viewer_authkey: bytes) -> FastAPI:
    """The app of one HTTP worker process of `serve`: no dispatcher of its own, jobs it queues
    wake the supervisor's, viewer sessions live in the supervisor's viewer process.  The worker
    ends when the supervisor does, even if it was killed."""
    _end_with(supervisor_pid)
    app = create_app(settings, run_jobs=False, viewer=RemoteViewer(viewer_address, viewer_authkey))
    app.state.services.job_runner = RemoteWake(wake_address)
    return app


def _end_with(supervisor_pid: int) -> None:
    """SIGTERM this process when its parent dies (Linux); end now if it is already gone."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
    if os.getppid() != supervisor_pid:
        raise SystemExit("regenlab serve: the supervising process is gone")


def run_worker(settings: Settings | None = None, *, nthreads: int = 1, name: str | None = None) -> None:
    """`regenlab worker`: one worker for the configured external scheduler, reading the data
    directory of these settings (what `python -m regenlab_worker` runs on a worker machine)."""
    settings = settings or Settings()
    address = settings.regenlab_scheduler_address
    if not address:
        raise SystemExit("regenlab worker: set REGENLAB_SCHEDULER_ADDRESS (tls://host:port) of the Dask scheduler")
    security = tls_security(settings.regenlab_dask_tls_ca_file, settings.regenlab_dask_tls_cert_file,
                            settings.regenlab_dask_tls_key_file)
    worker_pool.run_worker(address, settings.regenlab_data_dir, security=security, nthreads=nthreads, name=name)
