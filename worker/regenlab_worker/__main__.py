"""`python -m regenlab_worker`: one RegenLab worker for an external Dask scheduler.

Options fall back to the environment a deployment already sets: REGENLAB_SCHEDULER_ADDRESS,
REGENLAB_DATA_DIR and REGENLAB_DASK_TLS_CA_FILE / _CERT_FILE / _KEY_FILE.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from .pool import run_worker, tls_security


def _parser() -> argparse.ArgumentParser:
    env = os.environ.get
    parser = argparse.ArgumentParser(prog="python -m regenlab_worker", description=__doc__)
    parser.add_argument("--scheduler", default=env("REGENLAB_SCHEDULER_ADDRESS", ""),
                        help="tls://host:port or tcp://host:port of the Dask scheduler")
    parser.add_argument("--data-dir", default=env("REGENLAB_DATA_DIR", "var"),
                        help="the deployment's data directory (blobs and column cache), as mounted here")
    parser.add_argument("--nthreads", type=int, default=1, help="jobs this worker runs at once")
    parser.add_argument("--name", default=None, help="worker name shown by the scheduler")
    parser.add_argument("--tls-ca-file", default=env("REGENLAB_DASK_TLS_CA_FILE", ""))
    parser.add_argument("--tls-cert-file", default=env("REGENLAB_DASK_TLS_CERT_FILE", ""))
    parser.add_argument("--tls-key-file", default=env("REGENLAB_DASK_TLS_KEY_FILE", ""))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if not args.scheduler:
        print("regenlab worker: give --scheduler or set REGENLAB_SCHEDULER_ADDRESS (tls://host:port)", file=sys.stderr)
        return 2
    if args.nthreads < 1:
        print("regenlab worker: --nthreads must be 1 or more", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        security = tls_security(args.tls_ca_file, args.tls_cert_file, args.tls_key_file)
    except ValueError as error:
        print(f"regenlab worker: {error}", file=sys.stderr)
        return 2
    run_worker(args.scheduler, args.data_dir, security=security, nthreads=args.nthreads, name=args.name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
