"""Who may talk to the Dask cluster that runs RegenLab's jobs.

A Dask scheduler or worker runs whatever code a connected client submits, so an open port is
code execution for anyone who reaches it.  The embedded cluster of `regenlab serve` therefore
uses TLS with credentials made afresh at every start (`Security.temporary()`: a self-signed
certificate held in memory, shared only with the processes the supervisor spawns): another
user of the machine, or anything else on loopback, cannot submit work.  A multi-machine
deployment gives every party the same CA and a certificate signed by it through
REGENLAB_DASK_TLS_CA_FILE, _CERT_FILE and _KEY_FILE (see deploy/README.md); without them an
external scheduler is reached over plain TCP, for a network that is trusted as a whole.
"""

from __future__ import annotations

import logging

from distributed.security import Security

from ..config import Settings

log = logging.getLogger("regenlab.jobs")


def embedded_cluster_security() -> Security:
    """Fresh TLS credentials for an embedded cluster (client, scheduler and workers alike)."""
    return Security.temporary()


def external_cluster_security(settings: Settings) -> Security | None:
    """TLS from the configured files for an external scheduler and its workers, else None (TCP)."""
    files = (settings.regenlab_dask_tls_ca_file, settings.regenlab_dask_tls_cert_file,
             settings.regenlab_dask_tls_key_file)
    if not any(files):
        log.warning("the external Dask scheduler is reached without TLS: anyone who can reach it can run code; "
                    "set REGENLAB_DASK_TLS_CA_FILE, _CERT_FILE and _KEY_FILE")
        return None
    ca, cert, key = (str(path) for path in files)
    return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, tls_scheduler_cert=cert,
                    tls_scheduler_key=key, tls_worker_cert=cert, tls_worker_key=key, require_encryption=True)
