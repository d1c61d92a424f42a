"""Where a trial's log and its decoded columns live, for the service and the workers alike.

A deployment's data directory holds the content-addressed blob store (`blobs/ab/cdef…`, the
sha256 split after two characters; a blob is never modified) and the decoded-column cache
(`cache/columns/<sha256>/`, see `column_cache`).  Every machine that runs jobs mounts it.
`TrialStore` is the one way to reach a trial's samples: from the column cache when the upload
(or an earlier read) left them there, else by reading the blob within the deployment's limits,
and then caching them.  Which device profile applies to a trial is decided by the service (it
knows the trial's device) and arrives in the `TrialRef`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from regenlab_core import TrialSamples
from regenlab_core.logio import ReadLimits, read_trial
from regenlab_schema import DeviceProfile
from regenlab_schema.jobs import ReadLimitsParams, TrialRef

from .column_cache import ColumnCache

_SHA256_HEX = re.compile(r"^[0-9a-f]{64}$")


class ColumnsUnavailable(Exception):
    """The decoded columns of a log could not be written (a full or read-only disk)."""


def blob_path(blob_dir: Path, sha256: str) -> Path:
    """The path of a blob in the content-addressed store under `blob_dir`."""
    if not _SHA256_HEX.match(sha256):
        raise ValueError(f"not a sha256 hex digest: {sha256!r}")
    return Path(blob_dir) / sha256[:2] / sha256[2:]


def read_limits(params: ReadLimitsParams) -> ReadLimits:
    return ReadLimits(max_chunk_bytes=params.max_chunk_bytes, max_decompressed_bytes=params.max_decompressed_bytes,
                      max_samples=params.max_samples)


def limits_params(limits: ReadLimits) -> ReadLimitsParams:
    return ReadLimitsParams(max_chunk_bytes=limits.max_chunk_bytes,
                            max_decompressed_bytes=limits.max_decompressed_bytes, max_samples=limits.max_samples)


Reader = Callable[..., TrialSamples]  #: `read_trial`'s signature: (path, *, device, name, limits)


class TrialStore:
    """The blobs and decoded columns under one data directory.  `read` parses a blob (the API
    passes one that lets a process parse one log at a time)."""

    def __init__(self, data_dir: str | os.PathLike[str], *, read: Reader = read_trial) -> None:
        self.data_dir = Path(data_dir)
        self.blob_dir = self.data_dir / "blobs"
        self.columns = ColumnCache.in_data_dir(self.data_dir)
        self._read_log = read

    def blob_path(self, sha256: str) -> Path:
        return blob_path(self.blob_dir, sha256)

    def samples(self, trial: TrialRef, limits: ReadLimits) -> TrialSamples:
        """What `read_trial` makes of the trial's blob with the trial's device profile: the
        columns the upload cached, else a read of the blob (whose columns are then cached)."""
        cached = self.columns.samples(trial.blob_sha256, device=trial.device, source=trial.filename)
        if cached is not None:
            return cached
        return self._read(trial.blob_sha256, trial.filename, trial.device, limits)

    def numeric_columns(self, trial: TrialRef, limits: ReadLimits) -> dict[str, np.ndarray]:
        """The log's numeric columns (t_s included), memory-mapped from the cache; a blob without
        an entry is read once and its entry written.  ColumnsUnavailable if it cannot be."""
        found = self.columns.numeric(trial.blob_sha256)
        if found is None:
            self._read(trial.blob_sha256, trial.filename, None, limits)
            found = self.columns.numeric(trial.blob_sha256)
        if found is None:
            raise ColumnsUnavailable(f"the decoded columns of {trial.filename} cannot be stored")
        return found

    def device(self, trial: TrialRef, limits: ReadLimits) -> DeviceProfile:
        """The profile that applies: the trial's, else the log's own record (read once if the
        upload named a device, so the log's record was never read)."""
        if trial.device is not None:
            return trial.device
        own = self.columns.log_device(trial.blob_sha256)
        if own is None:
            own = self._read(trial.blob_sha256, trial.filename, None, limits).device
        return own

    def keep_columns(self, sha256: str, samples: TrialSamples, *, device_is_the_logs: bool) -> bool:
        """Cache the columns of a log that has just been read in full (see `ColumnCache.store`)."""
        return self.columns.store(sha256, samples, device_is_the_logs=device_is_the_logs)

    def _read(self, sha256: str, filename: str, device: DeviceProfile | None, limits: ReadLimits) -> TrialSamples:
        samples = self._read_log(self.blob_path(sha256), device=device, name=filename, limits=limits)
        self.keep_columns(sha256, samples, device_is_the_logs=device is None)
        return samples
