# Dask configuration of the scheduler machine (DASK_CONFIG=/etc/regenlab/scheduler.yaml).
distributed:
  scheduler:
    # RegenLab counts a job's attempts in its own database and retries there; a task the
    # scheduler retried silently would be an attempt nobody counted.
    allowed-failures: 0
  comm:
    require-encryption: true
    tls:
      ca-file: /etc/regenlab/tls/ca.pem
      scheduler:
        cert: /etc/regenlab/tls/scheduler.pem
        key: /etc/regenlab/tls/scheduler.key
