"""Streaming MCAP reader for the RegenLab log contract.

Records are read one at a time from the stream (a chunk at most is held in memory; records
the contract does not use are streamed past), CRCs of chunks, the data section and the summary
are validated, and state messages are decoded a chunk at a time into column buffers.  Nothing
is held beyond the `ReadLimits`: a chunk is decompressed, as a stream, only when its declared
size is within them, into a buffer of that size, and decompression stops one byte past it.
Structure follows the MCAP specification (https://mcap.dev/spec); parsing is done here rather
than through `mcap.reader` because the per-record overhead of the library's readers dominates
at 500-1000 samples per second of log.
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

from ..errors import LogFormatError, LogTooLargeError
from .columns import ColumnStore
from .decode import Place, decode_block, decode_samples
from .limits import ReadLimits

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_HELD_OPCODES = frozenset((_OP_CHUNK, _OP_MESSAGE, _OP_CHANNEL, _OP_METADATA, _OP_DATA_END))
_CHUNK_OPCODES = frozenset((_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE))  # all a chunk may hold (MCAP spec)
_SKIP_PIECE_BYTES = 1 << 20
_LZ4_PIECE_BYTES = 1 << 18
_BATCH_MESSAGES = 8192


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
    limits: ReadLimits
    decompressed_bytes: int = 0  # declared uncompressed sizes of the chunks so far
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
    buffer: bytearray = field(default_factory=bytearray)  # decompressed records, reused chunk after chunk


class _Stream:
    """Sequential reads with a running offset, CRC, truncation and record length checks."""

    def __init__(self, raw: BinaryIO, file: str, consumed: bytes, max_record_bytes: int) -> None:
        self.raw, self.file, self.max_record_bytes = raw, file, max_record_bytes
        self.offset = len(consumed)
        self.crc = zlib.crc32(consumed)
        self.remaining = _remaining(raw)

    def read(self, n: int, what: str) -> bytes:
        """The next `n` bytes, held whole: at most `max_record_bytes`."""
        if n == 0:
            return b""
        self._check_available(n, what)
        if n > self.max_record_bytes:
            raise LogTooLargeError(
                "record_too_large",
                f"{what} at byte {self.offset} is {n} bytes long; at most {self.max_record_bytes} are read whole",
                file=self.file, byte=self.offset, length_bytes=n, limit_bytes=self.max_record_bytes,
            )
        return self._take(n, what, self.offset)

    def skip(self, n: int, what: str) -> None:
        """Read past `n` bytes (into the CRC) without holding more than a piece of them."""
        self._check_available(n, what)
        start = self.offset
        while n > 0:
            n -= len(self._take(min(n, _SKIP_PIECE_BYTES), what, start))

    def _check_available(self, n: int, what: str) -> None:
        if self.remaining is not None and n > self.remaining - self.offset:
            raise LogFormatError(
                "truncated", f"truncated at byte {self.remaining}: {what} at byte {self.offset} needs {n} bytes",
                file=self.file, byte=self.remaining,
            )

    def _take(self, n: int, what: str, start: int) -> bytes:
        data = self.raw.read(n)
        if len(data) < n:
            end = self.offset + len(data)
            raise LogFormatError(
                "truncated", f"truncated at byte {end} while reading {what} at byte {start}",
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


def read_mcap(raw: BinaryIO, magic: bytes, file: str, device: DeviceProfile | None,
              limits: ReadLimits) -> "TrialParts":
    """Walk an MCAP stream whose 8 magic bytes are already consumed."""
    stream = _Stream(raw, file, magic, limits.max_record_bytes)
    state = _McapState(file=file, store=ColumnStore(file=file, max_samples=limits.max_samples), limits=limits)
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
        if opcode == _OP_FOOTER:
            raise LogFormatError("bad_record", f"footer at byte {start} before the data end record", file=state.file,
                                 byte=start)
        if opcode not in _HELD_OPCODES:
            stream.skip(length, f"record (opcode 0x{opcode:02x})")
            continue
        body = stream.read(length, f"record (opcode 0x{opcode:02x})")
        if opcode == _OP_DATA_END:
            _flush_samples(state)
            _check_data_crc(_Body(body, "data end", start).u32(), crc_before, state.file, start)
            return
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
    _, _, size, crc = _CHUNK_HEAD.unpack(reader.take(_CHUNK_HEAD.size))
    compression = reader.text()
    _count_decompressed(state, index, start, size)
    records, first = _chunk_records(reader, compression, size, state, index, start)
    if crc != 0 and zlib.crc32(memoryview(records)[first : first + size]) != crc:
        raise LogFormatError("crc_mismatch", f"CRC mismatch in chunk {index} (at byte {start})", file=state.file,
                             chunk=index, byte=start)
    _inner_records(records, state, index, start, first, first + size)
    _flush_samples(state)


def _chunk_records(reader: _Body, compression: str, size: int, state: _McapState, index: int,
                   start: int) -> tuple[bytes | bytearray, int]:
    """The chunk's `size` bytes of records and where they begin: read in place from the chunk
    record when uncompressed, else decompressed."""
    stored = reader.u64()
    if compression == "":
        records, first, produced = reader.data, reader.skip(stored), stored
    else:
        (records, produced), first = _decompress(reader.view(stored), compression, size, state, index, start), 0
    if produced > size:
        raise LogFormatError("corrupt_chunk", f"chunk {index} at byte {start} decompresses to more than the {size} "
                             "bytes its header declares", file=state.file, chunk=index, byte=start, declared_bytes=size)
    if produced != size:
        raise LogFormatError("corrupt_chunk", f"chunk {index} at byte {start} holds {produced} bytes, its header "
                             f"says {size}", file=state.file, chunk=index, byte=start)
    return records, first


def _count_decompressed(state: _McapState, index: int, start: int, size: int) -> None:
    """Refuse a chunk whose declared size is over the chunk limit or brings the file over its own."""
    limits = state.limits
    where = {"file": state.file, "chunk": index, "byte": start, "declared_bytes": size}
    if size > limits.max_chunk_bytes:
        raise LogTooLargeError(
            "chunk_too_large", f"chunk {index} at byte {start} declares {size} bytes uncompressed; at most "
            f"{limits.max_chunk_bytes} are allowed per chunk", **where, limit_bytes=limits.max_chunk_bytes)
    total = state.decompressed_bytes + size
    if total > limits.max_decompressed_bytes:
        raise LogTooLargeError(
            "decompressed_too_large", f"chunk {index} at byte {start} declares {size} bytes uncompressed, which "
            f"brings the file to {total}; at most {limits.max_decompressed_bytes} are allowed per file",
            **where, total_bytes=total, limit_bytes=limits.max_decompressed_bytes)
    state.decompressed_bytes = total


def _decompress(data: memoryview, compression: str, size: int, state: _McapState, index: int,
                start: int) -> tuple[bytes | bytearray, int]:
    """A compressed chunk's records (the first `size` bytes of the state's buffer) and how many
    bytes it produced: at most `size` + 1, as one more than its header declares is enough to
    know that the header lied."""
    if len(state.buffer) < size:  # grown, never renewed: fresh pages for each chunk cost 20 % of decompression
        state.buffer = bytearray(size)
    try:
        if compression == "zstd":
            if state.zstd is None:
                state.zstd = zstandard.ZstdDecompressor()
            return state.buffer, _zstd_decompress(data, size, state.zstd, state.buffer)
        if compression == "lz4":
            return state.buffer, _lz4_decompress(data, size, state.buffer)
    except (zstandard.ZstdError, RuntimeError, ValueError, MemoryError, OverflowError) as error:
        raise LogFormatError(
            "corrupt_chunk", f"chunk {index} at byte {start} does not decompress ({compression}: {error})",
            file=state.file, chunk=index, byte=start,
        ) from None
    raise LogFormatError(
        "corrupt_chunk", f"chunk {index} at byte {start} uses unknown compression {compression!r}",
        file=state.file, chunk=index, byte=start,
    )


def _zstd_decompress(data: memoryview, size: int, zstd: zstandard.ZstdDecompressor, buffer: bytearray) -> int:
    """Every frame of `data` into the first `size` bytes of `buffer`; returns the count, `size`
    + 1 if there is more."""
    filled = 0
    with zstd.stream_reader(data, read_across_frames=True) as reader, memoryview(buffer) as view:
        while filled < size:
            n = reader.readinto(view[filled:size])
            if n == 0:
                break
            filled += n
        if filled == size and reader.read(1):
            filled += 1
    return filled


def _lz4_decompress(data: memoryview, size: int, buffer: bytearray) -> int:
    """An lz4 frame into the first `size` bytes of `buffer`; returns the count, `size` + 1 if
    there is more.

    The frame is decoded a piece at a time: python-lz4 copies all it returns (and
    `LZ4FrameDecompressor` its input too), so one call would hold the chunk twice.
    """
    context = lz4.frame.create_decompression_context()
    filled = consumed = 0
    with memoryview(buffer) as view:
        while True:
            want = min(_LZ4_PIECE_BYTES, size + 1 - filled)
            piece, read, ended = lz4.frame.decompress_chunk(context, data[consumed:], max_length=want)
            if filled + len(piece) > size:
                return size + 1
            view[filled : filled + len(piece)] = piece
            filled, consumed = filled + len(piece), consumed + read
            if ended or not (piece or read):
                return filled


def _inner_records(data: bytes | bytearray, state: _McapState, chunk: int | None, chunk_byte: int,
                   first: int = 0, end: int | None = None) -> None:
    """Records in `data[first:end]`: inside a chunk, or one top-level message (`chunk` None).

    The loop is the hot path of per-sample logs, so sample messages are queued inline.
    """
    pos, end = first, len(data) if end is None else end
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
                _bad_inner(state, chunk, chunk_byte, pos - first)
            topic = state_ids.get(channel_id)
            if topic == STATE_TOPIC:
                datas.append(data[pos + head_size : record_end])
                times.append(log_time)
            elif topic == STATE_BLOCK_TOPIC:
                _read_block(state, view[pos + head_size : record_end], log_time, chunk, chunk_byte)
        else:
            opcode = data[pos]
            if opcode not in _CHUNK_OPCODES:  # a chunk of zeros would otherwise be millions of empty records
                _bad_opcode(state, chunk, chunk_byte, pos - first, opcode)
            if pos + 9 > end:
                _bad_inner(state, chunk, chunk_byte, pos - first)
            record_end = pos + 9 + unpack_u64(data, pos + 1)[0]
            if record_end > end or opcode == _OP_MESSAGE:
                _bad_inner(state, chunk, chunk_byte, pos - first)
            if opcode == _OP_CHANNEL:
                _add_channel(_Body(data[pos + 9 : record_end], "channel", chunk_byte), state)
        pos = record_end
    state.sample_messages = state.pending_place.first_message + len(datas) if state.pending_place else 0
    if chunk is None and len(datas) >= _BATCH_MESSAGES:
        _flush_samples(state)


def _bad_inner(state: _McapState, chunk: int | None, chunk_byte: int, pos: int) -> None:
    raise LogFormatError("bad_record", f"record overruns its container in {_inner_place(chunk, chunk_byte, pos)}",
                         file=state.file, chunk=chunk, byte=chunk_byte)


def _bad_opcode(state: _McapState, chunk: int | None, chunk_byte: int, pos: int, opcode: int) -> None:
    raise LogFormatError(
        "bad_record", f"record with opcode 0x{opcode:02x} in {_inner_place(chunk, chunk_byte, pos)}: a chunk holds "
        "schema, channel and message records only", file=state.file, chunk=chunk, byte=chunk_byte)


def _inner_place(chunk: int | None, chunk_byte: int, pos: int) -> str:
    return f"chunk {chunk} (at byte {chunk_byte}), offset {pos}" if chunk is not None else f"byte {chunk_byte}"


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
        if opcode == _OP_CHANNEL:
            _summary_channel(_Body(stream.read(length, "summary channel record"), "channel", start), state)
            continue
        if opcode != _OP_FOOTER:
            stream.skip(length, f"summary record (opcode 0x{opcode:02x})")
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
        return DeviceProfile.read_stored(orjson.loads(profile_json))
    except orjson.JSONDecodeError as error:
        raise LogFormatError("bad_device_profile", f"device profile is not JSON: {error}", file=file,
                             field="profile") from None
    except pydantic.ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "profile"
        raise LogFormatError("bad_device_profile", f"bad device profile field {where}: {first['msg']}", file=file,
                             field=where) from None
