"""Decompression bombs as MCAP files, written record by record with the real lz4 and zstandard
libraries (the mcap writer always declares the true size of a chunk, and holds it whole).

A bomb chunk holds zeros, or one message on a channel nobody reads followed by zeros; the
zeros are compressed piece by piece, so a 4 GiB bomb is built without 4 GiB of memory.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from functools import lru_cache

import lz4.frame
import zstandard

MAGIC = b"\x89MCAP0\r\n"
COMPRESSIONS = ("lz4", "zstd")
_PIECE_BYTES = 16 << 20
_IGNORED_CHANNEL = 9
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _text(value: str) -> bytes:
    raw = value.encode()
    return struct.pack("<I", len(raw)) + raw


_HEADER = _record(0x01, _text("") + _text("bombs"))
FIRST_CHUNK_BYTE = len(MAGIC) + len(_HEADER)  # where the first chunk record of `mcap_file` begins


def mcap_file(chunks: Iterable[bytes]) -> bytes:
    """Magic, header, the given chunk records, data end (CRC 0: not checked), footer, magic."""
    data_end = _record(0x0F, struct.pack("<I", 0))
    footer = _record(0x02, struct.pack("<QQI", 0, 0, 0))
    return MAGIC + _HEADER + b"".join(chunks) + data_end + footer + MAGIC


def chunk_record(compression: str, compressed: bytes, declared_bytes: int) -> bytes:
    """A chunk record whose header declares `declared_bytes` uncompressed (CRC 0: not checked)."""
    body = struct.pack("<QQQI", 0, 0, declared_bytes, 0) + _text(compression)
    return _record(0x06, body + struct.pack("<Q", len(compressed)) + compressed)


def ignored_message(n_bytes: int) -> bytes:
    """The head of a message record `n_bytes` long on a channel the log never declares; its
    data (zeros) follows in the chunk."""
    head = _MESSAGE_HEAD.pack(_IGNORED_CHANNEL, 0, 0, 0)
    return struct.pack("<BQ", 0x05, n_bytes - 9) + head


@lru_cache(maxsize=16)
def compressed(compression: str, n_bytes: int, prefix: bytes = b"") -> bytes:
    """`prefix` then zeros up to `n_bytes` in all, compressed as one lz4 or zstd frame."""
    if compression == "lz4":
        compressor = lz4.frame.LZ4FrameCompressor()
        parts = [compressor.begin()]
        add, end = compressor.compress, compressor.flush
    else:
        stream = zstandard.ZstdCompressor(level=1).compressobj()
        parts = []
        add, end = stream.compress, stream.flush
    parts.append(add(prefix))
    zeros = bytes(_PIECE_BYTES)
    left = n_bytes - len(prefix)
    while left > 0:
        parts.append(add(zeros[: min(left, _PIECE_BYTES)]))
        left -= _PIECE_BYTES
    parts.append(end())
    return b"".join(parts)


def declared_bomb(compression: str, n_bytes: int) -> bytes:
    """One chunk that truthfully declares `n_bytes` of zeros."""
    return mcap_file([chunk_record(compression, compressed(compression, n_bytes), n_bytes)])


def lying_bomb(compression: str, n_bytes: int, declared_bytes: int) -> bytes:
    """One chunk of `n_bytes` zeros whose header declares only `declared_bytes`."""
    return mcap_file([chunk_record(compression, compressed(compression, n_bytes), declared_bytes)])


def many_chunks_bomb(compression: str, chunk_bytes: int, n_chunks: int) -> bytes:
    """`n_chunks` valid chunks of `chunk_bytes` each: one ignored message of zeros apiece."""
    chunk = chunk_record(compression, compressed(compression, chunk_bytes, ignored_message(chunk_bytes)),
                         chunk_bytes)
    return mcap_file([chunk] * n_chunks)
