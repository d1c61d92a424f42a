"""The CSV alternative of the log contract: a `t_s` column plus the state field names.

Read as a stream of rows in batches; numeric cells must parse as finite floats, text
columns (`gait_phase`, `controller`) are kept as strings, unknown columns are ignored.
"""

from __future__ import annotations

import csv
import io
import os
from typing import BinaryIO, Iterator

import numpy as np

from ..errors import LogFormatError
from ..samples import TrialSamples
from .columns import (
    KNOWN_FIELDS,
    NUMERIC_FIELDS,
    TEXT_FIELDS,
    Batch,
    ColumnStore,
    FloatArray,
    check_strictly_increasing,
    fmt_t,
)

CSV_CHANNEL = "csv"
_BATCH_ROWS = 8192


def parse_header(first_line: str) -> list[str] | None:
    """Column names when `first_line` is a CSV header with a `t_s` column, else None."""
    try:
        names = next(csv.reader([first_line.lstrip("\ufeff")]))
    except (csv.Error, StopIteration):
        return None
    names = [name.strip() for name in names]
    return names if "t_s" in names else None


def read_csv(text: io.TextIOBase, file: str, max_samples: int) -> tuple[ColumnStore, list[str]]:
    """Stream a CSV log into a column store; returns it with warnings (ignored columns)."""
    reader = csv.reader(text)
    header = _header(reader, file)
    wanted = {name: i for i, name in enumerate(header) if name in KNOWN_FIELDS or name == "t_s"}
    store = ColumnStore(file=file, max_samples=max_samples)
    last_t: float | None = None
    for rows, lines in _row_batches(reader, len(header), file):
        batch = _batch(rows, lines, wanted, file)
        _check_order(batch.t_s, last_t, lines, file)
        last_t = float(batch.t_s[-1])
        store.add(batch)
    ignored = [name for name in header if name not in wanted]
    return store, ([f"ignored CSV columns: {', '.join(ignored)}"] if ignored else [])


def _header(reader: "csv._reader", file: str) -> list[str]:
    try:
        header = [name.strip().lstrip("\ufeff") for name in next(reader)]
    except (StopIteration, csv.Error, UnicodeDecodeError) as error:
        raise LogFormatError("bad_csv", f"unreadable CSV header: {error}", file=file, line=1) from None
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise LogFormatError("bad_csv", f"column {name} appears twice in the header", file=file, line=1,
                                 column=name)
        seen.add(name)
    return header


def _row_batches(reader: "csv._reader", width: int, file: str) -> Iterator[tuple[list[list[str]], list[int]]]:
    rows: list[list[str]] = []
    lines: list[int] = []
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except UnicodeDecodeError:
            raise LogFormatError("bad_csv", f"line {reader.line_num + 1} is not UTF-8 text", file=file,
                                 line=reader.line_num + 1) from None
        except csv.Error as error:
            raise LogFormatError("bad_csv", f"line {reader.line_num}: {error}", file=file,
                                 line=reader.line_num) from None
        if not row:
            continue
        if len(row) != width:
            raise LogFormatError("bad_csv", f"line {reader.line_num} has {len(row)} cells, the header has {width}",
                                 file=file, line=reader.line_num)
        rows.append(row)
        lines.append(reader.line_num)
        if len(rows) >= _BATCH_ROWS:
            yield rows, lines
            rows, lines = [], []
    if rows:
        yield rows, lines


def _batch(rows: list[list[str]], lines: list[int], wanted: dict[str, int], file: str) -> Batch:
    columns = list(zip(*rows))
    t_s = _floats(columns[wanted["t_s"]], "t_s", lines, file)
    numeric = {name: _floats(columns[wanted[name]], name, lines, file) for name in NUMERIC_FIELDS if name in wanted}
    text = {name: list(columns[wanted[name]]) for name in TEXT_FIELDS if name in wanted}
    for name, values in numeric.items():
        _check_finite(values, name, t_s, lines, file)
    _check_finite(t_s, "t_s", t_s, lines, file)
    return Batch(t_s=t_s, numeric=numeric, text=text, channel=CSV_CHANNEL)


def _floats(cells: tuple[str, ...], name: str, lines: list[int], file: str) -> FloatArray:
    try:
        return np.array(list(map(float, cells)), dtype=np.float64)
    except ValueError:
        for cell, line in zip(cells, lines):
            try:
                float(cell)
            except ValueError:
                raise LogFormatError(
                    "bad_csv", f"line {line}, column {name}: {cell!r} is not a number", file=file, line=line,
                    column=name,
                ) from None
        raise


def _check_finite(values: FloatArray, name: str, t_s: FloatArray, lines: list[int], file: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.shape[0]:
        i = int(bad[0])
        t = float(t_s[i])
        raise LogFormatError(
            "non_finite", f"non-finite value in field {name} at t = {fmt_t(t)} (line {lines[i]})",
            file=file, field=name, t_s=t, line=lines[i],
        )


def _check_order(t_s: FloatArray, last_t: float | None, lines: list[int], file: str) -> None:
    joined = t_s if last_t is None else np.concatenate(([last_t], t_s))
    offset = 0 if last_t is None else 1
    step = np.diff(joined)
    bad = np.flatnonzero(step <= 0)
    if bad.shape[0]:
        line = lines[int(bad[0]) + 1 - offset]
        check_strictly_increasing(joined, file, CSV_CHANNEL, line=line)


def write_csv(target: str | os.PathLike[str] | BinaryIO | io.TextIOBase, samples: TrialSamples) -> None:
    """Write `samples` as a CSV log: `t_s` then every signal, floats in round-trip notation."""
    names = list(samples.signals)
    if isinstance(target, (str, os.PathLike)):
        with open(target, "w", encoding="utf-8", newline="") as text:
            _write_rows(text, samples, names)
    elif isinstance(target, io.TextIOBase):
        _write_rows(target, samples, names)
    else:
        text = io.TextIOWrapper(target, encoding="utf-8", newline="", write_through=True)
        try:
            _write_rows(text, samples, names)
        finally:
            text.detach()


def _write_rows(text: io.TextIOBase, samples: TrialSamples, names: list[str]) -> None:
    writer = csv.writer(text)  # "\r\n" rows: a text cell holding either character then gets quoted
    writer.writerow(["t_s", *names])
    columns = [samples.t_s.tolist(), *(samples.signals[name].tolist() for name in names)]
    writer.writerows(zip(*columns))
