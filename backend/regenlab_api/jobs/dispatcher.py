"""The dispatcher: claims job rows, runs their attempts on Dask, and keeps the rows true.

One background thread, in the supervising process of `regenlab serve` (or in the API process
of `create_app(run_jobs=True)`).  Each tick (every `regenlab_dispatch_interval_s`, or at once
after `notify()`, which a job queued or cancelled, an attempt finishing and a progress report
all call) it writes the progress its attempts reported, renews their leases, passes on
cancellations, stores the outcomes of finished attempts and claims as many jobs as the
cluster has free threads.

Workers never touch the database: an attempt is `regenlab_worker.pool.run_job` on a `JobSpec`
whose parameters this side resolves (`attempts.attempt_spec`); its progress comes back as Dask
events, its outcome as the future's result, and that outcome is stored in one transaction
guarded by the attempt's lease (`attempts.store_outcome`), so a job completes exactly once
however often it is attempted.  A worker that dies makes its future fail with
`KilledWorker` (the embedded scheduler allows no silent retries) and the job goes back to the
queue; a dispatcher that dies stops renewing, and any dispatcher claims the job once the
lease has expired.
"""

from __future__ import annotations

import logging
import os
import queue
import socket
import threading
import uuid
from dataclasses import dataclass
from typing import Any

from distributed import Client, Event, Future, LocalCluster
from distributed.scheduler import KilledWorker
from distributed.security import Security

from regenlab_schema.jobs import JobOutcome, JobProgress
from regenlab_worker.pool import PROGRESS_TOPIC, StoragePlugin, cancel_event_name, run_job, temporary_security
from regenlab_worker.pool import tls_security

from ..services import Services
from . import attempts, store

log = logging.getLogger("regenlab.jobs")
_CONNECT_TIMEOUT_S = 10.0
_CLOSE_TIMEOUT_S = 15.0


@dataclass
class _InFlight:
    future: Future
    lease_owner: str


class Dispatcher:
    """Runs queued jobs on an embedded LocalCluster, or on `regenlab_scheduler_address` if set."""

    def __init__(self, services: Services) -> None:
        self.services = services
        self.settings = services.settings
        self.dispatcher_id = f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._cluster: LocalCluster | None = None
        self._client: Client | None = None
        self._security: Security | None = None
        self._in_flight: dict[str, _InFlight] = {}
        self._reports: queue.SimpleQueue[dict[str, Any]] = queue.SimpleQueue()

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
                self._client.subscribe_topic(PROGRESS_TOPIC, self._on_progress)
                return True
            except Exception as error:  # noqa: BLE001 - scheduler not up yet: keep trying
                log.warning("cannot reach the Dask scheduler (%s); retrying", error)
                self._stopping.wait(self.settings.regenlab_dispatch_interval_s)
        return False

    def _make_client(self) -> Client:
        address = self.settings.regenlab_scheduler_address
        if address:
            self._security = tls_security(self.settings.regenlab_dask_tls_ca_file,
                                          self.settings.regenlab_dask_tls_cert_file,
                                          self.settings.regenlab_dask_tls_key_file)
            return Client(address, timeout=_CONNECT_TIMEOUT_S, set_as_default=False, security=self._security)
        data_dir = self.settings.regenlab_data_dir.resolve()
        (data_dir / "dask").mkdir(parents=True, exist_ok=True)
        self._security = temporary_security()  # see regenlab_worker.pool: no one else may submit work
        self._cluster = LocalCluster(
            n_workers=self.settings.regenlab_local_workers, processes=True, threads_per_worker=1,
            dashboard_address=None, host="127.0.0.1", local_directory=str(data_dir / "dask"),
            scheduler_kwargs={"allowed_failures": 0}, silence_logs=logging.ERROR, security=self._security,
            plugins=(StoragePlugin(data_dir),),
        )
        return Client(self._cluster, set_as_default=False, security=self._security)

    def _on_progress(self, event: tuple[float, dict[str, Any]]) -> None:
        """Runs on the client's event loop: hand the report to the dispatcher thread (Dask adds
        the reporting worker's address to the message; it is not part of the report)."""
        self._reports.put({name: value for name, value in event[1].items() if name in JobProgress.model_fields})
        self.notify()

    def _tick(self) -> None:
        self._write_progress()
        self._collect()
        self._renew()
        self._pass_on_cancellations()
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
        factory = self.services.session_factory
        try:
            spec = attempts.attempt_spec(factory, job, self.settings)
        except attempts.NotRunnable as refused:
            store.fail(factory, job.id, job.lease_owner, refused.error, retry=False)
            return
        future = self._client.submit(run_job, spec.model_dump(mode="json"), pure=False, retries=0,
                                     key=f"{job.kind}-{job.id}-{job.lease_owner.rsplit('/', 1)[1]}")
        self._in_flight[job.id] = _InFlight(future, job.lease_owner)
        future.add_done_callback(lambda _done: self.notify())  # its slot is free: claim the next job now
        log.info("job %s attempt %d submitted", job.id, job.attempt)

    def _write_progress(self) -> None:
        """The latest report of each attempt in flight, as a heartbeat with progress."""
        latest: dict[str, JobProgress] = {}
        while True:
            try:
                message = self._reports.get_nowait()
            except queue.Empty:
                break
            try:
                report = JobProgress.model_validate(message)
            except ValueError:
                log.warning("ignored a malformed progress report: %r", message)
                continue
            run = self._in_flight.get(report.job_id)
            if run is not None and run.lease_owner == report.lease_owner:
                latest[report.job_id] = report
        for job_id, report in latest.items():
            if not store.heartbeat(self.services.session_factory, job_id, report.lease_owner,
                                   self.settings.regenlab_job_lease_s, progress=report.progress_percent,
                                   message=report.message):
                self._abandon(job_id)

    def _collect(self) -> None:
        """Finished futures: store the outcome, or queue the job again for another attempt."""
        factory = self.services.session_factory
        for job_id, run in list(self._in_flight.items()):
            status = run.future.status
            if status == "pending":
                continue
            del self._in_flight[job_id]
            if status == "finished":
                outcome = JobOutcome.model_validate(run.future.result(timeout=_CONNECT_TIMEOUT_S))
                log.info("job %s attempt: %s", job_id, attempts.store_outcome(factory, job_id, run.lease_owner, outcome))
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
        for job_id, run in list(self._in_flight.items()):
            if not store.heartbeat(self.services.session_factory, job_id, run.lease_owner,
                                   self.settings.regenlab_job_lease_s):
                self._abandon(job_id)

    def _pass_on_cancellations(self) -> None:
        """Tell the attempts whose job's cancellation was requested to stop at their next check."""
        for job_id in store.cancel_requested_among(self.services.session_factory, list(self._in_flight)):
            self._signal_stop(self._in_flight[job_id].lease_owner)

    def _abandon(self, job_id: str) -> None:
        """The attempt lost its job (cancelled, or its lease went to another dispatcher): stop it
        and forget it; a cancelled job ends cancelled."""
        run = self._in_flight.pop(job_id, None)
        if run is None:
            return
        self._signal_stop(run.lease_owner)
        run.future.cancel()
        if store.is_cancel_requested(self.services.session_factory, job_id):
            store.finish_cancelled(self.services.session_factory, job_id, run.lease_owner)

    def _signal_stop(self, lease_owner: str) -> None:
        assert self._client is not None
        Event(cancel_event_name(lease_owner), client=self._client).set()

    def _shutdown(self) -> None:
        """Leases first: the attempts still running are told to stop, and their jobs go back to
        the queue, so the cluster closes promptly and the next dispatcher may start over at once."""
        try:
            released = store.release_owned(self.services.session_factory, self.dispatcher_id)
            if released:
                log.info("released %d running job(s) for another dispatcher", released)
        except Exception:  # noqa: BLE001 - the leases then expire instead
            log.exception("releasing job leases failed")
        try:
            for run in self._in_flight.values():
                if self._client is not None:
                    self._signal_stop(run.lease_owner)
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
