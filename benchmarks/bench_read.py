"""Read speed of trial logs: `read_trial` against bare MCAP iteration of the same file.

A 10-minute 500 Hz trial (300,000 samples: every required field and a few optional ones,
synthetic gait-like values) is written per-sample (zstd, chunked) and as its block twin.
Each time is the median of 7 runs, ours and the bare iteration's taken in turn (so a VM
that slows down midway slows both alike).  Run: `python benchmarks/bench_read.py`.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any, Callable

import numpy as np
from mcap.reader import make_reader

from regenlab_core.logio import McapLayout, read_trial, write_mcap
from regenlab_core.samples import REQUIRED_FIELDS, TrialSamples

RATE_HZ = 500
DURATION_S = 600
RUNS = 7


def synthetic_trial(n: int = RATE_HZ * DURATION_S) -> TrialSamples:
    """Gait-like signals at 1 stride/s (values only need to be plausible floats)."""
    t_s = np.arange(n, dtype=np.int64) * (1_000_000_000 // RATE_HZ) / 1e9
    phase = 2 * np.pi * t_s
    rng = np.random.default_rng(7)
    signals: dict[str, np.ndarray] = {
        name: np.sin(phase + k) + 0.01 * rng.standard_normal(n) for k, name in enumerate(REQUIRED_FIELDS)
    }
    signals["thigh_angle_rad"] = 0.4 * np.sin(phase)
    signals["motor_velocity_rad_s"] = 300 * np.cos(phase)
    signals["commanded_damping_nms_rad"] = np.abs(np.sin(phase))
    signals["gait_phase"] = np.where(np.sin(phase) > 0, "stance_support", "swing_flexion").astype(object)
    signals["controller"] = np.full(n, "baseline", dtype=object)
    return TrialSamples(t_s=t_s, signals=signals)


def _paired_medians_s(ours: Callable[[], Any], peer: Callable[[], Any]) -> tuple[float, float]:
    """Median wall time of each action over RUNS runs, the two run in turn."""
    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(RUNS):
        for action, spent in zip((ours, peer), times):
            start = time.perf_counter()
            action()
            spent.append(time.perf_counter() - start)
    return statistics.median(times[0]), statistics.median(times[1])


def _bare_iteration(path: Path) -> None:
    with open(path, "rb") as stream:
        for _schema, _channel, message in make_reader(stream).iter_messages():
            _ = message.data


def _peak_mib(action: Callable[[], Any]) -> float:
    tracemalloc.start()
    try:
        action()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def _figures(label: str, path: Path) -> list[dict[str, Any]]:
    ours, bare = _paired_medians_s(lambda: read_trial(path), lambda: _bare_iteration(path))
    peak = _peak_mib(lambda: read_trial(path))
    size_mib = path.stat().st_size / 2**20
    return [
        {"name": f"read_trial_{label}", "value": ours, "unit": "s", "peer": f"mcap_iter_{label}", "ratio": ours / bare},
        {"name": f"mcap_iter_{label}", "value": bare, "unit": "s", "peer": None, "ratio": None},
        {"name": f"read_trial_{label}_peak_memory", "value": peak, "unit": "MiB", "peer": f"file_size_{label}",
         "ratio": peak / size_mib},
        {"name": f"file_size_{label}", "value": size_mib, "unit": "MiB", "peer": None, "ratio": None},
    ]


def run() -> list[dict[str, Any]]:
    """Every figure as {name, value, unit, peer, ratio} (ratio = value / peer's value)."""
    trial = synthetic_trial()
    results: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, encoding in (("per_sample", "per_sample"), ("block", "block")):
            path = Path(tmp) / f"trial_{label}.mcap"
            write_mcap(path, trial, McapLayout(encoding=encoding, compression="zstd", chunked=True))
            results += _figures(label, path)
    return results


def main() -> int:
    print(f"trial: {DURATION_S} s at {RATE_HZ} Hz = {RATE_HZ * DURATION_S} samples; median of {RUNS} runs", flush=True)
    for row in run():
        ratio = f"  ({row['ratio']:.2f}x {row['peer']})" if row["ratio"] is not None else ""
        print(f"{row['name']:<34} {row['value']:9.3f} {row['unit']}{ratio}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
