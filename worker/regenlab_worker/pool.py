"""RegenLab on Dask: the function the service submits, how an attempt talks back, the worker
process, and who may connect.

- `run_job` is what the dispatcher submits: a `JobSpec` (as JSON) in, a `JobOutcome` out.
  It finds the worker's `TrialStore` in the `StoragePlugin` its worker was started with.
- Progress goes out as Dask events on `PROGRESS_TOPIC` (`JobProgress`), which the dispatcher
  subscribes to and writes to the job's row; cancellation comes in as the Dask `Event` named
  `cancel_event_name(lease_owner)`, checked between steps.  A worker never touches the
  database, so a worker machine needs neither the web service nor a database driver.
- Security: a Dask scheduler or worker runs whatever code a connected client submits, so an
  open port is code execution for anyone who reaches it.  The embedded cluster of
  `regenlab serve` uses `temporary_security()`: TLS with a certificate made afresh at every
  start, held in memory and shared only with the processes the supervisor spawns.  A
  multi-machine deployment gives every party the same CA and a certificate signed by it
  (`tls_security`, see deploy/README.md); without them an external scheduler is reached over
  plain TCP, for a network that is trusted as a whole.
"""

from __future__ import annotations

import asyncio
import logging
import os
import signal
from pathlib import Path
from typing import Any

from distributed import Event, Nanny, get_worker
from distributed.diagnostics.plugin import WorkerPlugin
from distributed.security import Security

from regenlab_core import knee_physics
from regenlab_schema.jobs import JobProgress, JobSpec

from . import kinds
from .storage import TrialStore
from .tls import check_tls_files

log = logging.getLogger("regenlab.worker")
PROGRESS_TOPIC = "regenlab.job-progress"
STORAGE_PLUGIN = "regenlab-storage"


def cancel_event_name(lease_owner: str) -> str:
    """The Dask Event the dispatcher sets to stop one attempt."""
    return f"regenlab-cancel-{lease_owner}"


class StoragePlugin(WorkerPlugin):
    """Gives a worker the data directory it reads blobs and columns from."""

    name = STORAGE_PLUGIN

    def __init__(self, data_dir: str | os.PathLike[str]) -> None:
        self.data_dir = str(data_dir)
        self.store: TrialStore | None = None

    def setup(self, worker: Any) -> None:
        self.store = TrialStore(self.data_dir)
        knee_physics.build_numpy_api()  # compiled once per worker, before its first job


class PoolContext:
    """A `kinds.JobContext` for an attempt running on a Dask worker."""

    def __init__(self, spec: JobSpec, store: TrialStore) -> None:
        self.spec, self.store = spec, store
        self._cancel = Event(cancel_event_name(spec.lease_owner))

    def progress(self, percent: float, message: str) -> None:
        report = JobProgress(job_id=self.spec.job_id, lease_owner=self.spec.lease_owner,
                             progress_percent=min(max(percent, 0.0), 100.0), message=message[:500])
        get_worker().log_event(PROGRESS_TOPIC, report.model_dump(mode="json"))

    def check_cancelled(self) -> None:
        if self._cancel.is_set():
            raise kinds.JobCancelled()


def run_job(spec_json: dict[str, Any]) -> dict[str, Any]:
    """The task the dispatcher submits: one attempt of one job, its `JobOutcome` as JSON."""
    plugin = get_worker().plugins.get(STORAGE_PLUGIN)
    if not isinstance(plugin, StoragePlugin) or plugin.store is None:
        raise RuntimeError("this Dask worker has no RegenLab storage: start it with "
                           "`python -m regenlab_worker --data-dir DIR` (or `regenlab worker`)")
    spec = JobSpec.model_validate(spec_json)
    return kinds.run(spec, PoolContext(spec, plugin.store)).model_dump(mode="json")


def temporary_security() -> Security:
    """Fresh TLS credentials for an embedded cluster (client, scheduler and workers alike)."""
    return Security.temporary()


def tls_security(ca_file: str, cert_file: str, key_file: str) -> Security | None:
    """TLS from PEM files (one CA; this party's certificate and key), or None when none is
    given (plain TCP).  The same files serve the scheduler, the workers and the service."""
    if not (ca_file or cert_file or key_file):
        log.warning("the Dask cluster is reached without TLS: anyone who can reach it can run code; "
                    "set REGENLAB_DASK_TLS_CA_FILE, _CERT_FILE and _KEY_FILE")
        return None
    check_tls_files(ca_file, cert_file, key_file)
    return Security(tls_ca_file=ca_file, tls_client_cert=cert_file, tls_client_key=key_file,
                    tls_scheduler_cert=cert_file, tls_scheduler_key=key_file, tls_worker_cert=cert_file,
                    tls_worker_key=key_file, require_encryption=True)


def run_worker(scheduler_address: str, data_dir: str | os.PathLike[str], *, security: Security | None,
               nthreads: int = 1, name: str | None = None) -> None:
    """Run one Dask worker (under a nanny that restarts it if it dies) for the scheduler, until
    SIGINT/SIGTERM or until the scheduler closes it."""
    local_dir = Path(data_dir).resolve() / "dask"
    local_dir.mkdir(parents=True, exist_ok=True)
    asyncio.run(_serve(scheduler_address, nthreads=nthreads, name=name, local_directory=str(local_dir),
                       security=security, plugin=StoragePlugin(Path(data_dir).resolve())))


async def _serve(address: str, *, nthreads: int, name: str | None, local_directory: str, security: Security | None,
                 plugin: StoragePlugin) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    async with Nanny(address, nthreads=nthreads, name=name, local_directory=local_directory, security=security,
                     plugins=(plugin,)) as nanny:
        log.info("worker %s connected to %s", nanny.worker_address, address)
        finished = asyncio.ensure_future(nanny.finished())
        stopped = asyncio.ensure_future(stop.wait())
        await asyncio.wait({finished, stopped}, return_when=asyncio.FIRST_COMPLETED)
        for pending in (finished, stopped):
            pending.cancel()
