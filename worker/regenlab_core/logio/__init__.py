"""Reading and writing trial logs (MCAP or CSV) under RegenLab's log contract.

`read_trial` streams an MCAP file (any valid layout) or a CSV file into `TrialSamples`;
whatever is wrong with the input comes out as `LogFormatError` with one of these codes:

empty_file, not_mcap, truncated, crc_mismatch, corrupt_chunk (chunk does not decompress),
bad_record (MCAP structure broken), no_state_channel, no_samples, missing_field, wrong_type,
non_finite, time_backwards, duplicate_timestamp, sample_rate_too_low, unknown_schema_version,
unsupported_encoding, bad_json, block_length_mismatch, bad_csv, bad_device_profile.

A log beyond one of the `ReadLimits` is refused with `LogTooLargeError` (a `LogFormatError`):
chunk_too_large (a chunk declares more uncompressed bytes than a chunk may hold),
decompressed_too_large (the chunks of the file declare more in total than a file may),
record_too_large (a record to be held whole is longer than that), too_many_samples.
A chunk that decompresses to more or fewer bytes than it declares is a corrupt_chunk.
"""

from __future__ import annotations

import io
import os
import struct
from typing import BinaryIO

from regenlab_schema import DeviceProfile

from ..errors import LogFormatError
from ..samples import TrialSamples
from .csv_io import parse_header, read_csv, write_csv
from .limits import DEFAULT_LIMITS, ReadLimits
from .mcap_reader import MCAP_MAGIC, read_mcap
from .mcap_writer import McapLayout, write_mcap

__all__ = ["McapLayout", "ReadLimits", "read_trial", "write_csv", "write_mcap"]

_CSV_PROBE_BYTES = 1 << 16


def read_trial(
    source: str | os.PathLike[str] | BinaryIO,
    *,
    device: DeviceProfile | None = None,
    name: str | None = None,
    limits: ReadLimits = DEFAULT_LIMITS,
) -> TrialSamples:
    """Read one trial log; MCAP is recognised by its magic bytes, anything else must be CSV.

    `device` overrides the log's `regenlab.device` profile (absent: Table 5.2 defaults);
    `name` is the `file` named in errors (default: the path); `limits` bound what reading
    may take (see `limits`).  The result has strictly increasing `t_s`, float64 numeric
    columns and object arrays for text columns.
    """
    file = name if name is not None else (os.fspath(source) if isinstance(source, (str, os.PathLike)) else "<stream>")
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, "rb") as raw:
                return _read(raw, file, device, limits)
        except OSError as error:
            raise LogFormatError("unreadable", f"cannot open the log: {error.strerror}", file=file) from None
    return _read(source, file, device, limits)


def _read(raw: BinaryIO, file: str, device: DeviceProfile | None, limits: ReadLimits) -> TrialSamples:
    try:
        head = raw.read(8)
        if not head:
            raise LogFormatError("empty_file", "the file is empty", file=file)
        if head == MCAP_MAGIC:
            parts = read_mcap(raw, head, file, device, limits)
            return parts.store.finish(parts.device, file, parts.warnings)
        if MCAP_MAGIC.startswith(head) and len(head) < 8:
            raise LogFormatError("truncated", f"truncated at byte {len(head)} inside the MCAP magic", file=file,
                                 byte=len(head))
        return _read_csv(raw, head, file, device, limits.max_samples)
    except LogFormatError as error:
        if "file" in error.where:
            raise
        raise type(error)(error.code, error.detail, file=file, **error.where) from None
    except (struct.error, ValueError, EOFError, OverflowError, MemoryError, RecursionError, IndexError,
            KeyError) as error:
        raise LogFormatError("bad_record", f"unreadable log: {type(error).__name__}: {error}", file=file) from None


def _read_csv(raw: BinaryIO, head: bytes, file: str, device: DeviceProfile | None, max_samples: int) -> TrialSamples:
    probe = head + raw.readline(_CSV_PROBE_BYTES)
    try:
        first_line = probe.decode("utf-8")
    except UnicodeDecodeError:
        first_line = ""
    if parse_header(first_line.rstrip("\r\n")) is None:
        raise LogFormatError(
            "not_mcap", "neither an MCAP file (no magic bytes) nor a CSV log with a t_s column header", file=file
        )
    text = io.TextIOWrapper(_Prefixed(probe, raw), encoding="utf-8", newline="")
    try:
        store, warnings = read_csv(text, file, max_samples)
    finally:
        text.detach()
    return store.finish(device or DeviceProfile(), file, warnings)


class _Prefixed(io.RawIOBase):
    """A read-only stream that first yields bytes already taken from another stream."""

    def __init__(self, prefix: bytes, rest: BinaryIO) -> None:
        self._prefix, self._rest = prefix, rest

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: "memoryview | bytearray") -> int:  # type: ignore[override]
        view = memoryview(buffer).cast("B")
        if self._prefix:
            n = min(len(view), len(self._prefix))
            view[:n] = self._prefix[:n]
            self._prefix = self._prefix[n:]
            return n
        data = self._rest.read(len(view))
        view[: len(data)] = data
        return len(data)
