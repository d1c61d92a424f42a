"""Prediction on recorded strides (target: a change answered within 150 ms in the browser for a
20-stride trial, the server's p95 <= 100 ms).

Generated 500 Hz trials of 20 and 100 complete strides (0.8, 1.0, 1.1 and 1.2 m/s, the three
controllers in turn every 5 strides), each written with per-sample and with block messages,
are uploaded to a real `regenlab serve` process (SQLite, embedded workers, its default HTTP
workers) and analysed by its job system; then `POST /api/trials/{id}/predict` is timed on
loopback, every request with another γ1 as a tuning session sends them, after warm-up calls
that leave each HTTP worker holding the trial's prediction basis (the first request's latency,
which builds it from the stored records and the column cache, is its own figure).  p50 and p95
of the wall-clock latency, the whole answer received.  In-process, on the same log: the share
of `predict_basis` spent in the swing simulation (`simulate_swing`) — the rest is the stride
records, warnings and summary.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_compare import _upload_and_analyse  # noqa: E402
from bench_service import signed_in_server  # noqa: E402

from regenlab_core import predict as predict_module  # noqa: E402
from regenlab_core.analysis import analyze  # noqa: E402
from regenlab_core.logio import McapLayout, write_mcap  # noqa: E402
from regenlab_core.synthetic import TrialSpec, generate_trial  # noqa: E402
from regenlab_schema import ControllerParams  # noqa: E402

SPEEDS_M_S = (0.8, 1.0, 1.1, 1.2)
STRIDES = (20, 100)
ENCODINGS = ("per_sample", "block")
REPEATS = 60
WARM_UP = 8  #: requests before timing: enough that every HTTP worker has built the basis
SIMULATOR_REPEATS = 30


def _gamma1(k: int) -> dict[str, float]:
    """The k-th request's parameters: γ1 of (5.7) swept around Table 5.3's 0.9, never twice the same."""
    return {"flexion_gamma1_nms_rad_per_m_s": 0.6 + 0.6 * ((k * 0.618034) % 1.0)}


def _trial(folder: Path, strides: int, encoding: str) -> tuple[Path, Any]:
    spec = TrialSpec(speeds_m_s=SPEEDS_M_S, strides_per_speed=strides // len(SPEEDS_M_S), switch_every=5,
                     seed=40 + strides)
    samples = generate_trial(spec).samples
    path = folder / f"walk_{strides}_{encoding}.mcap"
    write_mcap(path, samples, McapLayout(encoding=encoding, compression="zstd"))
    analysis = analyze(samples)
    if len(analysis.strides) != strides:
        raise RuntimeError(f"{path.name}: {len(analysis.strides)} complete strides, not {strides}")
    return path, (samples, analysis)


def _simulator_share(samples: Any, analysis: Any) -> float:
    """Time in `simulate_swing` / time in `predict_basis`, over SIMULATOR_REPEATS predictions."""
    numeric = {"t_s": samples.t_s, **{name: v for name, v in samples.signals.items() if v.dtype != object}}
    basis = predict_module.prediction_basis(numeric, [s.to_dict() for s in analysis.strides], samples.device)
    simulate, spent = predict_module.simulate_swing, [0.0]

    def timed(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return simulate(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - start

    predict_module.predict_basis(basis, ControllerParams())  # compiled code loaded
    predict_module.simulate_swing = timed
    try:
        start = time.perf_counter()
        for k in range(SIMULATOR_REPEATS):
            predict_module.predict_basis(basis, ControllerParams(**_gamma1(k)))
        total = time.perf_counter() - start
    finally:
        predict_module.simulate_swing = simulate
    return spent[0] / total


def _percentile_ms(times_s: list[float], q: int) -> float:
    return 1000.0 * statistics.quantiles(times_s, n=100, method="inclusive")[q - 1]


def _timed_predictions(client: httpx.Client, trial_id: str, strides: int) -> dict[str, float]:
    def post(k: int) -> float:
        start = time.perf_counter()
        response = client.post(f"/api/trials/{trial_id}/predict", json={"parameters": _gamma1(k)})
        elapsed = time.perf_counter() - start
        response.raise_for_status()
        if len(response.json()["strides"]) != strides:
            raise RuntimeError(f"predicted {len(response.json()['strides'])} strides, not {strides}")
        return elapsed

    first = post(0)
    for k in range(1, WARM_UP):
        post(k)
    times = [post(WARM_UP + k) for k in range(REPEATS)]
    return {"first_ms": 1000.0 * first, "p50_ms": _percentile_ms(times, 50), "p95_ms": _percentile_ms(times, 95)}


def run() -> list[dict]:
    figures: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="regenlab-bench-predict-") as folder:
        trials = {(n, encoding): _trial(Path(folder), n, encoding) for n in STRIDES for encoding in ENCODINGS}
        shares = {key: _simulator_share(*made) for key, (_, made) in trials.items()}
        data_dir = Path(folder) / "data"
        with signed_in_server(data_dir, timeout_s=120) as (client, _server, _port):
            ids = {key: _upload_and_analyse(client, path) for key, (path, _) in trials.items()}
            for (n, encoding), trial_id in ids.items():
                latency = _timed_predictions(client, trial_id, n)
                what = f"POST /api/trials/{{id}}/predict, {n} strides, {encoding.replace('_', '-')} log"
                target = {"p95_ms": "<= 100 ms (20 strides)"} if n == 20 else {}
                figures += [
                    {"name": f"{what}: p50 (loopback, regenlab serve)", "value": latency["p50_ms"], "unit": "ms"},
                    {"name": f"{what}: p95", "value": latency["p95_ms"], "unit": "ms",
                     **({"target": target["p95_ms"]} if target else {})},
                    {"name": f"{what}: first request (builds the basis)", "value": latency["first_ms"],
                     "unit": "ms"},
                    {"name": f"{what}: simulator share of predict_basis (in-process)",
                     "value": 100.0 * shares[(n, encoding)], "unit": "%"},
                ]
    return figures


if __name__ == "__main__":
    for figure in run():
        print(figure)
