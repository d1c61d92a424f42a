"""What a worker machine runs: RegenLab's job kinds on a Dask worker.

Depends on the core (`regenlab_core`) and the contracts (`regenlab_schema`) only — no web
framework, no database: the service resolves each job into a `JobSpec`, follows its progress
and stores its outcome.  Modules:

- `kinds`: one compute function per job kind, and `run`, which turns an attempt into a `JobOutcome`;
- `storage`: `TrialStore`, the blobs and decoded columns of a data directory (`column_cache`);
- `pool`: the Dask side — `run_job` (what the service submits), progress events, cancellation,
  the worker process with its storage, and TLS for the cluster;
- `__main__`: `python -m regenlab_worker`, a worker for an external scheduler.
"""
