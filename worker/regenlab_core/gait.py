"""Gait events and phases of a walking trial (dissertation Fig 5.2, Table 5.1, section 5.5).

Heel strike and toe-off come from the axial load (compressive positive) crossing F0:
the load is median-filtered (a single-sample spike cannot survive a 5-sample median),
a contact starts only once the load reaches F0 + h (hysteresis), contacts and lift-offs
shorter than `min_contact_s` / `min_liftoff_s` are ignored, and the accepted events are
placed where the filtered load crosses F0 itself (heel strike: first sample at or above
F0 of the loading edge; toe-off: first sample below F0).

A stride runs from one heel strike sample to the next and is split at three samples:
stance-flexion onset, toe-off and peak flexion, into the phases of `PHASES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
import numpy.typing as npt
from scipy.ndimage import median_filter

from regenlab_schema import ControllerParams

from .errors import ParameterError
from .samples import TrialSamples

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

PHASES: tuple[str, ...] = ("stance_support", "stance_flexion", "swing_flexion", "swing_extension")
STRIDE_FLAGS: tuple[str, ...] = ("short", "long", "stumble", "no_peak")


@dataclass(frozen=True)
class GaitParams:
    """Thresholds of event detection, stride checks and the trial summary (all SI)."""

    controller: ControllerParams = field(default_factory=ControllerParams)
    """The controller's parameters: its F0 (`axial_force_f0_n`, Table 5.3), the load at which the
    controller sees toe-off, is the threshold of heel strike and toe-off here too."""
    contact_hysteresis_n: float = 10.0
    """h: a contact counts only once the load reaches F0 + h."""
    median_window_s: float = 0.01
    """Median filter on the axial load (at least 3 samples)."""
    min_contact_s: float = 0.04
    """Contacts shorter than this are ignored (load spikes in swing)."""
    min_liftoff_s: float = 0.04
    """Lift-offs shorter than this are ignored (load dropouts in stance)."""
    stance_flexion_threshold_rad: float = math.radians(3.0)
    """Stance flexion starts where the knee rises through this angle with positive velocity."""
    stumble_reflexion_rad: float = math.radians(5.0)
    """A second flexion peak (or re-flexion in extension) larger than this flags a stumble."""
    impact_window_s: float = 0.15
    """The terminal swing (impact) velocity is looked for this long before heel strike."""
    impact_velocity_floor_rad_s: float = 0.2
    """Knee velocities above −this count as already stopped at the extension stop."""
    min_stride_s: float = 0.6
    max_stride_s: float = 2.5
    efficiency_min_energy_j: float = 1e-3
    """Efficiency denominators must be below −this [J] (energy absorbed), else None."""
    speed_bin_width_m_s: float = 0.1
    """Walking-speed bins of the summary, centred on multiples of the width."""

    @property
    def contact_threshold_n(self) -> float:
        """F0: the axial load threshold of heel strike and toe-off [N] (Table 5.3)."""
        return self.controller.axial_force_f0_n

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name != "controller" and not (math.isfinite(value) and value > 0):
                raise ParameterError(item.name, f"must be a positive finite number, got {value!r}")
        if not self.contact_threshold_n > 0:
            raise ParameterError("axial_force_f0_n", "F0 must be above 0 N to tell stance from swing")
        if self.min_stride_s >= self.max_stride_s:
            raise ParameterError("min_stride_s", "must be below max_stride_s")


@dataclass(frozen=True)
class GaitEvents:
    """Every accepted heel strike and toe-off of the trial, partial strides included."""

    heel_strike_idx: IntArray
    toe_off_idx: IntArray
    heel_strike_s: FloatArray
    toe_off_s: FloatArray


@dataclass(frozen=True)
class StrideSegmentation:
    """Complete strides as sample indices: stride j spans start_idx[j]..end_idx[j] with
    start ≤ onset ≤ toe_off ≤ peak ≤ end (boundary samples are shared by adjacent phases)."""

    start_idx: IntArray
    onset_idx: IntArray
    toe_off_idx: IntArray
    peak_idx: IntArray
    end_idx: IntArray
    flags: tuple[tuple[str, ...], ...]
    events: GaitEvents
    warnings: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.start_idx.shape[0])

    def phase_bounds(self) -> dict[str, tuple[IntArray, IntArray]]:
        """Phase name -> (first sample, last sample) index arrays, one entry per stride."""
        cuts = (self.start_idx, self.onset_idx, self.toe_off_idx, self.peak_idx, self.end_idx)
        return {name: (cuts[k], cuts[k + 1]) for k, name in enumerate(PHASES)}


def _window_samples(seconds: float, dt_s: float) -> int:
    return max(1, int(round(seconds / dt_s)))


def _runs(state: BoolArray) -> tuple[IntArray, IntArray, BoolArray]:
    """Run-length encoding: start index, length and value of each run."""
    starts = np.concatenate(([0], np.flatnonzero(state[1:] != state[:-1]) + 1)).astype(np.int64)
    lengths = np.diff(np.append(starts, state.shape[0]))
    return starts, lengths, state[starts]


def _drop_short_runs(state: BoolArray, value: bool, min_len: int, interior_only: bool) -> BoolArray:
    starts, lengths, values = _runs(state)
    short = (values == value) & (lengths < min_len)
    if interior_only:
        short[0] = short[-1] = False
    values = np.where(short, not value, values)
    return np.repeat(values, lengths)


def contact_state(t_s: FloatArray, axial_force_n: FloatArray, params: GaitParams) -> tuple[BoolArray, FloatArray]:
    """Foot contact per sample, the axial load against F0 of (5.6) (Table 5.3) with hysteresis and
    debounce, and the median-filtered load [N]."""
    dt = float(np.median(np.diff(t_s)))
    window = _window_samples(params.median_window_s, dt) | 1
    force = median_filter(np.asarray(axial_force_n, dtype=np.float64), size=max(window, 3), mode="nearest")
    off_level = params.contact_threshold_n
    code = np.where(force >= off_level + params.contact_hysteresis_n, 1, np.where(force < off_level, 0, -1))
    # inside the hysteresis band the state holds its last decided value
    last_decided = np.maximum.accumulate(np.where(code >= 0, np.arange(code.shape[0]), 0))
    state = code[last_decided] == 1
    state = _drop_short_runs(state, False, _window_samples(params.min_liftoff_s, dt), interior_only=True)
    state = _drop_short_runs(state, True, _window_samples(params.min_contact_s, dt), interior_only=False)
    return state, force


def detect_events(t_s: FloatArray, axial_force_n: FloatArray, params: GaitParams) -> GaitEvents:
    """Heel strikes and toe-offs from the axial load crossing F0 of (5.6) (Table 5.3), placed as
    the module docstring describes."""
    state, force = contact_state(t_s, axial_force_n, params)
    rises = np.flatnonzero(~state[:-1] & state[1:]) + 1
    falls = np.flatnonzero(state[:-1] & ~state[1:]) + 1
    below = np.maximum.accumulate(np.where(force < params.contact_threshold_n, np.arange(force.shape[0]), -1))
    heel = (below[rises] + 1).astype(np.int64)
    toe = falls.astype(np.int64)
    return GaitEvents(heel_strike_idx=heel, toe_off_idx=toe, heel_strike_s=t_s[heel], toe_off_s=t_s[toe])


def _no_stride_warnings(state_any: bool, state_all: bool, params: GaitParams) -> list[str]:
    f0 = params.contact_threshold_n
    if state_all:
        return [f"no strides: the axial load never dropped below F0 = {f0:g} N (standing still?)"]
    if not state_any:
        return [f"no strides: the axial load never reached F0 + h = {f0 + params.contact_hysteresis_n:g} N"]
    return []


def _partial_warnings(t_s: FloatArray, heel: IntArray) -> list[str]:
    if heel.shape[0] == 0:
        return ["no strides: no heel strike found"]
    out = []
    if heel[0] > 0:
        out.append(f"dropped partial stride at start: {t_s[0]:.2f}-{t_s[heel[0]]:.2f} s")
    if heel[-1] < t_s.shape[0] - 1:
        out.append(f"dropped partial stride at end: {t_s[heel[-1]]:.2f}-{t_s[-1]:.2f} s")
    return out


def _stance_flexion_onset(
    samples: TrialSamples, start: IntArray, toe_off: IntArray, params: GaitParams
) -> IntArray:
    """Stance-flexion onset per stride: the first `gait_phase == "stance_flexion"` sample of
    the stance if that column is logged; otherwise the last sample before toe-off where the
    knee angle rises through `stance_flexion_threshold_rad` with positive velocity; toe-off
    itself (a zero-length stance flexion) when neither exists."""
    onset = toe_off.copy()
    found = np.zeros(start.shape[0], dtype=bool)
    phase = samples.get("gait_phase")
    if phase is not None:
        marked = np.flatnonzero(np.asarray(phase) == "stance_flexion")
        if marked.size:
            first = marked[np.minimum(np.searchsorted(marked, start, side="left"), marked.size - 1)]
            found = (first >= start) & (first < toe_off)
            onset = np.where(found, first, onset)
    theta = samples["knee_angle_rad"]
    velocity = samples["knee_velocity_rad_s"]
    thr = params.stance_flexion_threshold_rad
    crossing = np.flatnonzero((theta[:-1] < thr) & (theta[1:] >= thr) & (velocity[1:] > 0)) + 1
    if crossing.size:
        k = np.searchsorted(crossing, toe_off, side="left") - 1
        last = crossing[np.maximum(k, 0)]
        use = ~found & (k >= 0) & (last >= start)
        onset = np.where(use, last, onset)
    return onset.astype(np.int64)


def _swing_peak(
    theta: FloatArray, candidates: IntArray, toe_off: int, end: int, params: GaitParams
) -> tuple[int, tuple[str, ...]]:
    """Peak flexion in swing toe_off..end: the +→− knee-velocity crossing at the largest knee
    angle ("no_peak" and the angle maximum if there is none); "stumble" when the swing has a
    second flexion peak or re-flexes in extension by more than `stumble_reflexion_rad`."""
    flags: list[str] = []
    swing = theta[toe_off : end + 1]
    if candidates.size:
        peak = int(candidates[np.argmax(theta[candidates])])
    else:
        flags.append("no_peak")
        peak = toe_off + int(np.argmax(swing))
    rise, fall = theta[toe_off : peak + 1], theta[peak : end + 1]
    dip = float(np.max(np.maximum.accumulate(rise) - rise))
    reflex = float(np.max(fall - np.minimum.accumulate(fall)))
    if max(dip, reflex) > params.stumble_reflexion_rad:
        flags.append("stumble")
    return peak, tuple(flags)


def _timing_flags(duration_s: float, params: GaitParams) -> tuple[str, ...]:
    if duration_s < params.min_stride_s:
        return ("short",)
    if duration_s > params.max_stride_s:
        return ("long",)
    return ()


def _peaks_and_flags(
    samples: TrialSamples, seg_idx: tuple[IntArray, IntArray, IntArray], params: GaitParams
) -> tuple[IntArray, tuple[tuple[str, ...], ...]]:
    start, toe_off, end = seg_idx
    theta = samples["knee_angle_rad"]
    velocity = samples["knee_velocity_rad_s"]
    down = np.flatnonzero((velocity[:-1] > 0) & (velocity[1:] <= 0)) + 1
    down = np.where(theta[down - 1] > theta[down], down - 1, down)
    lo = np.searchsorted(down, toe_off, side="left")
    hi = np.searchsorted(down, end, side="right")
    duration = samples.t_s[end] - samples.t_s[start]
    peaks = np.empty(start.shape[0], dtype=np.int64)
    flags: list[tuple[str, ...]] = []
    for j in range(start.shape[0]):
        peaks[j], swing_flags = _swing_peak(theta, down[lo[j] : hi[j]], int(toe_off[j]), int(end[j]), params)
        flags.append(_timing_flags(float(duration[j]), params) + swing_flags)
    return peaks, tuple(flags)


def segment_strides(samples: TrialSamples, params: GaitParams = GaitParams()) -> StrideSegmentation:
    """Complete strides (heel strike -> next heel strike) with the boundaries of the four phases
    of Fig 5.2 (section 5.3.1) and flags; partial strides at both ends of the log are dropped
    and reported in warnings."""
    t = samples.t_s
    empty = np.zeros(0, dtype=np.int64)
    if t.shape[0] < 3:
        events = GaitEvents(empty, empty, t[empty], t[empty])
        return StrideSegmentation(empty, empty, empty, empty, empty, (), events, ("no strides: fewer than 3 samples",))
    events = detect_events(t, samples["axial_force_n"], params)
    heel, toe = events.heel_strike_idx, events.toe_off_idx
    if heel.shape[0] == 0 and toe.shape[0] == 0:
        state, _ = contact_state(t, samples["axial_force_n"], params)
        warnings = _no_stride_warnings(bool(state.any()), bool(state.all()), params)
    else:
        warnings = _partial_warnings(t, heel)
    start, end = heel[:-1], heel[1:]
    toe_off = toe[np.searchsorted(toe, start, side="right")] if start.size else empty
    onset = _stance_flexion_onset(samples, start, toe_off, params)
    peak, flags = _peaks_and_flags(samples, (start, toe_off, end), params)
    return StrideSegmentation(start, onset, toe_off, peak, end, flags, events, tuple(warnings))
