"""Optimal regeneration (the dissertation's Appendices I-II): the servo problem solved exactly,
one swing phase by shooting, and a full parameter suggestion (two phases x three speeds), each
once compiled; beside the shooting, the same phase by direct transcription (20 segments, scipy's
L-BFGS-B), the independent method, as its peer.  Run: `python benchmarks/bench_optimal.py`.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

from regenlab_core.optimal.servo import solve_servo
from regenlab_core.optimal.suggest import suggest_parameters
from regenlab_core.optimal.swing import PHASES, reference_phase, solve_swing_phase, transcribe_swing_phase
from regenlab_schema.optimal import ServoProblem

REPEATS = 5
SERVO = ServoProblem(inertia_kg_m2=2e-4, friction_nms_rad=1e-4, torque_constant_nm_per_a=0.0105, resistance_ohm=0.61,
                     horizon_s=3.0, velocity0_rad_s=300.0)


def _median_s(work: Callable[[], object], repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run() -> list[dict[str, Any]]:
    problems = [reference_phase(speed, phase) for speed in (0.8, 1.0, 1.2) for phase in PHASES]
    solve_swing_phase(problems[0])  # compile
    servo_s = _median_s(lambda: solve_servo(SERVO))
    shooting_s = statistics.median(_median_s(lambda p=p: solve_swing_phase(p)) for p in problems)
    transcription_s = statistics.median(_median_s(lambda p=p: transcribe_swing_phase(p, segments=20), repeats=1)
                                        for p in problems)
    suggestion_s = _median_s(suggest_parameters, repeats=3)
    return [
        {"name": "optimal servo (Appendix I), 201 points, exact", "value": 1000 * servo_s, "unit": "ms"},
        {"name": "optimal swing phase by shooting (Appendix II), median of 6 phases", "value": 1000 * shooting_s,
         "unit": "ms", "peer": "direct transcription", "ratio": shooting_s / transcription_s, "target": "<= 1 s"},
        {"name": "direct transcription, 20 segments, median of 6 phases", "value": 1000 * transcription_s, "unit": "ms"},
        {"name": "suggested parameters: 2 phases x 3 speeds solved, fitted, simulated", "value": suggestion_s,
         "unit": "s", "target": "<= 15 s"},
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
