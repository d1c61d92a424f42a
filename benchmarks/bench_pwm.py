"""Passive PWM drive throughput: vectorised damping z(u, ω) (3.15) against a plain-numpy
evaluation of the same closed form, single warm-started Newton feedforward calls (3.17)–(3.19)
against scipy.optimize.brentq per call, and the 400 × 130 lookup table of section 4.4.2.

Run: python benchmarks/bench_pwm.py  (one line per figure; `run()` returns them as dicts with
the keys of benchmarks/run.py).  Targets: >= 100,000 z evaluations/s on one core, >= 20,000
feedforward calls/s, table generation <= 2 s.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from statistics import median  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "worker"), str(ROOT / "schema")]

from regenlab_core.pwm.averaged import SwitchingCircuit, damping, operating_point_kernel  # noqa: E402
from regenlab_core.pwm.inversion import FeedforwardInverter  # noqa: E402
from regenlab_core.pwm.lookup import TableAxes, build_table  # noqa: E402
from regenlab_schema import PWM_DRIVE_PRESETS  # noqa: E402

PARAMS = PWM_DRIVE_PRESETS["table3.2"]
N_POINTS = 200_000
N_CALLS = 20_000
N_BRENTQ = 2_000
REPEATS = 5


def _median_s(work: Callable[[], object], repeats: int = REPEATS) -> float:
    work()  # compile or load cached kernels, warm caches
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return median(times)


def numpy_damping(u: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """The closed form of averaged.py ((3.8)–(3.15)) written with whole-array numpy operations."""
    k, inductance, r_p, r_r, clamp_v, _supply_v, period = SwitchingCircuit.from_params(PARAMS).as_tuple()
    speed = np.maximum(np.abs(omega), 1e-6)
    lam_p, lam_r = inductance / r_p, inductance / r_r
    f_p, f_r = k * speed / inductance, (k * speed - clamp_v) / inductance
    t_p = u * period
    t_r = period - t_p
    peak = lam_p * f_p * -np.expm1(-t_p / lam_p)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_n = np.where(f_r < 0.0, lam_r * np.log1p(peak / (lam_r * -np.where(f_r < 0.0, f_r, -1.0))), np.inf)

    def charge(t, start, lam, f):
        return lam * f * t - lam * (start - lam * f) * np.expm1(-t / lam)

    discontinuous = (charge(t_p, 0.0, lam_p, f_p) + charge(np.minimum(t_n, t_r), peak, lam_r, f_r)) / period
    e_p, e_r = np.exp(-t_p / lam_p), np.exp(-t_r / lam_r)
    into_r = (lam_p * f_p * (1.0 - e_p) + e_p * lam_r * f_r * (1.0 - e_r)) / (1.0 - e_p * e_r)
    into_p = e_r * into_r + lam_r * f_r * (1.0 - e_r)
    continuous = (charge(t_p, into_p, lam_p, f_p) + charge(t_r, into_r, lam_r, f_r)) / period
    current = np.where(t_n <= t_r, np.where(peak > 0.0, discontinuous, 0.0), continuous)
    return k * current / speed


def _feedforward_reference() -> tuple[np.ndarray, np.ndarray]:
    """Fig 3.9 (a) style: 5 %–85 % of the maximum damping at 0.5 Hz, 350 rad/s, 1 kHz calls."""
    t_s = np.arange(N_CALLS) / 1000.0
    omega = np.full(N_CALLS, 350.0)
    targets = (0.45 + 0.40 * np.sin(2 * np.pi * 0.5 * t_s)) * damping(1.0, 350.0, PARAMS)
    return targets, omega


def _newton_calls(targets: list[float], omega: list[float]) -> None:
    inverter = FeedforwardInverter(PARAMS)
    update = inverter.update
    for target, speed in zip(targets, omega):
        update(target, speed)


def _brentq_calls(targets: list[float], omega: list[float]) -> None:
    k, inductance, r_p, r_r, clamp_v, _supply_v, period = SwitchingCircuit.from_params(PARAMS).as_tuple()
    for target, speed in zip(targets, omega):
        def error(u: float) -> float:
            current = operating_point_kernel(u, speed, k, inductance, r_p, r_r, clamp_v, period)[0]
            return k * current / speed - target

        brentq(error, 0.0, 1.0, xtol=1e-9)


def run() -> list[dict[str, object]]:
    rng = np.random.default_rng(2)
    u = rng.uniform(0.0, 1.0, N_POINTS)
    omega = rng.uniform(0.0, 3000.0, N_POINTS)
    assert np.allclose(numpy_damping(u, omega), damping(u, omega, PARAMS), rtol=1e-9, atol=1e-15)
    ours_z = N_POINTS / _median_s(lambda: damping(u, omega, PARAMS))
    peer_z = N_POINTS / _median_s(lambda: numpy_damping(u, omega))

    targets, speeds = _feedforward_reference()
    target_list, speed_list = targets.tolist(), speeds.tolist()
    ours_ff = N_CALLS / _median_s(lambda: _newton_calls(target_list, speed_list))
    peer_ff = N_BRENTQ / _median_s(lambda: _brentq_calls(target_list[:N_BRENTQ], speed_list[:N_BRENTQ]), repeats=3)

    table_s = _median_s(lambda: build_table(PARAMS, TableAxes(), report_density=0))
    report_s = _median_s(lambda: build_table(PARAMS, TableAxes()), repeats=3)
    return [
        {"name": "pwm_damping_vectorised", "value": ours_z, "unit": "evaluations/s", "peer": "numpy closed form",
         "ratio": ours_z / peer_z, "target": ">= 100000 evaluations/s",
         "note": f"{N_POINTS} random (u, ω) points, table3.2, one core, median of {REPEATS}"},
        {"name": "pwm_damping_numpy_peer", "value": peer_z, "unit": "evaluations/s",
         "note": "the same closed form as whole-array numpy expressions"},
        {"name": "pwm_feedforward_newton_calls", "value": ours_ff, "unit": "calls/s", "peer": "brentq per call",
         "ratio": ours_ff / peer_ff, "target": ">= 20000 calls/s",
         "note": f"{N_CALLS} warm-started FeedforwardInverter.update calls along a 0.5 Hz 5–85 % reference, "
                 "e_% 0.1 %, M = 5"},
        {"name": "pwm_feedforward_brentq_peer", "value": peer_ff, "unit": "calls/s",
         "note": f"scipy.optimize.brentq on [0, 1], xtol 1e-9, numba z(u), {N_BRENTQ} calls"},
        {"name": "pwm_table_400x130_generation", "value": table_s, "unit": "s", "target": "<= 2 s",
         "note": "plane fit + discontinuous duty table, table3.2, median of 5"},
        {"name": "pwm_table_400x130_with_error_report", "value": report_s, "unit": "s",
         "note": "as above plus the accuracy report on a 3x finer grid, median of 3"},
    ]


if __name__ == "__main__":
    for row in run():
        ratio = f" (x{row['ratio']:.1f} vs {row['peer']})" if "ratio" in row else ""
        print(f"{row['name']}: {row['value']:.4g} {row['unit']}{ratio} — {row['note']}")
