"""Analysis of a 10-minute 500 Hz trial (300,000 samples): read + gait events + energies.

Targets (core issue): per-sample JSON log <= 3 s, block-encoded twin <= 0.5 s, each also as a
ratio to bare mcap iteration of the same file (goal <= 1.5x), with peak traced memory.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import orjson  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from regenlab_core.analysis import analyze  # noqa: E402
from regenlab_core.logio import McapLayout, read_trial, write_mcap  # noqa: E402
from regenlab_core.synthetic import TrialSpec, generate_trial  # noqa: E402

REPEATS = 3
SAMPLES = 300_000


def _ten_minute_trial():
    spec = TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=170, sample_rate_hz=500.0, seed=7)
    trial = generate_trial(spec)
    samples = trial.samples
    keep = slice(0, min(SAMPLES, len(samples)))
    samples.t_s = samples.t_s[keep]
    samples.signals = {name: values[keep] for name, values in samples.signals.items()}
    return samples


def _median_seconds(work) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _bare_iteration(path: Path) -> None:
    with open(path, "rb") as stream:
        for _schema, _channel, message in make_reader(stream).iter_messages():
            message.data  # noqa: B018 - touch every message


def _bare_iteration_json(path: Path) -> None:
    """Bare iteration plus orjson.loads of every message: the floor of any JSON-decoding reader."""
    with open(path, "rb") as stream:
        for _schema, _channel, message in make_reader(stream).iter_messages():
            orjson.loads(message.data)


def _peak_mib(work) -> float:
    tracemalloc.start()
    work()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def run() -> list[dict]:
    samples = _ten_minute_trial()
    figures = []
    with tempfile.TemporaryDirectory() as folder:
        for encoding, target_s in (("per_sample", 3.0), ("block", 0.5)):
            path = Path(folder) / f"trial_{encoding}.mcap"
            write_mcap(path, samples, McapLayout(encoding=encoding, compression="zstd"))

            def full() -> None:
                analyze(read_trial(path))

            ours = _median_seconds(full)
            bare = _median_seconds(lambda: _bare_iteration(path))
            figures.append(
                {
                    "name": f"analyze 10 min 500 Hz ({len(samples):,} samples), {encoding}",
                    "value": ours,
                    "unit": "s",
                    "peer": "bare mcap iteration",
                    "ratio": ours / bare,
                    "target": f"<= {target_s} s, ratio goal <= 1.5",
                }
            )
            json_floor = _median_seconds(lambda: _bare_iteration_json(path))
            figures.append(
                {"name": f"bare mcap iteration + orjson.loads only, {encoding}", "value": json_floor, "unit": "s",
                 "peer": "bare mcap iteration", "ratio": json_floor / bare,
                 "target": "floor of the 1.5x goal for JSON messages"}
            )
            figures.append(
                {"name": f"analyze {encoding}: peak traced memory", "value": _peak_mib(full), "unit": "MiB",
                 "target": f"file {path.stat().st_size / 2**20:.1f} MiB"}
            )
    return figures


if __name__ == "__main__":
    for figure in run():
        print(figure)
