"""The TLS files of a multi-machine cluster: one CA, and each party's certificate and key (PEM)."""

from __future__ import annotations

from pathlib import Path


def check_tls_files(ca_file: str, cert_file: str, key_file: str) -> None:
    """ValueError naming what is missing unless all three are readable files."""
    missing = [name for name, path in (("CA", ca_file), ("certificate", cert_file), ("key", key_file))
               if not path or not Path(path).is_file()]
    if missing:
        raise ValueError(f"Dask TLS needs all three files; missing or not a file: {', '.join(missing)}")
