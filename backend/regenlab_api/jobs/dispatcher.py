"""The dispatcher: claims job rows and runs them on Dask, re-running attempts that were lost.

One background thread, in the supervising process of `regenlab serve` (or in the API process
of `create_app(run_jobs=True)`).  Each tick (every `regenlab_dispatch_interval_s`, or
at once after `notify()`, which a job queued or cancelled and an attempt finishing all call) it
collects finished futures, renews the leases of its attempts in
flight, and claims as many jobs as the cluster has free threads.  A worker that dies makes
its future fail with `KilledWorker` (the embedded scheduler allows no silent retries), and the
job goes back to the queue for a new attempt; a dispatcher that dies stops renewing, and any
dispatcher claims the job once the lease has expired.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import uuid
from dataclasses import dataclass
from typing import Any

from distributed import Client, Future, LocalCluster
from distributed.scheduler import KilledWorker
from distributed.security import Security

from ..services import Services
from . import store
from .cluster_security import embedded_cluster_security, external_cluster_security
from .tasks import TASKS

log = logging.getLogger("regenlab.jobs")
TEST_DELAY_ENV = "REGENLAB_TEST_JOB_DELAY_S"
_CONNECT_TIMEOUT_S = 10.0
_CLOSE_TIMEOUT_S = 15.0


@dataclass
class _InFlight:
    future: Future
    lease_owner: str


def test_delay_s() -> float:
    """`REGENLAB_TEST_JOB_DELAY_S`: tests stretch each analysis by this many seconds (default 0)."""
    return max(float(os.environ.get(TEST_DELAY_ENV, "0") or 0), 0.0)


class Dispatcher:
    """Runs queued jobs on an embedded LocalCluster, or on `regenlab_scheduler_address` if set."""

    def __init__(self, services: Services) -> None:
        self.services = services
        self.settings = services.settings
        self.dispatcher_id = f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.test_delay_s = test_delay_s()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._cluster: LocalCluster | None = None
        self._client: Client | None = None
        self._in_flight: dict[str, _InFlight] = {}
        self._security: Security | None = None

    # -- the JobRunner protocol ------------------------------------------------------------

    def start(self) -> None:
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name="regenlab-dispatcher", daemon=True)
        self._thread.start()

    def notify(self) -> None:
        self._wake.set()

    def stop(self) -> None:
        """Stop claiming, close the cluster (or the client), hand running jobs back to the queue."""
        self._stopping.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=2 * _CLOSE_TIMEOUT_S)
            self._thread = None

    # -- for operators and tests -----------------------------------------------------------

    def wait_ready(self, timeout_s: float) -> bool:
        """True once connected to a scheduler with workers."""
        return self._ready.wait(timeout_s)

    @property
    def scheduler_address(self) -> str | None:
        return self._client.scheduler.address if self._client is not None else None

    @property
    def security(self) -> Security | None:
        """The credentials a client of this dispatcher's cluster needs (None: plain TCP)."""
        return self._security

    # -- the thread ------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            if not self._connect():
                return
            self._ready.set()
            while not self._stopping.is_set():
                self._wake.clear()
                try:
                    self._tick()
                except Exception:  # noqa: BLE001 - a database outage must not end dispatching
                    log.exception("dispatch tick failed; retrying at the next tick")
                self._wake.wait(self.settings.regenlab_dispatch_interval_s)
        finally:
            self._shutdown()

    def _connect(self) -> bool:
        while not self._stopping.is_set():
            try:
                self._client = self._make_client()
                return True
            except Exception as error:  # noqa: BLE001 - scheduler not up yet: keep trying
                log.warning("cannot reach the Dask scheduler (%s); retrying", error)
                self._stopping.wait(self.settings.regenlab_dispatch_interval_s)
        return False

    def _make_client(self) -> Client:
        address = self.settings.regenlab_scheduler_address
        if address:
            self._security = external_cluster_security(self.settings)
            return Client(address, timeout=_CONNECT_TIMEOUT_S, set_as_default=False, security=self._security)
        local_dir = self.settings.regenlab_data_dir.resolve() / "dask"
        local_dir.mkdir(parents=True, exist_ok=True)
        security = self._security = embedded_cluster_security()  # see cluster_security: no one else may submit work
        self._cluster = LocalCluster(
            n_workers=self.settings.regenlab_local_workers, processes=True, threads_per_worker=1,
            dashboard_address=None, host="127.0.0.1", local_directory=str(local_dir),
            scheduler_kwargs={"allowed_failures": 0}, silence_logs=logging.ERROR, security=security,
        )
        return Client(self._cluster, set_as_default=False, security=security)

    def _tick(self) -> None:
        self._collect()
        self._renew()
        free = self._slots() - len(self._in_flight)
        if free <= 0 or self._stopping.is_set():
            return
        factory = self.services.session_factory
        for job in store.claim_next(factory, self.dispatcher_id, self.settings.regenlab_job_lease_s, limit=free):
            self._submit(job)

    def _slots(self) -> int:
        if self._cluster is not None:
            return self.settings.regenlab_local_workers
        assert self._client is not None
        return max(1, sum(self._client.nthreads().values()))

    def _submit(self, job: store.ClaimedJob) -> None:
        assert self._client is not None
        task = TASKS.get(job.kind)
        factory = self.services.session_factory
        if task is None:
            store.fail(factory, job.id, job.lease_owner, {"code": "unknown_job_kind", "detail": job.kind}, retry=False)
            return
        future = self._client.submit(
            task, job.id, self.settings.sqlalchemy_url, str(self.settings.regenlab_data_dir.resolve()),
            job.lease_owner, limits=self.settings.read_limits, lease_s=self.settings.regenlab_job_lease_s,
            test_delay_s=self.test_delay_s,
            key=f"{job.kind}-{job.id}-{job.lease_owner.rsplit('/', 1)[1]}", pure=False, retries=0,
        )
        self._in_flight[job.id] = _InFlight(future, job.lease_owner)
        future.add_done_callback(lambda _done: self.notify())  # its slot is free: claim the next job now
        log.info("job %s attempt %d submitted", job.id, job.attempt)

    def _collect(self) -> None:
        """Finished futures: an attempt that ended without completing its job is re-queued (or failed)."""
        factory = self.services.session_factory
        for job_id, run in list(self._in_flight.items()):
            status = run.future.status
            if status in ("pending",):
                continue
            del self._in_flight[job_id]
            if status == "finished":
                store.requeue(factory, job_id, run.lease_owner, "the attempt ended without a result")
            elif status == "error":
                self._attempt_errored(job_id, run)
            else:  # cancelled or lost: the scheduler no longer knows the task
                store.requeue(factory, job_id, run.lease_owner, f"the task was {status} by the scheduler")

    def _attempt_errored(self, job_id: str, run: _InFlight) -> None:
        factory = self.services.session_factory
        error: Any = run.future.exception(timeout=_CONNECT_TIMEOUT_S)
        if isinstance(error, KilledWorker):
            state = store.requeue(factory, job_id, run.lease_owner, "the worker running the job died")
            log.warning("job %s: worker died; now %s", job_id, state)
            return
        detail = f"{type(error).__name__}: {error}"
        state = store.fail(factory, job_id, run.lease_owner, {"code": "job_error", "detail": detail}, retry=True)
        log.error("job %s attempt failed (%s); now %s", job_id, detail, state)

    def _renew(self) -> None:
        """Keep the leases of this dispatcher's attempts, including ones still waiting for a worker."""
        factory = self.services.session_factory
        for job_id, run in list(self._in_flight.items()):
            if not store.heartbeat(factory, job_id, run.lease_owner, self.settings.regenlab_job_lease_s):
                del self._in_flight[job_id]
                run.future.cancel()

    def _shutdown(self) -> None:
        """Leases first: an attempt still running sees at its next check that it lost the job and
        stops, so the cluster closes promptly and the next dispatcher may start over at once."""
        try:
            released = store.release_owned(self.services.session_factory, self.dispatcher_id)
            if released:
                log.info("released %d running job(s) for another dispatcher", released)
        except Exception:  # noqa: BLE001 - the leases then expire instead
            log.exception("releasing job leases failed")
        try:
            for run in self._in_flight.values():
                run.future.cancel()
            if self._client is not None:
                self._client.close(timeout=_CLOSE_TIMEOUT_S)
            if self._cluster is not None:
                self._cluster.close(timeout=_CLOSE_TIMEOUT_S)
        except Exception:  # noqa: BLE001 - shutting down regardless
            log.exception("closing the Dask cluster failed")
        finally:
            self._in_flight.clear()
            self._client = self._cluster = None
