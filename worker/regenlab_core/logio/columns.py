"""Column accumulation shared by the MCAP and CSV readers.

Readers hand over batches of samples (times plus one array per field); `ColumnStore` keeps
them in growing float64 buffers, checks that every sample carries the same fields, and at
the end sorts by time and applies the trial-level checks (duplicates, sample rate).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_schema import DeviceProfile

from ..errors import LogFormatError, LogTooLargeError
from ..samples import OPTIONAL_NUMERIC_FIELDS, OPTIONAL_TEXT_FIELDS, REQUIRED_FIELDS, TrialSamples

FloatArray = npt.NDArray[np.float64]

NUMERIC_FIELDS: tuple[str, ...] = REQUIRED_FIELDS + OPTIONAL_NUMERIC_FIELDS
TEXT_FIELDS: tuple[str, ...] = OPTIONAL_TEXT_FIELDS
KNOWN_FIELDS: frozenset[str] = frozenset(NUMERIC_FIELDS + TEXT_FIELDS)
MIN_SAMPLE_RATE_HZ = 100.0


def fmt_t(t_s: float) -> str:
    """A sample time as it appears in messages."""
    return f"{t_s:.6f} s"


@dataclass(frozen=True)
class Batch:
    """Consecutive samples from one place of a log, all carrying the same fields."""

    t_s: FloatArray
    numeric: dict[str, FloatArray]
    text: dict[str, list[str]]
    channel: str

    @property
    def fields(self) -> frozenset[str]:
        return frozenset(self.numeric) | frozenset(self.text)


class _Pieces:
    """Float64 batches kept as they arrive and joined once at the end (one copy, no regrowth)."""

    def __init__(self) -> None:
        self._parts: list[FloatArray] = []
        self.size = 0

    def extend(self, values: FloatArray) -> None:
        self._parts.append(values)
        self.size += values.shape[0]

    def first(self) -> float:
        return float(self._parts[0][0])

    def array(self) -> FloatArray:
        joined = np.concatenate(self._parts) if self._parts else np.empty(0, dtype=np.float64)
        self._parts = [joined]
        return joined


@dataclass
class ColumnStore:
    """All samples read so far, column by column; more than `max_samples` are refused."""

    file: str
    max_samples: int
    fields: frozenset[str] | None = None
    first_channel: str = ""
    _t: _Pieces = field(default_factory=_Pieces)
    _numeric: dict[str, _Pieces] = field(default_factory=dict)
    _text: dict[str, list[str]] = field(default_factory=dict)
    _intern: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return self._t.size

    def add(self, batch: Batch) -> None:
        if batch.t_s.shape[0] == 0:
            return
        self._check_fields(batch)
        if self._t.size + batch.t_s.shape[0] > self.max_samples:
            raise LogTooLargeError(
                "too_many_samples",
                f"more than {self.max_samples} samples, the most one log may hold (max_samples)",
                file=self.file,
                channel=batch.channel,
                limit_samples=self.max_samples,
            )
        self._t.extend(batch.t_s)
        for name, values in batch.numeric.items():
            self._numeric[name].extend(values)
        intern = self._intern.setdefault
        for name, texts in batch.text.items():
            first = texts[0] if texts else None
            if first is not None and texts[-1] is first and texts.count(first) == len(texts):  # one object repeated
                self._text[name] += [intern(first, first)] * len(texts)
            else:
                self._text[name].extend(map(intern, texts, texts))

    def _check_fields(self, batch: Batch) -> None:
        fields = batch.fields
        if self.fields is None:
            missing = [name for name in REQUIRED_FIELDS if name not in fields]
            if missing:
                self._missing(missing[0], batch.channel, float(batch.t_s[0]))
            self.fields, self.first_channel = fields, batch.channel
            self._numeric = {name: _Pieces() for name in batch.numeric}
            self._text = {name: [] for name in batch.text}
            return
        if fields == self.fields:
            return
        lacking = sorted(self.fields - fields)
        if lacking:
            self._missing(lacking[0], batch.channel, float(batch.t_s[0]))
        extra = sorted(fields - self.fields)[0]
        raise LogFormatError(
            "missing_field",
            f"field {extra} appears at t = {fmt_t(float(batch.t_s[0]))} on {batch.channel} but is missing from "
            f"earlier samples (from t = {fmt_t(self._t.first())} on {self.first_channel})",
            file=self.file,
            channel=self.first_channel,
            field=extra,
            t_s=self._t.first(),
        )

    def _missing(self, name: str, channel: str, t_s: float) -> None:
        raise LogFormatError(
            "missing_field",
            f"missing field {name} on {channel} at t = {fmt_t(t_s)}",
            file=self.file,
            channel=channel,
            field=name,
            t_s=t_s,
        )

    def finish(self, device: DeviceProfile, source: str, warnings: list[str]) -> TrialSamples:
        """Sort by time, check duplicates and sample rate, and hand out the trial."""
        t_s = self._t.array()
        signals: dict[str, np.ndarray] = {name: buf.array() for name, buf in self._numeric.items()}
        signals.update({name: np.fromiter(texts, dtype=object, count=len(texts)) for name, texts in self._text.items()})
        if t_s.shape[0] > 1 and not bool(np.all(t_s[1:] > t_s[:-1])):
            order = np.argsort(t_s, kind="stable")
            t_s = t_s[order]
            signals = {name: values[order] for name, values in signals.items()}
        check_strictly_increasing(t_s, self.file, self.first_channel, sorted_already=True)
        check_sample_rate(t_s, self.file)
        return TrialSamples(t_s=t_s, signals=signals, device=device, source=source, warnings=warnings)


def check_strictly_increasing(
    t_s: FloatArray, file: str, channel: str, *, sorted_already: bool = False, **where: Any
) -> None:
    """`time_backwards` / `duplicate_timestamp` at the first offending sample."""
    if t_s.shape[0] < 2:
        return
    step = np.diff(t_s)
    bad = np.flatnonzero(step <= 0)
    if bad.shape[0] == 0:
        return
    i = int(bad[0])
    t_bad = float(t_s[i + 1])
    if step[i] == 0:
        raise LogFormatError(
            "duplicate_timestamp",
            f"two samples at t = {fmt_t(t_bad)}" + ("" if sorted_already else f" in {channel}"),
            file=file,
            channel=channel,
            t_s=t_bad,
            **where,
        )
    raise LogFormatError(
        "time_backwards",
        f"time goes backwards at t = {fmt_t(t_bad)} (previous sample at {fmt_t(float(t_s[i]))}) in {channel}",
        file=file,
        channel=channel,
        t_s=t_bad,
        **where,
    )


def check_sample_rate(t_s: FloatArray, file: str) -> None:
    """At least two samples and a median sample rate of `MIN_SAMPLE_RATE_HZ`."""
    n = t_s.shape[0]
    if n == 0:
        raise LogFormatError("no_samples", "the log holds no samples", file=file)
    if n < 2:
        raise LogFormatError(
            "sample_rate_too_low",
            f"only one sample (t = {fmt_t(float(t_s[0]))}); a sample rate of at least "
            f"{MIN_SAMPLE_RATE_HZ:g} Hz needs two or more",
            file=file,
        )
    rate_hz = 1.0 / float(np.median(np.diff(t_s)))
    if rate_hz < MIN_SAMPLE_RATE_HZ:
        raise LogFormatError(
            "sample_rate_too_low",
            f"sample rate {rate_hz:.3g} Hz is below the {MIN_SAMPLE_RATE_HZ:g} Hz needed",
            file=file,
            t_s=float(t_s[0]),
        )
