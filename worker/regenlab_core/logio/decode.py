"""JSON messages of the state channels -> column batches, with errors naming the sample.

The fast path decodes a whole chunk's messages with orjson and builds each column with
C-level `map` and `struct`; only when something is wrong (or might be) does a slow path
walk the messages one by one to name the first offending message, field and time.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from functools import lru_cache
from operator import itemgetter
from typing import Any, Callable

import numpy as np
import orjson

from ..errors import LogFormatError
from .columns import KNOWN_FIELDS, NUMERIC_FIELDS, TEXT_FIELDS, Batch, FloatArray, check_strictly_increasing, fmt_t

_NUMBER_TYPES = frozenset((float, int))
_STR_TYPE = {str}
_TEXT_SET = frozenset(TEXT_FIELDS)
_JSON_TYPE_NAMES = {float: "number", int: "number", str: "string", bool: "boolean", type(None): "null",
                    list: "array", dict: "object"}


@dataclass(frozen=True)
class Place:
    """Where a group of messages sits in the file, for error messages."""

    file: str
    channel: str
    first_message: int = 0
    chunk: int | None = None
    byte: int | None = None

    def where(self, index: int = 0) -> dict[str, Any]:
        return {"file": self.file, "channel": self.channel, "message_index": self.first_message + index,
                "chunk": self.chunk, "byte": self.byte}


def _type_name(value: object) -> str:
    return _JSON_TYPE_NAMES.get(type(value), type(value).__name__)


def _loads_or_raise(data: bytes, place: Place, index: int, t_s: float) -> Any:
    try:
        return orjson.loads(data)
    except orjson.JSONDecodeError as error:
        lenient = _lenient_loads(data)
        if lenient is not None:
            _raise_non_finite(lenient, place, index, t_s)
        raise LogFormatError(
            "bad_json",
            f"bad JSON in message {place.first_message + index} on {place.channel} at t = {fmt_t(t_s)}: {error}",
            t_s=t_s,
            **place.where(index),
        ) from None


def _lenient_loads(data: bytes) -> Any:
    """The stdlib parser accepts NaN/Infinity and overflowing numbers, so those can be reported as such."""
    try:
        return json.loads(data)
    except (ValueError, RecursionError):
        return None


def _raise_non_finite(value: Any, place: Place, index: int, t_s: float) -> None:
    if isinstance(value, dict):
        for name in sorted(KNOWN_FIELDS & value.keys()):
            items = value[name] if isinstance(value[name], list) else [value[name]]
            if any(isinstance(x, float) and not math.isfinite(x) for x in items):
                raise LogFormatError(
                    "non_finite",
                    f"non-finite value in field {name} at t = {fmt_t(t_s)} (message "
                    f"{place.first_message + index} on {place.channel})",
                    field=name,
                    t_s=t_s,
                    **place.where(index),
                )
    raise LogFormatError(
        "non_finite",
        f"non-finite number in message {place.first_message + index} on {place.channel} at t = {fmt_t(t_s)}",
        t_s=t_s,
        **place.where(index),
    )


def _as_floats(columns: list[list[Any]]) -> list[FloatArray] | None:
    """Equally long lists as float64 arrays when every value is a JSON number, else None.

    `struct` packs ints and floats as doubles in C and refuses strings, null, arrays and
    objects; it would take true/false as 1/0, so values that came out exactly 0 or 1 are
    looked at one by one (orjson never yields NaN or infinity, so nothing else can hide).
    """
    if len(set(map(len, columns))) > 1:
        return None
    try:
        arrays = [np.frombuffer(_packer(len(values))(*values), dtype=np.float64) for values in columns]
    except (struct.error, OverflowError):
        return None
    if not arrays:
        return arrays
    joined = np.concatenate(arrays) if len(arrays) > 1 else arrays[0]
    exact = joined == 0.0
    exact |= joined == 1.0
    if exact.any():
        rows = exact.reshape(len(arrays), -1)
        for i in np.flatnonzero(rows.any(axis=1)).tolist():
            values = columns[i]
            if bool in set(map(type, map(values.__getitem__, np.flatnonzero(rows[i]).tolist()))):
                return None
    return arrays


@lru_cache(maxsize=64)
def _packer(n: int) -> Callable[..., bytes]:
    """`n` Python numbers -> their native float64 bytes."""
    return struct.Struct(f"@{n}d").pack


def _wrong_type(name: str, expected: str, value: object, place: Place, index: int, t_s: float) -> LogFormatError:
    return LogFormatError(
        "wrong_type",
        f"field {name} should be {expected}, got {_type_name(value)} at t = {fmt_t(t_s)} "
        f"(message {place.first_message + index} on {place.channel})",
        field=name,
        t_s=t_s,
        **place.where(index),
    )


# ---------------------------------------------------------------- one message per sample


def decode_samples(datas: list[bytes], times_ns: list[int], place: Place) -> Batch:
    """Per-sample messages (`/prosthesis/state`) -> one batch; times are log times in ns."""
    t_s = np.array(times_ns, dtype=np.float64) / 1e9
    try:
        objects = list(map(orjson.loads, datas))
    except orjson.JSONDecodeError:
        objects = [_loads_or_raise(d, place, i, float(t_s[i])) for i, d in enumerate(datas)]
    if set(map(type, objects)) != {dict}:
        i = next(i for i, o in enumerate(objects) if not isinstance(o, dict))
        raise _wrong_type("message", "a JSON object", objects[i], place, i, float(t_s[i]))
    present = _common_fields(objects, place, t_s)
    numeric = {name: _number_column(objects, name, place, t_s) for name in NUMERIC_FIELDS if name in present}
    text = {name: _text_column(objects, name, place, t_s) for name in TEXT_FIELDS if name in present}
    return Batch(t_s=t_s, numeric=numeric, text=text, channel=place.channel)


def _common_fields(objects: list[dict[str, Any]], place: Place, t_s: FloatArray) -> frozenset[str]:
    shapes = set(map(tuple, objects))
    first = KNOWN_FIELDS.intersection(objects[0])
    if len(shapes) == 1 or all(KNOWN_FIELDS.intersection(s) == first for s in shapes):
        return first
    for i, obj in enumerate(objects):
        fields = KNOWN_FIELDS.intersection(obj)
        if fields != first:
            name = sorted(first - fields or fields - first)[0]
            t = float(t_s[i]) if name in first else float(t_s[0])
            j = i if name in first else 0
            raise LogFormatError(
                "missing_field",
                f"missing field {name} on {place.channel} at t = {fmt_t(t)} (message {place.first_message + j})",
                field=name,
                t_s=t,
                **place.where(j),
            )
    return first


def _number_column(objects: list[dict[str, Any]], name: str, place: Place, t_s: FloatArray) -> FloatArray:
    values = list(map(itemgetter(name), objects))
    floats = _as_floats([values])
    if floats is not None:
        return floats[0]
    if not set(map(type, values)) <= _NUMBER_TYPES:
        i = next(i for i, v in enumerate(values) if type(v) not in _NUMBER_TYPES)
        raise _wrong_type(name, "a number", values[i], place, i, float(t_s[i]))
    return np.array(values, dtype=np.float64)


def _text_column(objects: list[dict[str, Any]], name: str, place: Place, t_s: FloatArray) -> list[str]:
    values = list(map(itemgetter(name), objects))
    if set(map(type, values)) != {str}:
        i = next(i for i, v in enumerate(values) if type(v) is not str)
        raise _wrong_type(name, "a string", values[i], place, i, float(t_s[i]))
    return values


# ---------------------------------------------------------------- many samples per message


def decode_block(data: bytes | memoryview, log_time_ns: int, place: Place) -> Batch:
    """One `/prosthesis/state_block` message -> one batch (times from its `t_s` array)."""
    try:
        obj = orjson.loads(data)
    except orjson.JSONDecodeError:
        obj = None
    batch = None if obj is None else _block_fast(obj, place.channel)
    return batch if batch is not None else _block_checked(bytes(data), log_time_ns, place)


def _block_fast(obj: Any, channel: str) -> Batch | None:
    """The block as a batch when it is plainly valid; None sends it through `_block_checked`."""
    if type(obj) is not dict:
        return None
    times = obj.get("t_s")
    if type(times) is not list:
        return None
    n = len(times)
    names: list[str] = []
    lists: list[list[Any]] = [times]
    text: dict[str, list[str]] = {}
    for name, values in obj.items():
        if name not in KNOWN_FIELDS:
            continue
        if type(values) is not list or len(values) != n:
            return None
        if name in _TEXT_SET:
            first = values[0] if n else ""
            if n and values.count(first) == n:  # only a string equals a string
                if type(first) is not str:
                    return None
                # A label that holds for the whole block is handed on as one string object.
                text[name] = [first] * n
            elif n and set(map(type, values)) != _STR_TYPE:
                return None
            else:
                text[name] = values
        else:
            names.append(name)
            lists.append(values)
    arrays = _as_floats(lists)
    if arrays is None:
        return None
    t_s = arrays[0]
    if n > 1 and not bool((t_s[1:] > t_s[:-1]).all()):
        return None
    return Batch(t_s=t_s, numeric=dict(zip(names, arrays[1:])), text=text, channel=channel)


def _block_checked(data: bytes, log_time_ns: int, place: Place) -> Batch:
    """Field by field, raising on the first problem with the field, time and place."""
    t_msg = log_time_ns / 1e9
    obj = _loads_or_raise(data, place, 0, t_msg)
    if not isinstance(obj, dict):
        raise _wrong_type("message", "a JSON object", obj, place, 0, t_msg)
    if "t_s" not in obj:
        raise LogFormatError(
            "missing_field", f"missing field t_s on {place.channel} at t = {fmt_t(t_msg)}",
            field="t_s", t_s=t_msg, **place.where(),
        )
    t_s = _block_numbers(obj, "t_s", place, t_msg)
    if t_s.shape[0]:
        check_strictly_increasing(t_s, place.file, place.channel, message_index=place.first_message,
                                  chunk=place.chunk, byte=place.byte)
    numeric: dict[str, FloatArray] = {}
    text: dict[str, list[str]] = {}
    for name in KNOWN_FIELDS.intersection(obj):
        if name in TEXT_FIELDS:
            text[name] = _block_texts(obj, name, place, t_msg)
            length = len(text[name])
        else:
            numeric[name] = _block_numbers(obj, name, place, t_msg)
            length = numeric[name].shape[0]
        if length != t_s.shape[0]:
            raise LogFormatError(
                "block_length_mismatch",
                f"field {name} has {length} values, t_s has {t_s.shape[0]} (block message "
                f"{place.first_message} on {place.channel} at t = {fmt_t(t_msg)})",
                field=name, t_s=t_msg, **place.where(),
            )
    return Batch(t_s=t_s, numeric=numeric, text=text, channel=place.channel)


def _block_values(obj: dict[str, Any], name: str, place: Place, t_msg: float) -> list[Any]:
    values = obj[name]
    if not isinstance(values, list):
        raise _wrong_type(name, "an array", values, place, 0, t_msg)
    return values


def _block_numbers(obj: dict[str, Any], name: str, place: Place, t_msg: float) -> FloatArray:
    values = _block_values(obj, name, place, t_msg)
    if not set(map(type, values)) <= _NUMBER_TYPES:
        bad = next(v for v in values if type(v) not in _NUMBER_TYPES)
        raise _wrong_type(name, "an array of numbers", bad, place, 0, t_msg)
    return np.array(values, dtype=np.float64)


def _block_texts(obj: dict[str, Any], name: str, place: Place, t_msg: float) -> list[str]:
    values = _block_values(obj, name, place, t_msg)
    if values and set(map(type, values)) != {str}:
        bad = next(v for v in values if type(v) is not str)
        raise _wrong_type(name, "an array of strings", bad, place, 0, t_msg)
    return values
