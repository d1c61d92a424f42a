"""Write a trial as an MCAP log following the RegenLab log contract, in any layout.

Layouts exist so the reader can be tested against everything a valid MCAP writer may
produce: chunked or not, any compression, per-sample or block messages (or both),
with or without indexes, summary and statistics, and messages out of log-time order.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, BinaryIO, Literal

import numpy as np
import orjson
from mcap.writer import CompressionType, IndexType, Writer

from regenlab_schema.log_models import (
    DEVICE_METADATA_NAME,
    LOG_SCHEMA_VERSION,
    STATE_BLOCK_SCHEMA_NAME,
    STATE_BLOCK_TOPIC,
    STATE_SCHEMA_NAME,
    STATE_TOPIC,
    schema_bytes,
)

from ..errors import ParameterError
from ..samples import TrialSamples

_COMPRESSION = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}
EXTRA_TOPIC = "/diagnostics/temperature"


@dataclass(frozen=True)
class McapLayout:
    """How `write_mcap` lays a trial out; every combination is a valid MCAP file."""

    chunked: bool = True
    compression: Literal["none", "lz4", "zstd"] = "zstd"
    encoding: Literal["per_sample", "block", "both"] = "per_sample"  # both: first half per-sample, rest blocks
    block_samples: int = 500
    indexed: bool = True  # message index + chunk index
    summary: bool = True  # summary section (and summary offsets)
    statistics: bool = True
    shuffle_seed: int | None = None  # write messages in a shuffled (out-of-log-time) order
    chunk_size_bytes: int = 1 << 20


@dataclass(frozen=True)
class _Message:
    channel: str
    log_time_ns: int
    data: bytes


def log_times_ns(t_s: np.ndarray) -> np.ndarray:
    """Sample times [s] -> MCAP log times [ns]; the reader maps them back as ns / 1e9."""
    t = np.asarray(t_s, dtype=np.float64)
    if t.shape[0] and (not np.all(np.isfinite(t)) or float(t.min()) < 0):
        raise ParameterError("t_s", "sample times must be finite and >= 0 to become MCAP log times")
    return np.rint(t * 1e9).astype(np.uint64)


def _columns(samples: TrialSamples, lo: int, hi: int) -> dict[str, list[Any]]:
    return {name: values[lo:hi].tolist() for name, values in samples.signals.items()}


def _sample_messages(samples: TrialSamples, times: np.ndarray, lo: int, hi: int) -> list[_Message]:
    columns = _columns(samples, lo, hi)
    names = list(columns)
    rows = zip(*columns.values()) if names else [()] * (hi - lo)
    dumps = orjson.dumps
    return [
        _Message(STATE_TOPIC, int(ns), dumps(dict(zip(names, row))))
        for ns, row in zip(times[lo:hi].tolist(), rows)
    ]


def _block_messages(samples: TrialSamples, times: np.ndarray, lo: int, hi: int, size: int) -> list[_Message]:
    out = []
    for start in range(lo, hi, size):
        stop = min(start + size, hi)
        payload = {"t_s": (times[start:stop].astype(np.float64) / 1e9).tolist(), **_columns(samples, start, stop)}
        out.append(_Message(STATE_BLOCK_TOPIC, int(times[start]), orjson.dumps(payload)))
    return out


def _messages(samples: TrialSamples, layout: McapLayout, extra_channels: bool) -> list[_Message]:
    times = log_times_ns(samples.t_s)
    n = len(samples)
    split = {"per_sample": n, "block": 0, "both": n // 2}[layout.encoding]
    messages = _sample_messages(samples, times, 0, split)
    messages += _block_messages(samples, times, split, n, layout.block_samples)
    if extra_channels:
        for ns in times[:: max(1, n // 20)].tolist():
            messages.append(_Message(EXTRA_TOPIC, int(ns), orjson.dumps({"motor_temperature_c": 31.5})))
        messages.sort(key=lambda m: m.log_time_ns)
    if layout.shuffle_seed is not None:
        order = np.random.default_rng(layout.shuffle_seed).permutation(len(messages))
        messages = [messages[i] for i in order.tolist()]
    return messages


def _writer(stream: BinaryIO, layout: McapLayout) -> Writer:
    index = IndexType.ALL if layout.indexed else IndexType.NONE
    if not layout.summary and layout.indexed:
        index = IndexType.MESSAGE  # the other indexes live in the summary section
    return Writer(
        stream,
        chunk_size=layout.chunk_size_bytes,
        compression=_COMPRESSION[layout.compression],
        index_types=index,
        repeat_channels=layout.summary,
        repeat_schemas=layout.summary,
        use_chunking=layout.chunked,
        use_statistics=layout.statistics and layout.summary,
        use_summary_offsets=layout.summary,
        enable_crcs=True,
        enable_data_crcs=True,
    )


def _register(writer: Writer, extra_channels: bool) -> dict[str, int]:
    meta = {"schema_version": LOG_SCHEMA_VERSION}
    state = writer.register_schema(STATE_SCHEMA_NAME, "jsonschema", schema_bytes("ProsthesisState"))
    block = writer.register_schema(STATE_BLOCK_SCHEMA_NAME, "jsonschema", schema_bytes("ProsthesisStateBlock"))
    ids = {
        STATE_TOPIC: writer.register_channel(STATE_TOPIC, "json", state, meta),
        STATE_BLOCK_TOPIC: writer.register_channel(STATE_BLOCK_TOPIC, "json", block, meta),
    }
    if extra_channels:
        ids[EXTRA_TOPIC] = writer.register_channel(EXTRA_TOPIC, "json", 0, {})
    return ids


def write_mcap(
    target: str | os.PathLike[str] | BinaryIO,
    samples: TrialSamples,
    layout: McapLayout = McapLayout(),
    *,
    extra_channels: bool = False,
) -> None:
    """Write `samples` (and its device profile as `regenlab.device` metadata) as an MCAP log.

    Log times are `round(t_s * 1e9)` ns, so times that are whole nanoseconds read back exactly.
    `extra_channels` adds an unrelated channel the reader must ignore.
    """
    if layout.block_samples < 1:
        raise ParameterError("block_samples", "must be at least 1")
    messages = _messages(samples, layout, extra_channels)
    if isinstance(target, (str, os.PathLike)):
        with open(target, "wb") as stream:
            _write(stream, samples, layout, messages, extra_channels)
    else:
        _write(target, samples, layout, messages, extra_channels)


def _write(stream: BinaryIO, samples: TrialSamples, layout: McapLayout, messages: list[_Message],
           extra_channels: bool) -> None:
    writer = _writer(stream, layout)
    writer.start(profile="", library="regenlab")
    writer.add_metadata(DEVICE_METADATA_NAME, {"profile": samples.device.model_dump_json()})
    ids = _register(writer, extra_channels)
    add = writer.add_message
    for sequence, message in enumerate(messages):
        add(ids[message.channel], message.log_time_ns, message.data, message.log_time_ns, sequence)
    writer.finish()
