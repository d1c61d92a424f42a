"""A corpus of broken logs: each gives its LogFormatError code and names the place."""

from __future__ import annotations

import io
import json
from typing import Any, Callable

import numpy as np
import orjson
import pytest
from mcap.writer import CompressionType, Writer

from regenlab_core.errors import LogFormatError
from regenlab_core.logio import McapLayout, read_trial, write_csv, write_mcap
from regenlab_core.samples import REQUIRED_FIELDS, TrialSamples

STATE, BLOCK = "/prosthesis/state", "/prosthesis/state_block"
STEP_NS = 2_000_000  # 500 Hz


def _sample(i: int, **changes: Any) -> dict[str, Any]:
    return {name: 0.01 * i + k for k, name in enumerate(REQUIRED_FIELDS)} | changes


def _trial(n: int = 200) -> TrialSamples:
    t_s = (1_000_000_000 + np.arange(n) * STEP_NS) / 1e9
    return TrialSamples(t_s=t_s, signals={name: np.linspace(0, 1, n) + k for k, name in enumerate(REQUIRED_FIELDS)})


def _valid(layout: McapLayout) -> bytes:
    buffer = io.BytesIO()
    write_mcap(buffer, _trial(), layout)
    return buffer.getvalue()


def _log(
    messages: list[tuple[str, int, bytes]],
    *,
    meta: dict[str, str] | None = None,
    encoding: str = "json",
    metadata: dict[str, str] | None = None,
    topics: tuple[str, ...] = (STATE, BLOCK),
) -> bytes:
    buffer = io.BytesIO()
    writer = Writer(buffer, compression=CompressionType.NONE)
    writer.start()
    if metadata is not None:
        writer.add_metadata("regenlab.device", metadata)
    ids = {t: writer.register_channel(t, encoding, 0, {"schema_version": "1"} if meta is None else meta)
           for t in topics}
    for topic, log_time, data in messages:
        writer.add_message(ids[topic], log_time, data, log_time)
    writer.finish()
    return buffer.getvalue()


def _samples(n: int = 10, **at: dict[str, Any]) -> list[tuple[str, int, bytes]]:
    """n per-sample messages; `at={"3": {...}}` changes sample 3."""
    return [(STATE, i * STEP_NS, orjson.dumps(_sample(i, **at.get(str(i), {})))) for i in range(n)]


def _flip(data: bytes, offset: int) -> bytes:
    return data[:offset] + bytes([data[offset] ^ 0x5A]) + data[offset + 1 :]


def _chunk_crc() -> bytes:
    data = _valid(McapLayout(compression="none"))
    return _flip(data, data.index(b'{"knee_angle_rad"') + 20)  # a digit of the first sample


def _data_section_crc() -> bytes:
    data = _valid(McapLayout(chunked=False, compression="none"))
    return _flip(data, data.index(b"regenlab"))  # header's library name: only the CRC notices


def _bad_compression() -> bytes:
    data = _valid(McapLayout(compression="zstd"))
    return data.replace(b"\x04\x00\x00\x00zstd", b"\x04\x00\x00\x00zsxd", 1)


def _csv(text: str) -> bytes:
    return text.encode("utf-8")


def _csv_header() -> str:
    return "t_s," + ",".join(REQUIRED_FIELDS) + "\n"


def _csv_row(t: float, cells: list[str] | None = None) -> str:
    return f"{t}," + ",".join(cells or [str(k) for k in range(len(REQUIRED_FIELDS))]) + "\n"


def _csv_valid(n: int = 5, step: float = 0.002) -> str:
    return _csv_header() + "".join(_csv_row(i * step) for i in range(n))


def _block(t_s: list[float], **fields: list[Any]) -> tuple[str, int, bytes]:
    payload = {"t_s": t_s} | {name: [1.0] * len(t_s) for name in REQUIRED_FIELDS} | fields
    return (BLOCK, round(t_s[0] * 1e9), orjson.dumps(payload))


VALID_ZSTD = _valid(McapLayout())

# id -> (bytes, code, regex the message must match, expected `where` entries)
CORPUS: dict[str, tuple[Callable[[], bytes], str, str, dict[str, Any]]] = {
    "zero_length": (lambda: b"", "empty_file", "empty", {}),
    "random_bytes": (lambda: np.random.default_rng(0).bytes(4096), "not_mcap", "neither an MCAP file", {}),
    "csv_without_t_s": (lambda: _csv("time,knee_angle_rad\n0,1\n"), "not_mcap", "t_s column", {}),
    "truncated_half": (lambda: VALID_ZSTD[: len(VALID_ZSTD) // 2], "truncated",
                       f"truncated at byte {len(VALID_ZSTD) // 2}", {"byte": len(VALID_ZSTD) // 2}),
    "truncated_in_magic": (lambda: VALID_ZSTD[:5], "truncated", "truncated at byte 5", {"byte": 5}),
    "truncated_footer": (lambda: VALID_ZSTD[:-3], "truncated", f"truncated at byte {len(VALID_ZSTD) - 3}", {}),
    "crc_chunk": (_chunk_crc, "crc_mismatch", r"CRC mismatch in chunk 0", {"chunk": 0}),
    "crc_data_section": (_data_section_crc, "crc_mismatch", "CRC mismatch in data section", {}),
    "unknown_compression": (_bad_compression, "corrupt_chunk", "chunk 0 .* unknown compression 'zsxd'", {"chunk": 0}),
    "no_state_channel": (lambda: _log([], topics=("/diagnostics/temperature", "/imu")), "no_state_channel",
                         "channels in the file: /diagnostics/temperature, /imu", {}),
    "state_channel_empty": (lambda: _log([]), "no_samples", "no samples", {}),
    "missing_field": (lambda: _log([(STATE, i * STEP_NS, orjson.dumps(
        {k: v for k, v in _sample(i).items() if i != 4 or k != "battery_voltage_v"})) for i in range(10)]),
        "missing_field", r"missing field battery_voltage_v on /prosthesis/state at t = 0\.008000 s",
        {"field": "battery_voltage_v", "channel": STATE}),
    "field_appears_late": (lambda: _log(_samples(10, **{"6": {"thigh_angle_rad": 0.2}})), "missing_field",
                           r"missing field thigh_angle_rad on /prosthesis/state at t = 0\.000000 s",
                           {"field": "thigh_angle_rad"}),
    "missing_field_csv": (lambda: _csv("t_s,knee_angle_rad\n0,1\n0.002,1\n"), "missing_field",
                          "missing field knee_velocity_rad_s on csv", {"field": "knee_velocity_rad_s"}),
    "wrong_type_string": (lambda: _log(_samples(10, **{"3": {"knee_angle_rad": "0.5"}})), "wrong_type",
                          r"field knee_angle_rad should be a number, got string at t = 0\.006000 s",
                          {"field": "knee_angle_rad", "t_s": 0.006}),
    "wrong_type_bool": (lambda: _log(_samples(10, **{"2": {"axial_force_n": True}})), "wrong_type",
                        "field axial_force_n should be a number, got boolean", {"field": "axial_force_n"}),
    "wrong_type_text": (lambda: _log(_samples(10, **{str(i): {"gait_phase": "swing"} for i in range(10)}
                                              | {"7": {"gait_phase": 7}})), "wrong_type",
                        "field gait_phase should be a string, got number", {"field": "gait_phase"}),
    "message_not_object": (lambda: _log(_samples(3) + [(STATE, 9 * STEP_NS, b"[1, 2]")]), "wrong_type",
                           "should be a JSON object, got array", {"message_index": 3}),
    "non_finite_mcap": (lambda: _log(_samples(5) + [(STATE, 5 * STEP_NS, json.dumps(
        _sample(5, motor_current_a=float("nan"))).encode())]), "non_finite",
        r"non-finite value in field motor_current_a at t = 0\.010000 s", {"field": "motor_current_a"}),
    "non_finite_csv": (lambda: _csv(_csv_valid(3) + _csv_row(0.006, ["inf"] + ["1"] * 7)), "non_finite",
                       r"non-finite value in field knee_angle_rad at t = 0\.006000 s \(line 5\)", {"line": 5}),
    "time_backwards_block": (lambda: _log([_block([0.0, 0.002, 0.001, 0.004])]), "time_backwards",
                             r"time goes backwards at t = 0\.001000 s", {"channel": BLOCK}),
    "time_backwards_csv": (lambda: _csv(_csv_valid(4) + _csv_row(0.001)), "time_backwards",
                           r"time goes backwards at t = 0\.001000 s", {"line": 6}),
    "duplicate_timestamp": (lambda: _log(_samples(6) + [(STATE, 3 * STEP_NS, orjson.dumps(_sample(3)))]),
                            "duplicate_timestamp", r"two samples at t = 0\.006000 s", {"t_s": 0.006}),
    "duplicate_in_block": (lambda: _log([_block([0.0, 0.002, 0.002])]), "duplicate_timestamp",
                           r"t = 0\.002000 s", {"channel": BLOCK}),
    "sample_rate_too_low": (lambda: _log([(STATE, i * 20_000_000, orjson.dumps(_sample(i))) for i in range(10)]),
                            "sample_rate_too_low", "sample rate 50 Hz is below the 100 Hz", {}),
    "single_sample": (lambda: _csv(_csv_valid(1)), "sample_rate_too_low", "only one sample", {}),
    "unknown_schema_version": (lambda: _log(_samples(), meta={"schema_version": "2"}), "unknown_schema_version",
                               "schema_version '2'", {"channel": STATE}),
    "unsupported_encoding": (lambda: _log(_samples(), encoding="protobuf"), "unsupported_encoding",
                             "encoding 'protobuf'", {"channel": STATE}),
    "bad_json": (lambda: _log(_samples(3) + [(STATE, 3 * STEP_NS, b'{"knee_angle_rad": 0.1,')]), "bad_json",
                 r"bad JSON in message 3 on /prosthesis/state at t = 0\.006000 s", {"message_index": 3}),
    "block_length_mismatch": (lambda: _log([_block([0.0, 0.002, 0.004, 0.006], knee_angle_rad=[1.0, 2.0, 3.0])]),
                              "block_length_mismatch", "field knee_angle_rad has 3 values, t_s has 4",
                              {"field": "knee_angle_rad"}),
    "bad_csv_number": (lambda: _csv(_csv_valid(1) + _csv_row(0.002, ["1", "abc"] + ["1"] * 6)), "bad_csv",
                       "line 3, column knee_velocity_rad_s: 'abc' is not a number",
                       {"line": 3, "column": "knee_velocity_rad_s"}),
    "bad_csv_cells": (lambda: _csv(_csv_valid(2) + "0.004,1,2\n"), "bad_csv", "line 4 has 3 cells, the header has 9",
                      {"line": 4}),
    "bad_csv_utf8": (lambda: _csv(_csv_valid(2)) + b"0.004,\xff\xfe\n", "bad_csv", "not UTF-8", {}),
    "bad_device_profile": (lambda: _log(_samples(), metadata={"profile": '{"drive": {"winding_resistance_ohm": -1}}'}),
                           "bad_device_profile", "drive.winding_resistance_ohm", {"field": "drive.winding_resistance_ohm"}),
    "device_profile_not_json": (lambda: _log(_samples(), metadata={"profile": "{nope"}), "bad_device_profile",
                                "not JSON", {"field": "profile"}),
}


@pytest.mark.parametrize("case", list(CORPUS))
def test_broken_log_gives_its_code_and_place(case: str) -> None:
    build, code, message, where = CORPUS[case]
    with pytest.raises(LogFormatError, match=message) as info:
        read_trial(io.BytesIO(build()), name=f"{case}.log")
    error = info.value
    assert error.code == code
    assert error.where["file"] == f"{case}.log"
    for key, value in where.items():
        assert error.where[key] == (pytest.approx(value) if isinstance(value, float) else value), key
    assert f"{case}.log" in str(error)


def test_corpus_is_large_and_covers_every_required_code() -> None:
    codes = {code for _, code, _, _ in CORPUS.values()}
    assert len(CORPUS) >= 15
    assert codes >= {
        "empty_file", "not_mcap", "truncated", "crc_mismatch", "no_state_channel", "missing_field", "wrong_type",
        "non_finite", "time_backwards", "duplicate_timestamp", "sample_rate_too_low", "unknown_schema_version",
        "bad_json", "block_length_mismatch", "bad_csv", "bad_device_profile",
    }


def test_missing_file_is_a_log_format_error(tmp_path: Any) -> None:
    with pytest.raises(LogFormatError, match="cannot open") as info:
        read_trial(tmp_path / "absent.mcap")
    assert info.value.where["file"].endswith("absent.mcap")


def test_valid_csv_of_the_corpus_reads() -> None:
    """The CSV building blocks used above are themselves valid, so each case breaks one thing only."""
    assert len(read_trial(io.BytesIO(_csv(_csv_valid(5))))) == 5
    assert len(read_trial(io.BytesIO(_log(_samples(10))))) == 10
    trial = _trial()
    buffer = io.BytesIO()
    write_csv(buffer, trial)
    assert len(read_trial(io.BytesIO(buffer.getvalue()))) == len(trial)
