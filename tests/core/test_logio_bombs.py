"""Decompression bombs are refused, naming the chunk and the sizes, without taking the memory.

Small limits keep the bombs small; the memory each read takes is traced (tracemalloc sees the
record, the decompression buffer and every bytes object made), and must stay near one chunk.
"""

from __future__ import annotations

import io
import tracemalloc
from dataclasses import replace
from typing import Any

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from mcap_bombs import (
    COMPRESSIONS,
    FIRST_CHUNK_BYTE,
    declared_bomb,
    lying_bomb,
    many_chunks_bomb,
    mcap_file,
)
from regenlab_core.errors import LogFormatError, LogTooLargeError
from regenlab_core.logio import McapLayout, ReadLimits, read_trial, write_mcap
from regenlab_core.samples import REQUIRED_FIELDS, TrialSamples

MIB = 1 << 20
LIMITS = ReadLimits(max_chunk_bytes=MIB, max_decompressed_bytes=4 * MIB)
BOMB_BYTES = 256 * MIB


def _refusal(data: bytes, limits: ReadLimits = LIMITS) -> tuple[LogFormatError, float]:
    """The error reading `data` raises, and the peak memory traced meanwhile [MiB]."""
    tracemalloc.start()
    try:
        with pytest.raises(LogFormatError) as info:
            read_trial(io.BytesIO(data), name="bomb.mcap", limits=limits)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return info.value, peak / MIB


def _assert_where(error: LogFormatError, **expected: Any) -> None:
    assert error.where["file"] == "bomb.mcap"
    for key, value in expected.items():
        assert error.where[key] == value, key


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_a_chunk_declaring_more_than_the_chunk_limit_is_refused_before_decompressing(compression: str) -> None:
    error, peak_mib = _refusal(declared_bomb(compression, BOMB_BYTES))
    assert isinstance(error, LogTooLargeError) and error.code == "chunk_too_large"
    _assert_where(error, chunk=0, byte=FIRST_CHUNK_BYTE, declared_bytes=BOMB_BYTES, limit_bytes=MIB)
    assert f"chunk 0 at byte {FIRST_CHUNK_BYTE} declares {BOMB_BYTES} bytes" in str(error)
    assert f"at most {MIB} are allowed per chunk" in str(error)
    compressed_mib = len(declared_bomb(compression, BOMB_BYTES)) / MIB
    assert peak_mib < compressed_mib + 0.5  # the record read, nothing decompressed


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_a_chunk_decompressing_to_more_than_it_declares_stops_one_byte_past(compression: str) -> None:
    declared = 64 * 1024
    error, peak_mib = _refusal(lying_bomb(compression, BOMB_BYTES, declared))
    assert type(error) is LogFormatError and error.code == "corrupt_chunk"  # a lie, not a size: 422
    _assert_where(error, chunk=0, byte=FIRST_CHUNK_BYTE, declared_bytes=declared)
    assert f"decompresses to more than the {declared} bytes its header declares" in str(error)
    assert peak_mib < len(lying_bomb(compression, BOMB_BYTES, declared)) / MIB + 0.5


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_a_chunk_decompressing_to_less_than_it_declares_is_corrupt(compression: str) -> None:
    error, _ = _refusal(lying_bomb(compression, 100_000, 200_000))
    assert error.code == "corrupt_chunk" and "holds 100000 bytes, its header says 200000" in str(error)


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_many_small_chunks_are_refused_at_the_file_limit_holding_one_at_a_time(compression: str) -> None:
    data = many_chunks_bomb(compression, MIB, 6)
    chunk_len = (len(data) - len(mcap_file([]))) // 6
    error, peak_mib = _refusal(data)
    assert isinstance(error, LogTooLargeError) and error.code == "decompressed_too_large"
    _assert_where(error, chunk=4, byte=FIRST_CHUNK_BYTE + 4 * chunk_len, declared_bytes=MIB, total_bytes=5 * MIB,
                  limit_bytes=4 * MIB)
    assert f"brings the file to {5 * MIB}; at most {4 * MIB} are allowed per file" in str(error)
    assert peak_mib < 2.5  # one chunk's buffer (and output) at a time, never the file's 4 MiB


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_a_chunk_of_zeros_is_refused_at_its_first_record(compression: str) -> None:
    """Zeros are 9-byte records of opcode 0x00; the reader stops at the first, not after millions."""
    error, _ = _refusal(declared_bomb(compression, 32 * MIB), ReadLimits())
    assert error.code == "bad_record"
    _assert_where(error, chunk=0, byte=FIRST_CHUNK_BYTE)
    assert "opcode 0x00" in str(error) and "offset 0:" in str(error)


def test_a_record_too_long_to_hold_names_its_length_and_the_limit() -> None:
    buffer = io.BytesIO()
    writer = Writer(buffer, compression=CompressionType.NONE, use_chunking=False)
    writer.start()
    writer.add_metadata("notes", {"text": "x" * (3 * MIB)})
    writer.finish()
    error, peak_mib = _refusal(buffer.getvalue())
    assert isinstance(error, LogTooLargeError) and error.code == "record_too_large"
    assert error.where["limit_bytes"] == LIMITS.max_record_bytes and error.where["length_bytes"] > 3 * MIB
    assert f"is {error.where['length_bytes']} bytes long; at most {LIMITS.max_record_bytes} are read whole" \
        in str(error)
    assert peak_mib < 1


def _log_with_attachment(attachment_bytes: int) -> bytes:
    buffer = io.BytesIO()
    writer = Writer(buffer, compression=CompressionType.ZSTD)
    writer.start()
    channel = writer.register_channel("/prosthesis/state", "json", 0, {"schema_version": "1"})
    writer.add_attachment(0, 0, "video.bin", "application/octet-stream", bytes(attachment_bytes))
    for i in range(200):
        sample = {name: 0.01 * i + k for k, name in enumerate(REQUIRED_FIELDS)}
        writer.add_message(channel, i * 2_000_000, orjson.dumps(sample), i * 2_000_000)
    writer.finish()
    return buffer.getvalue()


def test_records_the_contract_does_not_use_are_streamed_past_whatever_their_size() -> None:
    data = _log_with_attachment(8 * MIB)
    tracemalloc.start()
    try:
        samples = read_trial(io.BytesIO(data), limits=LIMITS)
        peak_mib = tracemalloc.get_traced_memory()[1] / MIB
    finally:
        tracemalloc.stop()
    assert len(samples) == 200
    assert peak_mib < 2.5  # pieces of the attachment, never the whole 8 MiB


@pytest.mark.parametrize("compression", ["none", *COMPRESSIONS])
def test_a_log_exactly_at_the_limits_reads_and_one_byte_less_refuses_it(compression: str) -> None:
    trial = TrialSamples(t_s=(1_000_000_000 + 2_000_000 * np.arange(3000)) / 1e9,  # whole ns, as logged
                         signals={name: np.sin(0.01 * k * np.arange(3000)) for k, name in enumerate(REQUIRED_FIELDS)})
    buffer = io.BytesIO()
    write_mcap(buffer, trial, McapLayout(compression=compression, chunk_size_bytes=64 * 1024))
    data = buffer.getvalue()
    sizes = [chunk.uncompressed_size for chunk in make_reader(io.BytesIO(data)).get_summary().chunk_indexes]
    exact = ReadLimits(max_chunk_bytes=max(sizes), max_decompressed_bytes=sum(sizes), max_samples=3000)
    assert len(sizes) > 2 and len(set(sizes)) > 1
    got = read_trial(io.BytesIO(data), limits=exact)  # chunks of every size through one reused buffer
    np.testing.assert_array_equal(got.t_s, trial.t_s)
    for name, values in trial.signals.items():
        np.testing.assert_array_equal(got.signals[name], values)
    for smaller, code in ((replace(exact, max_chunk_bytes=max(sizes) - 1), "chunk_too_large"),
                          (replace(exact, max_decompressed_bytes=sum(sizes) - 1), "decompressed_too_large"),
                          (replace(exact, max_samples=2999), "too_many_samples")):
        with pytest.raises(LogTooLargeError) as info:
            read_trial(io.BytesIO(data), limits=smaller)
        assert info.value.code == code
