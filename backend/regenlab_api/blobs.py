"""Content-addressed blob store: uploads land under their sha256 and are never modified.

Layout: `<blob_dir>/ab/cdef…` (`regenlab_worker.storage.blob_path`: the sha256 in hex, split
after two characters, the layout the workers read).  An upload is
first written to `<blob_dir>/.staging/` while its hash and size are computed; only a
validated upload is published, by `os.replace`, so a blob path either holds a complete
file or does not exist.

A staged file is locked (`flock`) by the process that writes it from the moment it appears
under its `upload-*` name until it is published or discarded, so `sweep_staging` (run when an
API process starts) removes exactly the files whose process died: a killed upload leaves
nothing behind once any API process (re)starts, and uploads in flight in other processes
are never touched.  (flock is per machine: machines sharing one blob store need a staging
directory each, see deploy/.)
"""

from __future__ import annotations

import fcntl
import hashlib
import logging
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from regenlab_worker.files import fsync_dir
from regenlab_worker.storage import blob_path

COPY_CHUNK_BYTES = 1 << 20
STAGED_PREFIX = "upload-"
CREATING_PREFIX = ".creating-"  # a staged file before it is locked and named; swept once old
CREATING_STALE_S = 3600.0
log = logging.getLogger("regenlab.blobs")


class UploadTooLarge(Exception):
    """The upload exceeded the size limit; nothing of it is kept."""

    def __init__(self, limit_bytes: int) -> None:
        super().__init__(f"the upload exceeds the limit of {limit_bytes} bytes")
        self.limit_bytes = limit_bytes


@dataclass
class StagedBlob:
    """An upload being written (or written) to the staging area; `discard()` removes it."""

    path: Path
    max_bytes: int
    size_bytes: int = 0
    _hash: "hashlib._Hash" = field(default_factory=hashlib.sha256)
    _file: BinaryIO | None = None
    _lock_fd: int | None = None  # holds the flock until published or discarded

    def write(self, data: bytes) -> None:
        if self.size_bytes + len(data) > self.max_bytes:
            self.discard()
            raise UploadTooLarge(self.max_bytes)
        assert self._file is not None, "write after close"
        self._file.write(data)
        self._hash.update(data)
        self.size_bytes += len(data)

    def close(self) -> None:
        """Flush to stable storage; afterwards the staged file is complete."""
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None

    @property
    def sha256(self) -> str:
        return self._hash.hexdigest()

    def discard(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        self.path.unlink(missing_ok=True)
        self.release()

    def release(self) -> None:
        """Drop the staging lock (after the file was published or removed)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None


class BlobStore:
    """Blobs under `root`; safe for concurrent writers of the same content."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.staging_dir = self.root / ".staging"

    def path(self, sha256: str) -> Path:
        return blob_path(self.root, sha256)

    def exists(self, sha256: str) -> bool:
        return self.path(sha256).is_file()

    def open(self, sha256: str) -> BinaryIO:
        return open(self.path(sha256), "rb")

    def stage(self, *, max_bytes: int) -> StagedBlob:
        """A new, empty staged upload of at most `max_bytes`, locked by this process."""
        self.staging_dir.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=self.staging_dir, prefix=CREATING_PREFIX)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)  # before it is visible under its upload-* name
            path = self.staging_dir / (STAGED_PREFIX + Path(name).name.removeprefix(CREATING_PREFIX))
            os.rename(name, path)
        except BaseException:
            os.close(fd)
            Path(name).unlink(missing_ok=True)
            raise
        return StagedBlob(path=path, max_bytes=max_bytes, _file=os.fdopen(os.dup(fd), "wb"), _lock_fd=fd)

    def sweep_staging(self) -> list[Path]:
        """Remove staged files no living process holds (their upload was killed), and creation
        leftovers older than CREATING_STALE_S; returns what was removed."""
        if not self.staging_dir.is_dir():
            return []
        removed = []
        for path in sorted(self.staging_dir.iterdir()):
            if path.name.startswith(STAGED_PREFIX) and _unlink_if_unlocked(path):
                removed.append(path)
            elif path.name.startswith(CREATING_PREFIX) and _older_than(path, CREATING_STALE_S):
                path.unlink(missing_ok=True)
                removed.append(path)
        if removed:
            log.info("removed %d staged upload(s) left by processes that died", len(removed))
        return removed

    def stage_file(self, source: Path, *, max_bytes: int) -> StagedBlob:
        """Stage a copy of a local file (same path as an HTTP upload, used by seeding and tools)."""
        staged = self.stage(max_bytes=max_bytes)
        try:
            with open(source, "rb") as stream:
                while chunk := stream.read(COPY_CHUNK_BYTES):
                    staged.write(chunk)
            staged.close()
        except BaseException:
            staged.discard()
            raise
        return staged

    def publish(self, staged: StagedBlob) -> bool:
        """Move a complete staged upload to its content address.  True if it was new.

        An existing blob is never touched: identical content is already there, so the
        staged copy is dropped.
        """
        staged.close()
        target = self.path(staged.sha256)
        if target.is_file():
            staged.discard()
            return False
        target.parent.mkdir(parents=True, exist_ok=True)
        os.chmod(staged.path, 0o444)
        os.replace(staged.path, target)
        staged.release()
        fsync_dir(target.parent)
        return True


def _unlink_if_unlocked(path: Path) -> bool:
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False  # an upload in flight owns it
        path.unlink(missing_ok=True)
        return True
    finally:
        os.close(fd)


def _older_than(path: Path, age_s: float) -> bool:
    try:
        return time.time() - path.stat().st_mtime > age_s
    except FileNotFoundError:
        return False
