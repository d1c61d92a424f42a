"""How much reading one log may take: bytes held at once, bytes decompressed, samples kept.

A compressed chunk can declare, and decompress to, thousands of times its own size, so the
reader never trusts a size it has not bounded: a chunk is decompressed only when its declared
size is within `max_chunk_bytes` and the file's running total within `max_decompressed_bytes`,
into a buffer of exactly that size.  A log beyond a limit is refused with `LogTooLargeError`
naming the limit, before the memory is taken.

The defaults are far above any real trial log: the 10-minute 500 Hz per-sample log of the
benchmarks has 1 MiB chunks, 190 MB of records and 300,000 samples.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError

MIB = 1 << 20
DEFAULT_MAX_CHUNK_BYTES = 32 * MIB  # 32x the 1 MiB chunks of the mcap library's writer (and ours)
DEFAULT_MAX_DECOMPRESSED_BYTES = 4 << 30  # a 1 h, 1 kHz per-sample log with every field is ~2.5 GB
DEFAULT_MAX_SAMPLES = 3_600_000  # 1 h at 1 kHz, 2 h at 500 Hz: ~1 GiB of columns at their peak
_RECORD_SLACK_BYTES = 64 * 1024
_HELD_CHUNK_LIMITS = 6  # a chunk record, its records and their decoding: measured under 4
_PEAK_BYTES_PER_SAMPLE = 320  # the columns of every field while they are joined: measured ~295


@dataclass(frozen=True)
class ReadLimits:
    """The limits of one `read_trial`.

    `max_chunk_bytes`: a chunk's declared uncompressed size, and (with room for a chunk that
    did not compress) the length of any record read whole; records the reader does not
    interpret (attachments, indexes) are streamed past, not held.
    `max_decompressed_bytes`: the declared uncompressed sizes of all chunks of a file, summed.
    `max_samples`: samples kept in the columns.
    """

    max_chunk_bytes: int = DEFAULT_MAX_CHUNK_BYTES
    max_decompressed_bytes: int = DEFAULT_MAX_DECOMPRESSED_BYTES
    max_samples: int = DEFAULT_MAX_SAMPLES

    def __post_init__(self) -> None:
        for name in ("max_chunk_bytes", "max_decompressed_bytes", "max_samples"):
            if getattr(self, name) < 1:
                raise ParameterError(name, "must be at least 1")

    @property
    def max_record_bytes(self) -> int:
        """The longest record read whole: a chunk of `max_chunk_bytes` stored without gain
        (zstd and lz4 add at most 1/255 to incompressible data), with its header fields."""
        return self.max_chunk_bytes + self.max_chunk_bytes // 128 + _RECORD_SLACK_BYTES

    def peak_bytes(self, samples: int) -> int:
        """How much reading a log of `samples` samples may grow a process by, at most (the
        README's bound, measured in the service tests and benchmarks): what is held at once,
        within six chunk limits, plus the columns at their peak."""
        return _HELD_CHUNK_LIMITS * self.max_chunk_bytes + _PEAK_BYTES_PER_SAMPLE * samples


DEFAULT_LIMITS = ReadLimits()
