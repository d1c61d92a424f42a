"""Property tests: random valid logs round-trip exactly; random damage only ever gives LogFormatError."""

from __future__ import annotations

import io
from functools import cache

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from regenlab_core.errors import LogFormatError
from regenlab_core.logio import McapLayout, read_trial, write_csv, write_mcap
from regenlab_core.samples import OPTIONAL_NUMERIC_FIELDS, OPTIONAL_TEXT_FIELDS, REQUIRED_FIELDS, TrialSamples

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
DAMAGE_SETTINGS = settings(SETTINGS, max_examples=200)
finite = st.floats(allow_nan=False, allow_infinity=False)
labels = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)


SPECIAL = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308, -1e300, 1e-300, 0.1, 123456789.0]


@st.composite
def trials(draw: st.DrawFn) -> TrialSamples:
    """Values come from a seeded generator (fast) with drawn extremes mixed in (float edge cases)."""
    n = draw(st.integers(2, 80))
    period_ns = draw(st.sampled_from([1_000_000, 2_000_000, 1_250_000, 9_999_999]))
    start_ns = draw(st.integers(0, 10**13))
    t_s = (start_ns + np.arange(n, dtype=np.int64) * period_ns) / 1e9
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    names = list(REQUIRED_FIELDS) + draw(st.lists(st.sampled_from(OPTIONAL_NUMERIC_FIELDS), unique=True))
    signals: dict[str, np.ndarray] = {}
    for name in names:
        values = rng.normal(scale=10.0 ** rng.integers(-5, 6), size=n)
        values[rng.random(n) < 0.2] = rng.choice(SPECIAL)
        values[0] = draw(finite)
        signals[name] = values
    for name in draw(st.lists(st.sampled_from(OPTIONAL_TEXT_FIELDS), unique=True)):
        pool = draw(st.lists(labels, min_size=1, max_size=4))
        signals[name] = np.array([pool[i] for i in rng.integers(0, len(pool), size=n)], dtype=object)
    return TrialSamples(t_s=t_s, signals=signals)


layouts = st.builds(
    McapLayout,
    chunked=st.booleans(),
    compression=st.sampled_from(["none", "lz4", "zstd"]),
    encoding=st.sampled_from(["per_sample", "block", "both"]),
    block_samples=st.integers(1, 50),
    indexed=st.booleans(),
    summary=st.booleans(),
    statistics=st.booleans(),
    shuffle_seed=st.none() | st.integers(0, 2**16),
    chunk_size_bytes=st.integers(200, 8_000),
)


def _assert_same(got: TrialSamples, want: TrialSamples) -> None:
    assert np.array_equal(got.t_s, want.t_s)
    assert got.signals.keys() == want.signals.keys()
    for name, values in want.signals.items():
        assert got[name].dtype == values.dtype
        assert np.array_equal(got[name], values), name


@SETTINGS
@given(trial=trials(), layout=layouts, extra=st.booleans())
def test_random_valid_logs_round_trip_exactly(trial: TrialSamples, layout: McapLayout, extra: bool) -> None:
    buffer = io.BytesIO()
    write_mcap(buffer, trial, layout, extra_channels=extra)
    buffer.seek(0)
    _assert_same(read_trial(buffer), trial)


@SETTINGS
@given(trial=trials())
def test_random_valid_csv_round_trips_exactly(trial: TrialSamples) -> None:
    buffer = io.BytesIO()
    write_csv(buffer, trial)
    buffer.seek(0)
    _assert_same(read_trial(buffer), trial)


@cache
def _valid_files() -> tuple[bytes, ...]:
    rng = np.random.default_rng(9)
    n = 300
    t_s = (np.arange(n) * 2_000_000) / 1e9
    signals: dict[str, np.ndarray] = {name: rng.normal(size=n) for name in REQUIRED_FIELDS}
    signals["gait_phase"] = np.array(["swing_flexion"] * n, dtype=object)
    trial = TrialSamples(t_s=t_s, signals=signals)
    files = []
    for layout in (McapLayout(chunk_size_bytes=4_000), McapLayout(compression="lz4", encoding="both", block_samples=40),
                   McapLayout(chunked=False, compression="none", encoding="both", block_samples=60, shuffle_seed=1),
                   McapLayout(compression="none", encoding="block", block_samples=25, summary=False)):
        buffer = io.BytesIO()
        write_mcap(buffer, trial, layout)
        files.append(buffer.getvalue())
    buffer = io.BytesIO()
    write_csv(buffer, trial)
    files.append(buffer.getvalue())
    return tuple(files)


def _read_or_log_format_error(data: bytes) -> None:
    try:
        read_trial(io.BytesIO(data), name="mutant")
    except LogFormatError as error:
        assert error.code and error.where.get("file") == "mutant"


@DAMAGE_SETTINGS
@given(which=st.integers(0, 4), cut=st.floats(0, 1, exclude_max=True))
def test_truncated_logs_only_raise_log_format_error(which: int, cut: float) -> None:
    data = _valid_files()[which]
    _read_or_log_format_error(data[: int(cut * len(data))])


@DAMAGE_SETTINGS
@given(which=st.integers(0, 4), edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255),
                                                         st.sampled_from(["set", "insert", "delete"])),
                                               min_size=1, max_size=6))
def test_mutated_logs_only_raise_log_format_error(which: int, edits: list[tuple[float, int, str]]) -> None:
    data = bytearray(_valid_files()[which])
    for where, value, kind in edits:
        i = int(where * len(data))
        if kind == "set":
            data[i] = value
        elif kind == "insert":
            data[i:i] = bytes([value])
        elif len(data) > 1:
            del data[i]
    _read_or_log_format_error(bytes(data))


@DAMAGE_SETTINGS
@given(data=st.binary(max_size=600), mcap_prefix=st.booleans())
def test_random_bytes_only_raise_log_format_error(data: bytes, mcap_prefix: bool) -> None:
    _read_or_log_format_error((b"\x89MCAP0\r\n" if mcap_prefix else b"") + data)
