"""Where numba keeps RegenLab's compiled kernels.

numba's on-disk cache is keyed by the source file of each cached function only.  RegenLab's
kernels inline kernels from other modules (the swing simulator calls the PWM feedforward,
which calls the averaged switching model), so editing `pwm/averaged.py` would leave stale
machine code behind for `simulate.py`.  The cache therefore lives in a folder named after a
fingerprint of every source file of the package (path, size, modification time): any edit
gives a fresh folder.  An explicit NUMBA_CACHE_DIR is respected as it is.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def sources_fingerprint(package: Path = _PACKAGE) -> str:
    """16 hex digits that change whenever any .py file under `package` changes."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        stat = path.stat()
        digest.update(f"{path.relative_to(package)}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()[:16]


def configure_cache_dir() -> None:
    """Point numba's cache at `<user cache>/regenlab/numba/<fingerprint>` unless already set."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = str(base / "regenlab" / "numba" / sources_fingerprint())
    os.environ["NUMBA_CACHE_DIR"] = folder
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba was imported first: its configuration is already read
        config.CACHE_DIR = folder
