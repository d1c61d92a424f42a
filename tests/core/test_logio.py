"""Round trips of trials through every MCAP layout and CSV, streaming, merging and device metadata."""

from __future__ import annotations

import io
import itertools
import tracemalloc
from pathlib import Path
from typing import BinaryIO

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from regenlab_core.errors import LogFormatError
from regenlab_core.logio import McapLayout, ReadLimits, read_trial, write_csv, write_mcap
from regenlab_core.samples import REQUIRED_FIELDS, TrialSamples
from regenlab_schema import DeviceProfile, DriveParams

RATE_HZ = 500


def make_trial(n: int = 1500, *, seed: int = 1, device: DeviceProfile | None = None) -> TrialSamples:
    """Times are whole nanoseconds (what MCAP log times can carry), values arbitrary floats."""
    rng = np.random.default_rng(seed)
    t_s = (3_000_000_000 + np.arange(n, dtype=np.int64) * (1_000_000_000 // RATE_HZ)) / 1e9
    signals: dict[str, np.ndarray] = {name: rng.normal(scale=10.0, size=n) for name in REQUIRED_FIELDS}
    signals["motor_velocity_rad_s"] = rng.normal(scale=300.0, size=n)
    signals["commanded_damping_nms_rad"] = np.abs(rng.normal(size=n))
    signals["gait_phase"] = rng.choice(["stance_support", "stance_flexion", "swing_flexion"], size=n).astype(object)
    signals["controller"] = np.full(n, "optimized_swing, v2", dtype=object)
    return TrialSamples(t_s=t_s, signals=signals, device=device or DeviceProfile())


def assert_same_trial(got: TrialSamples, want: TrialSamples) -> None:
    assert np.array_equal(got.t_s, want.t_s)
    assert got.signals.keys() == want.signals.keys()
    for name, values in want.signals.items():
        assert got[name].dtype == values.dtype, name
        assert np.array_equal(got[name], values), name


CUSTOM_DEVICE = DeviceProfile(drive=DriveParams(winding_resistance_ohm=0.41), patient_body_mass_kg=72.5)

LAYOUT_GRID = [
    McapLayout(chunked=chunked, compression=compression, encoding=encoding, chunk_size_bytes=16_384, block_samples=128)
    for chunked, compression, encoding in itertools.product(
        (True, False), ("none", "lz4", "zstd"), ("per_sample", "block", "both")
    )
    if chunked or compression == "none"  # compression only applies to chunks
]
LAYOUT_VARIANTS = [
    McapLayout(indexed=False),
    McapLayout(summary=False),
    McapLayout(statistics=False),
    McapLayout(summary=False, indexed=False, statistics=False, chunked=False),
    McapLayout(shuffle_seed=11, chunk_size_bytes=8_192),
    McapLayout(shuffle_seed=5, encoding="both", block_samples=37),
    McapLayout(shuffle_seed=2, chunked=False, encoding="block", block_samples=1),
]


def _name(layout: McapLayout) -> str:
    return (f"{'chunked' if layout.chunked else 'flat'}-{layout.compression}-{layout.encoding}"
            f"{'' if layout.indexed else '-noindex'}{'' if layout.summary else '-nosummary'}"
            f"{'' if layout.statistics else '-nostats'}"
            f"{'' if layout.shuffle_seed is None else f'-shuffled{layout.shuffle_seed}'}")


@pytest.mark.parametrize("layout", LAYOUT_GRID + LAYOUT_VARIANTS, ids=_name)
def test_mcap_round_trip_is_exact_in_every_layout(layout: McapLayout) -> None:
    trial = make_trial(device=CUSTOM_DEVICE)
    buffer = io.BytesIO()
    write_mcap(buffer, trial, layout, extra_channels=True)
    buffer.seek(0)
    got = read_trial(buffer, name="trial.mcap")
    assert_same_trial(got, trial)
    assert got.device == CUSTOM_DEVICE
    assert got.source == "trial.mcap"
    assert got.warnings == ["ignored channels: /diagnostics/temperature"]
    assert got.sample_rate_hz == pytest.approx(RATE_HZ)


@pytest.mark.parametrize("layout", [McapLayout(), McapLayout(encoding="both", chunked=False, compression="none")],
                         ids=_name)
def test_sample_count_matches_an_independent_mcap_reader(layout: McapLayout, tmp_path: Path) -> None:
    trial = make_trial(999)
    path = tmp_path / "trial.mcap"
    write_mcap(path, trial, layout)
    with open(path, "rb") as stream:
        counted = 0
        for _, channel, message in make_reader(stream).iter_messages():
            payload = orjson.loads(message.data)
            counted += len(payload["t_s"]) if channel.topic == "/prosthesis/state_block" else 1
    assert counted == 999 == len(read_trial(path))


def test_csv_round_trip_is_exact_from_path_and_stream(tmp_path: Path) -> None:
    trial = make_trial()
    path = tmp_path / "trial.csv"
    write_csv(path, trial)
    assert_same_trial(read_trial(path), trial)
    buffer = io.BytesIO()
    write_csv(buffer, trial)
    assert buffer.getvalue() == path.read_bytes()
    buffer.seek(0)
    got = read_trial(buffer, device=CUSTOM_DEVICE)
    assert_same_trial(got, trial)
    assert got.device == CUSTOM_DEVICE


def test_csv_reader_ignores_unknown_columns_and_accepts_bom_and_crlf() -> None:
    rows = ["\ufefft_s,note," + ",".join(REQUIRED_FIELDS)]
    rows += [f"{i / 1000},x{i}," + ",".join(str(i + k) for k in range(len(REQUIRED_FIELDS))) for i in range(5)]
    got = read_trial(io.BytesIO("\r\n".join(rows).encode("utf-8")))
    assert np.array_equal(got.t_s, np.arange(5) / 1000)
    assert np.array_equal(got["battery_voltage_v"], np.arange(5) + 7.0)
    assert "note" not in got.signals and got.warnings == ["ignored CSV columns: note"]


class _NonSeekable(io.RawIOBase):
    """A pipe-like stream: reads in small pieces, cannot seek or tell."""

    def __init__(self, data: bytes) -> None:
        self._data, self._pos = data, 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: "memoryview | bytearray") -> int:  # type: ignore[override]
        n = min(len(buffer), 1000, len(self._data) - self._pos)
        buffer[:n] = self._data[self._pos : self._pos + n]
        self._pos += n
        return n


@pytest.mark.parametrize("kind", ["mcap", "csv"])
def test_reads_from_a_non_seekable_stream(kind: str) -> None:
    trial = make_trial(600)
    buffer = io.BytesIO()
    (write_mcap if kind == "mcap" else write_csv)(buffer, trial)
    stream: BinaryIO = io.BufferedReader(_NonSeekable(buffer.getvalue()))
    assert_same_trial(read_trial(stream), trial)


def _hand_written_log(messages: list[tuple[str, int, bytes]], *, with_device: bool) -> bytes:
    buffer = io.BytesIO()
    writer = Writer(buffer, compression=CompressionType.NONE)
    writer.start()
    if with_device:
        writer.add_metadata("regenlab.device", {"profile": CUSTOM_DEVICE.model_dump_json()})
    ids = {topic: writer.register_channel(topic, "json", 0) for topic in ("/prosthesis/state", "/prosthesis/state_block")}
    for topic, log_time, data in messages:
        writer.add_message(ids[topic], log_time, data, log_time)
    writer.finish()
    return buffer.getvalue()


def _sample(i: int) -> dict[str, float]:
    return {name: float(i * 10 + k) for k, name in enumerate(REQUIRED_FIELDS)}


def test_both_channels_merge_by_time_and_metadata_is_optional() -> None:
    # Even samples per message, odd samples in two out-of-order blocks, no schema_version key.
    step = 2_000_000
    messages = [("/prosthesis/state", i * step, orjson.dumps(_sample(i))) for i in range(0, 20, 2)]
    for part in (range(11, 20, 2), range(1, 10, 2)):
        block = {"t_s": [i * step / 1e9 for i in part]} | {
            name: [_sample(i)[name] for i in part] for name in REQUIRED_FIELDS
        }
        messages.append(("/prosthesis/state_block", part[0] * step, orjson.dumps(block)))
    got = read_trial(io.BytesIO(_hand_written_log(messages, with_device=False)))
    assert np.array_equal(got.t_s, np.arange(20) * step / 1e9)
    assert np.array_equal(got["knee_angle_rad"], np.arange(20) * 10.0)
    assert np.array_equal(got["battery_voltage_v"], np.arange(20) * 10.0 + 7)
    assert got.device == DeviceProfile()


def test_explicit_device_overrides_the_log_profile() -> None:
    messages = [("/prosthesis/state", i * 1_000_000, orjson.dumps(_sample(i))) for i in range(10)]
    data = _hand_written_log(messages, with_device=True)
    assert read_trial(io.BytesIO(data)).device == CUSTOM_DEVICE
    assert read_trial(io.BytesIO(data), device=DeviceProfile()).device == DeviceProfile()


def test_unknown_extra_fields_are_ignored() -> None:
    messages = [("/prosthesis/state", i * 1_000_000, orjson.dumps(_sample(i) | {"fw_tick": i, "mode": [1]}))
                for i in range(10)]
    got = read_trial(io.BytesIO(_hand_written_log(messages, with_device=False)))
    assert set(got.signals) == set(REQUIRED_FIELDS)


def test_memory_scales_with_samples_not_file_size(tmp_path: Path) -> None:
    """30 MB of an unrelated channel around 2000 samples: reading must not hold the file."""
    path = tmp_path / "big.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.NONE, chunk_size=1 << 20)
        writer.start()
        state = writer.register_channel("/prosthesis/state", "json", 0, {"schema_version": "1"})
        camera = writer.register_channel("/camera/raw", "raw", 0)
        frame = bytes(range(256)) * 1200
        for i in range(2000):
            writer.add_message(state, i * 2_000_000, orjson.dumps(_sample(i)), i * 2_000_000)
            if i % 20 == 0:
                writer.add_message(camera, i * 2_000_000, frame, i * 2_000_000)
        writer.finish()
    size = path.stat().st_size
    assert size > 30e6
    tracemalloc.start()
    try:
        got = read_trial(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(got) == 2000
    assert peak < 8e6, f"peak {peak / 1e6:.1f} MB for a {size / 1e6:.0f} MB file"


def test_max_samples_guard() -> None:
    buffer = io.BytesIO()
    write_mcap(buffer, make_trial(300))
    buffer.seek(0)
    with pytest.raises(LogFormatError, match="more than 200 samples") as info:
        read_trial(buffer, limits=ReadLimits(max_samples=200))
    assert info.value.code == "too_many_samples"


def test_writer_rejects_negative_times() -> None:
    trial = make_trial(10)
    trial.t_s[0] = -1.0
    with pytest.raises(ValueError, match="t_s"):
        write_mcap(io.BytesIO(), trial)
