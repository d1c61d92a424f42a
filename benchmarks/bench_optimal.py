"""Optimal regeneration (the dissertation's Appendices I-II): the servo problem solved exactly,
one swing phase by shooting, and a full parameter suggestion (two phases x three speeds), each
once compiled; beside the shooting, the same phase by direct transcription (20 segments, scipy's
L-BFGS-B), the independent method, as its peer.  Then the same suggestion as the service runs it:
`POST /api/patients/{id}/suggestions` to a real `regenlab serve` (SQLite, its embedded worker
pool), followed on the job's event stream until it succeeded, twice (the first includes the
worker process's first compiled calls); the figure is POST to the last event, with the number of
live progress events the stream carried.  Run: `python benchmarks/bench_optimal.py`.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_service import signed_in_server  # noqa: E402

from regenlab_core.optimal.servo import solve_servo
from regenlab_core.optimal.suggestion import reference_cases, suggestion_record
from regenlab_core.optimal.swing import PHASES, reference_phase, solve_swing_phase, transcribe_swing_phase
from regenlab_schema import ControllerParams, DeviceProfile
from regenlab_schema.optimal import ServoProblem

REPEATS = 5
SPEEDS_M_S = [0.8, 1.0, 1.2]
POOL_RUNS = 2
SERVO = ServoProblem(inertia_kg_m2=2e-4, friction_nms_rad=1e-4, torque_constant_nm_per_a=0.0105, resistance_ohm=0.61,
                     horizon_s=3.0, velocity0_rad_s=300.0)


def _median_s(work: Callable[[], object], repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _followed_suggestion(client: httpx.Client, patient_id: str) -> tuple[float, list[str]]:
    """POST a reference-gait suggestion and follow its job's events to the end: (seconds, the
    progress messages seen)."""
    start = time.perf_counter()
    queued = client.post(f"/api/patients/{patient_id}/suggestions", json={"speeds_m_s": SPEEDS_M_S})
    queued.raise_for_status()
    messages: list[str] = []
    with client.stream("GET", f"/api/jobs/{queued.json()['id']}/events") as stream:
        for line in stream.iter_lines():
            if not line.startswith("data:"):
                continue
            job = json.loads(line[5:])
            if job["message"] and (not messages or messages[-1] != job["message"]):
                messages.append(job["message"])
            if job["state"] in ("succeeded", "failed", "cancelled"):
                if job["state"] != "succeeded":
                    raise RuntimeError(f"the suggestion ended {job['state']}: {job['error']}")
                break
    return time.perf_counter() - start, messages


def _through_the_pool() -> tuple[list[float], list[list[str]]]:
    with tempfile.TemporaryDirectory(prefix="regenlab-bench-suggest-") as folder:
        data_dir = Path(folder) / "data"
        with signed_in_server(data_dir, timeout_s=300) as (client, _server, _port):
            patient = client.post("/api/patients", json={"code": "BENCH-1", "body_mass_kg": 80, "side": "left"})
            patient.raise_for_status()
            runs = [_followed_suggestion(client, patient.json()["id"]) for _ in range(POOL_RUNS)]
    return [seconds for seconds, _ in runs], [messages for _, messages in runs]


def run() -> list[dict[str, Any]]:
    problems = [reference_phase(speed, phase) for speed in (0.8, 1.0, 1.2) for phase in PHASES]
    solve_swing_phase(problems[0])  # compile
    servo_s = _median_s(lambda: solve_servo(SERVO))
    shooting_s = statistics.median(_median_s(lambda p=p: solve_swing_phase(p)) for p in problems)
    transcription_s = statistics.median(_median_s(lambda p=p: transcribe_swing_phase(p, segments=20), repeats=1)
                                        for p in problems)
    suggestion_s = _median_s(lambda: suggestion_record(reference_cases((0.8, 1.0, 1.2)), DeviceProfile(),
                                                       ControllerParams()), repeats=3)
    pool_s, seen = _through_the_pool()
    for k, messages in enumerate(seen, start=1):
        print(f"progress seen live, run {k} of the suggestion through the pool:", *messages, sep="\n  ")
    return [
        {"name": "optimal servo (Appendix I), 201 points, exact", "value": 1000 * servo_s, "unit": "ms"},
        {"name": "optimal swing phase by shooting (Appendix II), median of 6 phases", "value": 1000 * shooting_s,
         "unit": "ms", "peer": "direct transcription", "ratio": shooting_s / transcription_s, "target": "<= 1 s"},
        {"name": "direct transcription, 20 segments, median of 6 phases", "value": 1000 * transcription_s, "unit": "ms"},
        {"name": "suggested parameters: 2 phases x 3 speeds solved, fitted, simulated", "value": suggestion_s,
         "unit": "s", "target": "<= 15 s"},
        {"name": f"suggestion through the worker pool (POST to succeeded, regenlab serve), first run "
                 f"({len(seen[0])} progress messages seen live)", "value": pool_s[0], "unit": "s", "target": "<= 15 s"},
        {"name": f"suggestion through the worker pool, run {POOL_RUNS} ({len(seen[-1])} progress messages seen live)",
         "value": pool_s[-1], "unit": "s", "target": "<= 15 s"},
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
