"""Swing-simulator throughput: compiled RK4 batch vs a scipy solve_ivp loop on the same strides,
and the latency of a 20-stride prediction (ideal damper, and the Table 3.2 passive PWM drive) and
of a single swing.

Run: python benchmarks/bench_simulate.py  (one line per figure; `run()` returns them as dicts with
the keys of benchmarks/run.py).  Targets: >= 5,000 swings/s on one core and >= 100x the solve_ivp
loop; a 20-stride prediction well under 100 ms.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from statistics import median  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "worker"), str(ROOT / "schema")]

from regenlab_core import control  # noqa: E402
from regenlab_core.leg import shank_acceleration  # noqa: E402
from regenlab_core.reference_gait import reference_stride  # noqa: E402
from regenlab_core.simulate import SwingInputs, knee_torque_damped, simulate_swing  # noqa: E402
from regenlab_schema import PWM_DRIVE_PRESETS, ControllerParams, DeviceProfile, PwmDriveParams  # noqa: E402

N_STRIDES = 5000
N_IVP = 50
N_STEPS = 450  # ≈ 1 ms steps over a 0.4-0.5 s swing
REPEATS = 5
N_PREDICT = 20
LATENCY_CALLS = 50


def _workload(seed: int = 7) -> tuple[SwingInputs, list[ControllerParams]]:
    rng = np.random.default_rng(seed)
    speeds = np.round(rng.uniform(0.7, 1.4, N_STRIDES), 2)
    cache = {w: SwingInputs.from_reference(reference_stride(float(w))) for w in np.unique(speeds)}
    swings = SwingInputs.stack([cache[w] for w in speeds], n_steps=N_STEPS)
    params = [
        ControllerParams(flexion_gamma1_nms_rad_per_m_s=g, extension_delta_m_nms_rad_per_m_s=d)
        for g, d in zip(rng.uniform(0.8, 1.0, N_STRIDES), rng.uniform(0.6, 1.2, N_STRIDES))
    ]
    return swings, params


def _row(swings: SwingInputs, j: int) -> SwingInputs:
    arrays = [np.asarray(getattr(swings, f))[j] for f in ("t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")]
    scalars = [float(np.asarray(getattr(swings, f))[j]) for f in ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")]
    return SwingInputs(*arrays, *scalars)


def _ivp_swing(swing: SwingInputs, params: ControllerParams, device: DeviceProfile) -> None:
    """The same optimized_swing model through solve_ivp (RK45, rtol 1e-6), peak and stop as events."""
    drive, leg, t, w = device.drive, device.leg, swing.t_s, float(swing.walking_speed_m_s)
    b_mot = float(control.optimized_swing_flexion_damping_motor(swing.initial_knee_angle_rad, w, params, drive))
    state = {"peak": None}

    def rhs(time: float, y: np.ndarray) -> list[float]:
        knee = np.interp(time, t, swing.thigh_angle_rad) - y[0]
        knee_vel = np.interp(time, t, swing.thigh_velocity_rad_s) - y[1]
        if state["peak"] is None:
            b = control.knee_from_motor_damping(b_mot, knee, drive)
        else:
            b = control.optimized_swing_extension_damping_knee(knee, state["peak"], w, params)
        b = control.saturate_knee_damping(b, knee, drive).knee_damping_nms_rad
        tau = knee_torque_damped(knee_vel, b, knee, drive)
        acc = shank_acceleration(y[0], tau, np.interp(time, t, swing.knee_accel_x_m_s2), np.interp(time, t, swing.knee_accel_y_m_s2), leg)
        return [y[1], float(acc)]

    def peak(time: float, y: np.ndarray) -> float:
        return float(np.interp(time, t, swing.thigh_velocity_rad_s) - y[1])

    def stop(time: float, y: np.ndarray) -> float:
        return float(np.interp(time, t, swing.thigh_angle_rad) - y[0])

    peak.terminal, peak.direction = True, -1  # type: ignore[attr-defined]
    stop.terminal, stop.direction = True, -1  # type: ignore[attr-defined]
    y0 = [t[0] * 0 + swing.thigh_angle_rad[0] - swing.initial_knee_angle_rad, swing.thigh_velocity_rad_s[0] - swing.initial_knee_velocity_rad_s]
    first = solve_ivp(rhs, (t[0], t[-1]), y0, events=peak, rtol=1e-6, t_eval=t)
    state["peak"] = float(np.interp(first.t[-1], t, swing.thigh_angle_rad) - first.y[0, -1])
    solve_ivp(rhs, (first.t[-1], t[-1]), first.y[:, -1], events=stop, rtol=1e-6, t_eval=t[t >= first.t[-1]])


def _subset(swings: SwingInputs, n: int) -> SwingInputs:
    return SwingInputs(*(np.asarray(getattr(swings, f))[:n] for f in (
        "t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2",
        "initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")))


def _median_latency_s(swings: SwingInputs, params: object, device: DeviceProfile,
                      drive_model: PwmDriveParams | None = None) -> float:
    simulate_swing(swings, "optimized_swing", device, params, drive_model=drive_model)  # type: ignore[arg-type]
    times = []
    for _ in range(LATENCY_CALLS):
        start = time.perf_counter()
        simulate_swing(swings, "optimized_swing", device, params, drive_model=drive_model)  # type: ignore[arg-type]
        times.append(time.perf_counter() - start)
    return median(times)


def run() -> list[dict[str, object]]:
    device = DeviceProfile()
    swings, params = _workload()
    simulate_swing(_row(swings, 0), "optimized_swing", device, params[0])  # compile or load the cached kernel
    batch_times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        simulate_swing(swings, "optimized_swing", device, params)
        batch_times.append(time.perf_counter() - start)
    per_s = N_STRIDES / median(batch_times)
    ivp_times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for j in range(N_IVP):
            _ivp_swing(_row(swings, j), params[j], device)
        ivp_times.append((time.perf_counter() - start) / N_IVP)
    ivp_per_s = 1.0 / median(ivp_times)
    predict_s = _median_latency_s(_subset(swings, N_PREDICT), params[:N_PREDICT], device)
    pwm = PWM_DRIVE_PRESETS["table3.2"]
    predict_pwm_s = _median_latency_s(_subset(swings, N_PREDICT), params[:N_PREDICT], device, drive_model=pwm)
    single_s = _median_latency_s(_row(swings, 0), params[0], device)
    return [
        {"name": "swing_batch_rk4", "value": per_s, "unit": "swings/s", "peer": "solve_ivp loop", "ratio": per_s / ivp_per_s,
         "target": ">= 5000 swings/s, ratio >= 100", "note": f"{N_STRIDES} swings x {N_STEPS} steps, one core, median of {REPEATS}"},
        {"name": "swing_solve_ivp_loop", "value": ivp_per_s, "unit": "swings/s",
         "note": f"RK45 rtol 1e-6, {N_IVP} swings timed and extrapolated per swing, median of {REPEATS}"},
        {"name": "swing_predict_20_latency", "value": predict_s * 1e3, "unit": "ms", "target": "well under 100 ms",
         "note": f"{N_PREDICT}-stride batch x {N_STEPS} steps, end to end, median of {LATENCY_CALLS}"},
        {"name": "swing_predict_20_latency_pwm_drive", "value": predict_pwm_s * 1e3, "unit": "ms", "target": "well under 100 ms",
         "note": f"as swing_predict_20_latency with the {pwm.name} passive PWM drive (feedforward e_% 0.1 %, M = 5 at every sample)"},
        {"name": "swing_single_latency", "value": single_s * 1e3, "unit": "ms",
         "note": f"one swing x {N_STEPS} steps, end to end, median of {LATENCY_CALLS}"},
    ]


if __name__ == "__main__":
    for row in run():
        ratio = f" (x{row['ratio']:.0f} vs {row['peer']})" if "ratio" in row else ""
        print(f"{row['name']}: {row['value']:.4g} {row['unit']}{ratio} — {row['note']}")
