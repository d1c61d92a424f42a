"""Decoded columns of uploaded logs, kept on disk so that a log is parsed once: at upload.

The upload's validation parse stores them; the analysis job and the time-series route read
them instead of parsing the blob again.  One entry per blob (blobs never change, so an entry
never goes stale):

    <data_dir>/cache/columns/<sha256>/
        t_s.npy, <field>.npy   float64 columns (the time-series route memory-maps them)
        text/<field>.npy       int32 codes into the text column's labels (e.g. `controller`)
        device.json            the log's own `regenlab.device` profile; absent when the log was
                               read with a device override (its own record is then never read)
        columns.json           the manifest, written last: format, sample count, column names,
                               text labels, the reader's warnings

An entry is built in a `.building-*` directory beside it, every file fsynced, and renamed into
place in one step: a reader finds a complete entry or none, even after a crash.  The job uses
only entries with a manifest of this format whose files all load with the right shapes, and
parses the blob otherwise.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from regenlab_core import TrialSamples
from regenlab_schema import DeviceProfile

from .files import fsync_dir

log = logging.getLogger("regenlab.columns")
FORMAT = 1
MANIFEST = "columns.json"
DEVICE = "device.json"
TEXT_DIR = "text"
BUILDING_STALE_S = 3600.0


class ColumnCache:
    """The entries under `root` (`<data_dir>/cache/columns`)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    @classmethod
    def in_data_dir(cls, data_dir: str | os.PathLike[str]) -> "ColumnCache":
        """The cache of a deployment's data directory."""
        return cls(Path(data_dir) / "cache" / "columns")

    def sweep_unfinished(self, older_than_s: float = BUILDING_STALE_S) -> list[Path]:
        """Remove `.building-*` leftovers of processes that died while writing an entry (any build
        finishes in seconds, so one older than `older_than_s` has no writer)."""
        if not self.root.is_dir():
            return []
        now = time.time()
        stale = [path for path in self.root.glob(".building-*") if now - path.stat().st_mtime > older_than_s]
        for path in stale:
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
        return stale

    def directory(self, sha256: str) -> Path:
        """Where the entry of a blob lives (whether or not it exists)."""
        return self.root / sha256

    # -- writing -------------------------------------------------------------------------

    def store(self, sha256: str, samples: TrialSamples, *, device_is_the_logs: bool) -> bool:
        """Keep the columns of a blob that has just been read in full; True if an entry now exists.

        `device_is_the_logs` says that `samples.device` came from the log itself (no override).
        Idempotent: an existing entry is kept (it only gains the log's device profile if it
        lacked it).  A failure to write (disk full, a text value that is not a string) is
        logged, never raised: readers then parse the blob."""
        directory = self.directory(sha256)
        try:
            if directory.is_dir():
                if device_is_the_logs and not (directory / DEVICE).exists():
                    _write_atomically(directory / DEVICE, samples.device.model_dump_json().encode())
                return True
            self._build(directory, samples, device_is_the_logs)
            return True
        except (OSError, ValueError) as error:
            log.warning("column cache for %s not written: %s", sha256, error)
            return False

    def _build(self, directory: Path, samples: TrialSamples, device_is_the_logs: bool) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        building = Path(tempfile.mkdtemp(dir=self.root, prefix=".building-"))
        try:
            manifest = _write_columns(building, samples)
            if device_is_the_logs:
                _write_file(building / DEVICE, samples.device.model_dump_json().encode())
            _write_file(building / MANIFEST, json.dumps(manifest).encode())
            fsync_dir(building / TEXT_DIR)
            fsync_dir(building)
            try:
                os.rename(building, directory)
            except OSError:
                if not directory.is_dir():
                    raise
                return  # an identical upload published its entry first
            fsync_dir(self.root)
        finally:
            shutil.rmtree(building, ignore_errors=True)

    # -- reading -------------------------------------------------------------------------

    def samples(self, sha256: str, *, device: DeviceProfile | None, source: str) -> TrialSamples | None:
        """What `read_trial(blob, device=device, name=source)` returns, from the entry; None if there
        is no complete entry of this format (or it lacks the log's device profile while no
        override is given)."""
        directory = self.directory(sha256)
        manifest = _manifest(directory)
        if manifest is None:
            return None
        if device is None:
            device = self.log_device(sha256)
            if device is None:
                return None
        try:
            n = int(manifest["n_samples"])
            t_s = _load(directory / "t_s.npy", n, np.float64)
            signals: dict[str, np.ndarray] = {
                name: _load(directory / f"{name}.npy", n, np.float64) for name in manifest["numeric"]}
            for name, labels in manifest["text"].items():
                signals[name] = _decode_text(_load(directory / TEXT_DIR / f"{name}.npy", n, np.int32), labels)
        except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
            log.warning("column cache for %s unusable (%s); parsing the log", sha256, error)
            return None
        order = manifest["order"]
        signals = {name: signals[name] for name in order}
        return TrialSamples(t_s=t_s, signals=signals, device=device, source=source, warnings=list(manifest["warnings"]))

    def numeric(self, sha256: str) -> dict[str, np.ndarray] | None:
        """The float64 columns (t_s included), memory-mapped; None without an entry.  An entry
        from before the manifest existed is read as it was written (its *.npy files)."""
        directory = self.directory(sha256)
        if not directory.is_dir():
            return None
        manifest = _manifest(directory)
        names = ["t_s", *manifest["numeric"]] if manifest is not None else \
            [path.stem for path in directory.glob("*.npy")]
        return {name: np.load(directory / f"{name}.npy", mmap_mode="r") for name in sorted(names)}

    def log_device(self, sha256: str) -> DeviceProfile | None:
        """The log's own device profile, if the entry knows it."""
        path = self.directory(sha256) / DEVICE
        try:
            return DeviceProfile.read_stored_json(path.read_bytes())
        except (OSError, ValueError):
            return None


def _write_columns(building: Path, samples: TrialSamples) -> dict[str, Any]:
    numeric, text, order = [], {}, list(samples.signals)
    _save(building / "t_s.npy", np.asarray(samples.t_s, dtype=np.float64))
    (building / TEXT_DIR).mkdir()
    for name, values in samples.signals.items():
        if values.dtype.kind == "f":
            _save(building / f"{name}.npy", np.asarray(values, dtype=np.float64))
            numeric.append(name)
        else:
            labels, codes = _encode_text(values)
            _save(building / TEXT_DIR / f"{name}.npy", codes)
            text[name] = labels
    return {"format": FORMAT, "n_samples": len(samples), "numeric": numeric, "text": text, "order": order,
            "warnings": list(samples.warnings)}


def _encode_text(values: np.ndarray) -> tuple[list[str], np.ndarray]:
    """(labels, int32 codes) of a text column.  Works run by run: logs hold long runs of one label."""
    n = values.shape[0]
    if n == 0:
        return [], np.empty(0, dtype=np.int32)
    ids = np.fromiter(map(id, values), dtype=np.int64, count=n)
    starts = np.concatenate(([0], np.flatnonzero(ids[1:] != ids[:-1]) + 1))
    index: dict[str, int] = {}
    run_codes = []
    for start in starts.tolist():
        label = values[start]
        if not isinstance(label, str):
            raise ValueError(f"text column value {label!r} is not a string")
        run_codes.append(index.setdefault(label, len(index)))
    lengths = np.diff(np.append(starts, n))
    return list(index), np.repeat(np.asarray(run_codes, dtype=np.int32), lengths)


def _decode_text(codes: np.ndarray, labels: list[str]) -> np.ndarray:
    if codes.size and (int(codes.min()) < 0 or int(codes.max()) >= len(labels)):
        raise ValueError("text codes out of range")
    table = np.empty(len(labels), dtype=object)
    table[:] = labels
    return table[codes]


def _manifest(directory: Path) -> dict[str, Any] | None:
    try:
        manifest = json.loads((directory / MANIFEST).read_bytes())
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) and manifest.get("format") == FORMAT else None


def _load(path: Path, n: int, dtype: type) -> np.ndarray:
    values = np.load(path, allow_pickle=False)
    if values.shape != (n,) or values.dtype != dtype:
        raise ValueError(f"{path.name}: {values.dtype}{values.shape}, expected {np.dtype(dtype)}({n},)")
    return values


def _save(path: Path, values: np.ndarray) -> None:
    with open(path, "wb") as stream:
        np.save(stream, values, allow_pickle=False)
        stream.flush()
        os.fsync(stream.fileno())


def _write_file(path: Path, data: bytes) -> None:
    with open(path, "wb") as stream:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())


def _write_atomically(path: Path, data: bytes) -> None:
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=".building-")
    os.close(fd)
    try:
        _write_file(Path(name), data)
        os.replace(name, path)
        fsync_dir(path.parent)
    finally:
        Path(name).unlink(missing_ok=True)
