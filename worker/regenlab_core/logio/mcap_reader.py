"""Streaming MCAP reader for the RegenLab log contract.

Records are read one at a time from the stream (a chunk at most is held in memory), CRCs of
chunks, the data section and the summary are validated, and state messages are decoded a
chunk at a time into column buffers.  Structure follows the MCAP specification
(https://mcap.dev/spec); parsing is done here rather than through `mcap.reader` because the
per-record overhead of the library's readers dominates at 500-1000 samples per second of log.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import BinaryIO

import lz4.frame
import orjson
import pydantic
import zstandard

from regenlab_schema import DeviceProfile
from regenlab_schema.log_models import DEVICE_METADATA_NAME, LOG_SCHEMA_VERSION, STATE_BLOCK_TOPIC, STATE_TOPIC

from ..errors import LogFormatError
from .columns import ColumnStore
from .decode import Place, decode_block, decode_samples

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MAX_RECORD_BYTES = 1 << 31
_BATCH_MESSAGES = 8192
_MAX_ZSTD_RATIO = 64


class _Body:
    """Bounds-checked reads from one record's bytes."""

    __slots__ = ("data", "pos", "what", "byte")

    def __init__(self, data: bytes, what: str, byte: int) -> None:
        self.data, self.pos, self.what, self.byte = data, 0, what, byte

    def take(self, n: int) -> bytes:
        start = self.skip(n)
        return self.data[start : self.pos]

    def view(self, n: int) -> memoryview:
        """The next `n` bytes without copying them."""
        start = self.skip(n)
        return memoryview(self.data)[start : self.pos]

    def skip(self, n: int) -> int:
        start, end = self.pos, self.pos + n
        if n < 0 or end > len(self.data):
            raise LogFormatError(
                "bad_record", f"{self.what} record at byte {self.byte} is shorter than its fields", byte=self.byte
            )
        self.pos = end
        return start

    def u16(self) -> int:
        return int(_U16.unpack(self.take(2))[0])

    def u32(self) -> int:
        return int(_U32.unpack(self.take(4))[0])

    def u64(self) -> int:
        return int(_U64.unpack(self.take(8))[0])

    def text(self) -> str:
        raw = self.take(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise LogFormatError(
                "bad_record", f"{self.what} record at byte {self.byte} holds a string that is not UTF-8", byte=self.byte
            ) from None

    def string_map(self) -> dict[str, str]:
        inner = _Body(self.take(self.u32()), self.what, self.byte)
        out: dict[str, str] = {}
        while inner.pos < len(inner.data):
            key = inner.text()
            out[key] = inner.text()
        return out


@dataclass(frozen=True)
class _Channel:
    topic: str
    encoding: str


@dataclass
class _McapState:
    """What the reader has learnt so far while walking the file."""

    file: str
    store: ColumnStore
    channels: dict[int, _Channel] = field(default_factory=dict)
    state_ids: dict[int, str] = field(default_factory=dict)
    device_json: str | None = None
    chunk_count: int = 0
    sample_messages: int = 0
    block_messages: int = 0
    pending_data: list[bytes] = field(default_factory=list)
    pending_times: list[int] = field(default_factory=list)
    pending_place: Place | None = None
    summary_channels: dict[int, _Channel] = field(default_factory=dict)
    zstd: zstandard.ZstdDecompressor | None = None  # one decompression context for every chunk


class _Stream:
    """Sequential reads with a running offset, CRC and truncation checks."""

    def __init__(self, raw: BinaryIO, file: str, consumed: bytes) -> None:
        self.raw, self.file = raw, file
        self.offset = len(consumed)
        self.crc = zlib.crc32(consumed)
        self.remaining = _remaining(raw)

    def read(self, n: int, what: str) -> bytes:
        if n == 0:
            return b""
        if n > _MAX_RECORD_BYTES or (self.remaining is not None and n > self.remaining - self.offset):
            end = self.offset if self.remaining is None else self.remaining
            raise LogFormatError(
                "truncated", f"truncated at byte {end}: {what} at byte {self.offset} needs {n} bytes",
                file=self.file, byte=end,
            )
        data = self.raw.read(n)
        if len(data) < n:
            end = self.offset + len(data)
            raise LogFormatError(
                "truncated", f"truncated at byte {end} while reading {what} at byte {self.offset}",
                file=self.file, byte=end,
            )
        self.offset += n
        self.crc = zlib.crc32(data, self.crc)
        return data


def _remaining(raw: BinaryIO) -> int | None:
    """Size of the stream relative to where reading began, if it can be known without reading."""
    try:
        if not raw.seekable():
            return None
        here = raw.tell()
        end = raw.seek(0, 2)
        raw.seek(here)
        return end - here + 8
    except (OSError, ValueError, AttributeError):
        return None


def read_mcap(raw: BinaryIO, magic: bytes, file: str, device: DeviceProfile | None, max_samples: int) -> "TrialParts":
    """Walk an MCAP stream whose 8 magic bytes are already consumed."""
    stream = _Stream(raw, file, magic)
    state = _McapState(file=file, store=ColumnStore(file=file, max_samples=max_samples))
    _read_data_section(stream, state)
    _read_summary_and_footer(stream, state)
    return _finish_parts(state, device)


@dataclass(frozen=True)
class TrialParts:
    store: ColumnStore
    device: DeviceProfile
    warnings: list[str]


def _read_data_section(stream: _Stream, state: _McapState) -> None:
    first = True
    while True:
        crc_before = stream.crc
        start = stream.offset
        opcode, length = _RECORD_HEAD.unpack(stream.read(9, "record header"))
        if first and opcode != _OP_HEADER:
            raise LogFormatError("bad_record", f"first record at byte {start} is not an MCAP header", file=state.file,
                                 byte=start)
        first = False
        body = stream.read(length, f"record (opcode 0x{opcode:02x})")
        if opcode == _OP_DATA_END:
            _flush_samples(state)
            _check_data_crc(_Body(body, "data end", start).u32(), crc_before, state.file, start)
            return
        if opcode == _OP_FOOTER:
            raise LogFormatError("bad_record", f"footer at byte {start} before the data end record", file=state.file,
                                 byte=start)
        _top_level_record(opcode, body, start, state)


def _check_data_crc(expected: int, actual: int, file: str, byte: int) -> None:
    if expected != 0 and expected != actual:
        raise LogFormatError(
            "crc_mismatch",
            f"CRC mismatch in data section (stored 0x{expected:08x}, computed 0x{actual:08x})",
            file=file, byte=byte,
        )


def _top_level_record(opcode: int, body: bytes, start: int, state: _McapState) -> None:
    if opcode == _OP_CHUNK:
        _read_chunk(body, start, state)
    elif opcode == _OP_MESSAGE:
        _inner_records(_RECORD_HEAD.pack(opcode, len(body)) + body, state, None, start)
    elif opcode == _OP_CHANNEL:
        _add_channel(_Body(body, "channel", start), state)
    elif opcode == _OP_METADATA:
        _read_metadata(_Body(body, "metadata", start), state)


def _read_chunk(body: bytes, start: int, state: _McapState) -> None:
    index = state.chunk_count
    state.chunk_count += 1
    _flush_samples(state)
    reader = _Body(body, "chunk", start)
    _, _, uncompressed_size, uncompressed_crc = _CHUNK_HEAD.unpack(reader.take(_CHUNK_HEAD.size))
    compression = reader.text()
    compressed = reader.view(reader.u64())
    if compression == "zstd" and state.zstd is None:
        state.zstd = zstandard.ZstdDecompressor()
    data = _decompress(compressed, compression, uncompressed_size, index, start, state.file, state.zstd)
    if len(data) != uncompressed_size:
        raise LogFormatError(
            "corrupt_chunk",
            f"chunk {index} at byte {start} holds {len(data)} bytes, its header says {uncompressed_size}",
            file=state.file, chunk=index, byte=start,
        )
    if uncompressed_crc != 0 and zlib.crc32(data) != uncompressed_crc:
        raise LogFormatError("crc_mismatch", f"CRC mismatch in chunk {index} (at byte {start})", file=state.file,
                             chunk=index, byte=start)
    _inner_records(data, state, index, start)
    _flush_samples(state)


def _decompress(data: memoryview, compression: str, expected_size: int, index: int, start: int, file: str,
                zstd: zstandard.ZstdDecompressor | None = None) -> bytes:
    try:
        if compression == "":
            return bytes(data)
        if compression == "zstd":
            return _zstd_decompress(data, expected_size, zstd or zstandard.ZstdDecompressor())
        if compression == "lz4":
            return bytes(lz4.frame.decompress(data))
    except (zstandard.ZstdError, RuntimeError, ValueError, MemoryError, OverflowError) as error:
        raise LogFormatError(
            "corrupt_chunk", f"chunk {index} at byte {start} does not decompress ({compression}: {error})",
            file=file, chunk=index, byte=start,
        ) from None
    raise LogFormatError(
        "corrupt_chunk", f"chunk {index} at byte {start} uses unknown compression {compression!r}",
        file=file, chunk=index, byte=start,
    )


def _zstd_decompress(data: memoryview, expected_size: int, zstd: zstandard.ZstdDecompressor) -> bytes:
    # A one-shot decompression preallocates its output; only trust the stated size when it is
    # plausible for the compressed size, otherwise let the output grow as it is produced.
    if expected_size <= _MAX_ZSTD_RATIO * len(data) + (1 << 20):
        return bytes(zstd.decompress(data, max_output_size=expected_size))
    return bytes(zstd.decompressobj().decompress(data))


def _inner_records(data: bytes, state: _McapState, chunk: int | None, chunk_byte: int) -> None:
    """Records inside a chunk (or one top-level message); `chunk` is None outside chunks.

    The loop is the hot path of per-sample logs, so sample messages are queued inline.
    """
    pos, end = 0, len(data)
    head_size = _MESSAGE_HEAD.size
    unpack_message, unpack_u64 = _MESSAGE_HEAD.unpack_from, _U64.unpack_from
    state_ids = state.state_ids
    if not state.pending_data:
        state.pending_place = Place(state.file, STATE_TOPIC, state.sample_messages, chunk, chunk_byte)
    datas, times = state.pending_data, state.pending_times
    view = memoryview(data)  # block messages are parsed straight from the chunk, without a copy
    while pos < end:
        if data[pos] == _OP_MESSAGE and pos + head_size <= end:
            _, length, channel_id, _, log_time, _ = unpack_message(data, pos)
            record_end = pos + 9 + length
            if record_end > end or length < head_size - 9:
                _bad_inner(state, chunk, chunk_byte, pos)
            topic = state_ids.get(channel_id)
            if topic == STATE_TOPIC:
                datas.append(data[pos + head_size : record_end])
                times.append(log_time)
            elif topic == STATE_BLOCK_TOPIC:
                _read_block(state, view[pos + head_size : record_end], log_time, chunk, chunk_byte)
        else:
            if pos + 9 > end:
                _bad_inner(state, chunk, chunk_byte, pos)
            record_end = pos + 9 + unpack_u64(data, pos + 1)[0]
            if record_end > end or data[pos] == _OP_MESSAGE:
                _bad_inner(state, chunk, chunk_byte, pos)
            if data[pos] == _OP_CHANNEL:
                _add_channel(_Body(data[pos + 9 : record_end], "channel", chunk_byte), state)
        pos = record_end
    state.sample_messages = state.pending_place.first_message + len(datas) if state.pending_place else 0
    if chunk is None and len(datas) >= _BATCH_MESSAGES:
        _flush_samples(state)


def _bad_inner(state: _McapState, chunk: int | None, chunk_byte: int, pos: int) -> None:
    where = f"chunk {chunk} (at byte {chunk_byte}), offset {pos}" if chunk is not None else f"byte {chunk_byte}"
    raise LogFormatError("bad_record", f"record overruns its container in {where}", file=state.file, chunk=chunk,
                         byte=chunk_byte)


def _flush_samples(state: _McapState) -> None:
    if not state.pending_data or state.pending_place is None:
        return
    batch = decode_samples(state.pending_data, state.pending_times, state.pending_place)
    state.pending_data, state.pending_times, state.pending_place = [], [], None
    state.store.add(batch)


def _read_block(state: _McapState, data: memoryview, log_time: int, chunk: int | None, chunk_byte: int) -> None:
    place = Place(state.file, STATE_BLOCK_TOPIC, state.block_messages, chunk, chunk_byte)
    state.block_messages += 1
    state.store.add(decode_block(data, log_time, place))


def _add_channel(body: _Body, state: _McapState) -> None:
    channel_id = body.u16()
    body.u16()  # schema id: the topic and encoding are what the contract fixes
    topic, encoding = body.text(), body.text()
    metadata = body.string_map()
    state.channels[channel_id] = _Channel(topic, encoding)
    if topic not in (STATE_TOPIC, STATE_BLOCK_TOPIC):
        return
    version = metadata.get("schema_version", LOG_SCHEMA_VERSION)
    if version != LOG_SCHEMA_VERSION:
        raise LogFormatError(
            "unknown_schema_version",
            f"channel {topic} has schema_version {version!r}; this RegenLab reads version {LOG_SCHEMA_VERSION}",
            file=state.file, channel=topic,
        )
    if encoding != "json":
        raise LogFormatError(
            "unsupported_encoding", f"channel {topic} uses message encoding {encoding!r}; the contract is json",
            file=state.file, channel=topic,
        )
    state.state_ids[channel_id] = STATE_TOPIC if topic == STATE_TOPIC else STATE_BLOCK_TOPIC


def _summary_channel(body: _Body, state: _McapState) -> None:
    """Channels repeated in the summary; a channel that never had a message appears only here."""
    channel_id = body.u16()
    body.u16()
    topic, encoding = body.text(), body.text()
    state.summary_channels.setdefault(channel_id, _Channel(topic, encoding))


def _read_metadata(body: _Body, state: _McapState) -> None:
    name = body.text()
    values = body.string_map()
    if name == DEVICE_METADATA_NAME:
        if "profile" not in values:
            raise LogFormatError("bad_device_profile", "metadata regenlab.device has no 'profile' entry",
                                 file=state.file, field="profile")
        state.device_json = values["profile"]


def _read_summary_and_footer(stream: _Stream, state: _McapState) -> None:
    file = state.file
    stream.crc = 0  # the footer's CRC covers the summary section and the footer up to the CRC itself
    while True:
        start = stream.offset
        opcode, length = _RECORD_HEAD.unpack(stream.read(9, "record header"))
        if opcode != _OP_FOOTER:
            body = stream.read(length, f"summary record (opcode 0x{opcode:02x})")
            if opcode == _OP_CHANNEL:
                _summary_channel(_Body(body, "channel", start), state)
            continue
        if length < 20:
            raise LogFormatError("bad_record", f"footer at byte {start} is too short", file=file, byte=start)
        stream.read(16, "footer")
        crc_actual = stream.crc
        crc_expected = _U32.unpack(stream.read(4, "footer CRC"))[0]
        if crc_expected != 0 and crc_expected != crc_actual:
            raise LogFormatError("crc_mismatch", f"CRC mismatch in summary section (footer at byte {start})",
                                 file=file, byte=start)
        stream.read(length - 20, "footer padding")
        if stream.read(8, "closing magic") != MCAP_MAGIC:
            raise LogFormatError("bad_record", f"closing magic missing at byte {stream.offset - 8}", file=file,
                                 byte=stream.offset - 8)
        return


def _finish_parts(state: _McapState, device: DeviceProfile | None) -> TrialParts:
    if not state.state_ids:
        channels = [*state.channels.values(), *state.summary_channels.values()]
        if any(c.topic in (STATE_TOPIC, STATE_BLOCK_TOPIC) for c in channels):
            raise LogFormatError("no_samples", f"the log holds no samples on {STATE_TOPIC} or {STATE_BLOCK_TOPIC}",
                                 file=state.file)
        topics = sorted({c.topic for c in channels})
        listed = ", ".join(topics) if topics else "none"
        raise LogFormatError(
            "no_state_channel",
            f"no {STATE_TOPIC} or {STATE_BLOCK_TOPIC} channel; channels in the file: {listed}",
            file=state.file,
        )
    ignored = sorted({c.topic for i, c in state.channels.items() if i not in state.state_ids})
    warnings = [f"ignored channels: {', '.join(ignored)}"] if ignored else []
    return TrialParts(store=state.store, device=device or _device(state.device_json, state.file), warnings=warnings)


def _device(profile_json: str | None, file: str) -> DeviceProfile:
    if profile_json is None:
        return DeviceProfile()
    try:
        return DeviceProfile.model_validate(orjson.loads(profile_json))
    except orjson.JSONDecodeError as error:
        raise LogFormatError("bad_device_profile", f"device profile is not JSON: {error}", file=file,
                             field="profile") from None
    except pydantic.ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "profile"
        raise LogFormatError("bad_device_profile", f"bad device profile field {where}: {first['msg']}", file=file,
                             field=where) from None
