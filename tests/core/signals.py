"""Analytic walking trials for the gait and energy tests.

Each stride of duration T starting at heel strike H has closed-form signals:
- axial load: linear ramp 0 -> F_MAX over RAMP_UP_S after H, plateau, linear ramp down to 0
  ending at toe-off H + TOE_OFF_FRACTION·T; 0 in swing.  The load crosses F0 at known times.
- knee angle: 0 until onset H + ONSET_FRACTION·T, a half-cosine rise to PEAK_RAD at
  H + PEAK_FRACTION·T, a quarter-cosine fall to 0 at the next heel strike (hitting full
  extension with a nonzero impact velocity); the knee velocity is the exact derivative.
- shank velocity: −SHANK_STANCE_RAD_S over stance, +SHANK_SWING_RAD_S in swing.
- motor current: a damping current −C·θ̇ in flexion and extension.
- battery current: BATTERY_BASE_A + BATTERY_WAVE_A·sin(2πt/BATTERY_PERIOD_S) at BATTERY_V.
The log starts LEAD_S before the first heel strike (end of a swing) and runs TAIL_S past
the last one (in stance), so both ends hold a partial stride.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from regenlab_core.samples import TrialSamples
from regenlab_schema import DeviceProfile

FloatArray = npt.NDArray[np.float64]

F_MAX_N = 800.0
RAMP_UP_S = 0.04
RAMP_DOWN_S = 0.06
TOE_OFF_FRACTION = 0.6
ONSET_FRACTION = 0.45
PEAK_FRACTION = 0.72
PEAK_RAD = math.radians(60.0)
SHANK_STANCE_RAD_S = 1.1
SHANK_SWING_RAD_S = 2.5
DAMPING_CURRENT_A_S_PER_RAD = 0.4
BATTERY_V = 16.0
BATTERY_BASE_A = 0.3
BATTERY_WAVE_A = 0.2
BATTERY_PERIOD_S = 0.77
CARRIER_A = 1.0
RING_A = 0.25
LEAD_S = 0.3
TAIL_S = 0.4


@dataclass(frozen=True)
class TrialTruth:
    """Closed-form event times of every stride start (last entry: the final heel strike)."""

    heel_strike_s: FloatArray
    """Heel strikes: H (start of loading)."""
    heel_f0_s: FloatArray
    """Times the load rises through F0 = 20 N."""
    toe_off_f0_s: FloatArray
    """Times the load falls through F0 (one per complete stride)."""
    onset_s: FloatArray
    peak_s: FloatArray
    stance_flexion_3deg_s: FloatArray
    """Times the knee rises through 3 degrees."""


def fall_rate_rad_s(period: FloatArray | float) -> FloatArray | float:
    """ω of the quarter-cosine extension θ = PEAK_RAD·cos(ω(τ − peak)), which reaches full
    extension at the next heel strike with the impact velocity −PEAK_RAD·ω."""
    return 0.5 * math.pi / ((1.0 - PEAK_FRACTION) * period)


def _knee(tau: FloatArray, period: FloatArray) -> tuple[FloatArray, FloatArray]:
    onset, peak = ONSET_FRACTION * period, PEAK_FRACTION * period
    rise = (tau >= onset) & (tau < peak)
    fall = tau >= peak
    theta = np.zeros_like(tau)
    velocity = np.zeros_like(tau)
    w_rise = math.pi / (peak - onset)
    w_fall = fall_rate_rad_s(period)
    theta = np.where(rise, 0.5 * PEAK_RAD * (1 - np.cos(w_rise * (tau - onset))), theta)
    velocity = np.where(rise, 0.5 * PEAK_RAD * w_rise * np.sin(w_rise * (tau - onset)), velocity)
    theta = np.where(fall, PEAK_RAD * np.cos(w_fall * (tau - peak)), theta)
    velocity = np.where(fall, -PEAK_RAD * w_fall * np.sin(w_fall * (tau - peak)), velocity)
    return theta, velocity


def _load(tau: FloatArray, period: FloatArray) -> FloatArray:
    toe = TOE_OFF_FRACTION * period
    up = F_MAX_N * tau / RAMP_UP_S
    down = F_MAX_N * (toe - tau) / RAMP_DOWN_S
    return np.clip(np.minimum(up, down), 0.0, F_MAX_N)


def gait_trial(
    durations_s: Sequence[float],
    *,
    sample_rate_hz: float = 500.0,
    controllers: Sequence[str] | None = None,
    with_clutch: bool = False,
    gait_phase_delay_s: float | None = None,
    device: DeviceProfile | None = None,
) -> tuple[TrialSamples, TrialTruth]:
    """A trial of len(durations_s) complete strides plus partial ones at both ends.

    `controllers`: one label per complete stride (the tail gets the last one).
    `gait_phase_delay_s`: also log `gait_phase`, marking stance flexion from
    onset + delay (so a test can tell it from the kinematic onset).
    """
    periods = np.asarray(durations_s, dtype=np.float64)
    heel = LEAD_S + np.concatenate(([0.0], np.cumsum(periods)))
    t = np.arange(0.0, heel[-1] + TAIL_S, 1.0 / sample_rate_hz)
    j = np.searchsorted(heel, t, side="right") - 1
    # the lead is the end of a stride like the first one, the tail the start of one like the last
    stride_period = periods[np.clip(j, 0, periods.size - 1)]
    stride_start = np.where(j >= 0, heel[np.maximum(j, 0)], heel[0] - periods[0])
    tau = t - stride_start
    theta, velocity = _knee(tau, stride_period)
    force = _load(tau, stride_period)
    stance = tau < TOE_OFF_FRACTION * stride_period
    signals: dict[str, np.ndarray] = {
        "knee_angle_rad": theta,
        "knee_velocity_rad_s": velocity,
        "shank_angle_rad": np.zeros_like(t),
        "shank_velocity_rad_s": np.where(stance, -SHANK_STANCE_RAD_S, SHANK_SWING_RAD_S),
        "axial_force_n": force,
        "motor_current_a": -DAMPING_CURRENT_A_S_PER_RAD * velocity,
        "battery_current_a": BATTERY_BASE_A + BATTERY_WAVE_A * np.sin(2 * math.pi * t / BATTERY_PERIOD_S),
        "battery_voltage_v": np.full_like(t, BATTERY_V),
    }
    low_gear = tau >= ONSET_FRACTION * stride_period
    if with_clutch:
        signals["clutch_carrier_current_a"] = np.where(low_gear, CARRIER_A, 0.0)
        signals["clutch_ring_current_a"] = np.where(low_gear & (tau < PEAK_FRACTION * stride_period), RING_A, 0.0)
    if controllers is not None:
        labels = np.asarray(list(controllers) + [controllers[-1]], dtype=object)
        signals["controller"] = labels[np.clip(j, 0, periods.size)]
    if gait_phase_delay_s is not None:
        signals["gait_phase"] = _gait_phase(tau, stride_period, gait_phase_delay_s)
    samples = TrialSamples(t_s=t, signals=signals, device=device or DeviceProfile())
    return samples, _truth(heel, periods)


def _gait_phase(tau: FloatArray, period: FloatArray, delay_s: float) -> np.ndarray:
    phase = np.full(tau.shape, "stance_support", dtype=object)
    phase[tau >= ONSET_FRACTION * period + delay_s] = "stance_flexion"
    phase[tau >= TOE_OFF_FRACTION * period] = "swing_flexion"
    phase[tau >= PEAK_FRACTION * period] = "swing_extension"
    return phase


def _truth(heel: FloatArray, periods: FloatArray) -> TrialTruth:
    f0 = 20.0
    start = heel[:-1]
    onset = start + ONSET_FRACTION * periods
    peak = start + PEAK_FRACTION * periods
    w_rise = math.pi / (peak - onset)
    three_deg = onset + np.arccos(1 - 2 * math.radians(3.0) / PEAK_RAD) / w_rise
    return TrialTruth(
        heel_strike_s=heel,
        heel_f0_s=heel + f0 / F_MAX_N * RAMP_UP_S,
        toe_off_f0_s=start + TOE_OFF_FRACTION * periods - f0 / F_MAX_N * RAMP_DOWN_S,
        onset_s=onset,
        peak_s=peak,
        stance_flexion_3deg_s=three_deg,
    )


def standing_trial(seconds: float = 5.0, *, sample_rate_hz: float = 500.0, seed: int = 3) -> TrialSamples:
    """Standing still: steady load with sensor noise, knee straight."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / sample_rate_hz)
    zeros = np.zeros_like(t)
    signals = {name: zeros.copy() for name in (
        "knee_angle_rad", "knee_velocity_rad_s", "shank_angle_rad", "shank_velocity_rad_s", "motor_current_a",
    )}
    signals["axial_force_n"] = 450.0 + 15.0 * rng.standard_normal(t.shape)
    signals["battery_current_a"] = np.full_like(t, 0.1)
    signals["battery_voltage_v"] = np.full_like(t, BATTERY_V)
    return TrialSamples(t_s=t, signals=signals)


def replace_signal(samples: TrialSamples, name: str, values: np.ndarray) -> TrialSamples:
    """A copy of `samples` with one column replaced."""
    signals = dict(samples.signals)
    signals[name] = values
    return TrialSamples(t_s=samples.t_s, signals=signals, device=samples.device)
