"""Per-stride and per-phase energy accounting of a measured trial (DESIGN: Energy).

Every energy is a difference of one running trapezoidal integral over the whole trial
(`energy.cumulative_trapezoid`, the rule of `energy.power_integrals`), taken at the phase
boundary samples.  Adjacent phases share their boundary sample, so the four phase energies
add up to the stride energy to float rounding, and the cost is O(samples) for the trial.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .energy import cumulative_trapezoid, power_signals
from .gait import GaitParams, StrideSegmentation
from .samples import TrialSamples

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

PHASE_FIELDS: tuple[str, ...] = ("duration_s", "joint_mech_j", "motor_mech_j", "electrical_j", "battery_j")
ENERGY_FIELDS: tuple[str, ...] = ("joint_mech_j", "motor_mech_j", "electrical_j", "battery_j", "clutch_j", "embedded_j")
EFFICIENCY_FIELDS: tuple[str, ...] = ("regen_efficiency", "reverse_drive_efficiency", "motor_efficiency")
KINEMATIC_FIELDS: tuple[str, ...] = (
    "duration_s",
    "swing_duration_s",
    "walking_speed_m_s",
    "peak_flexion_rad",
    "terminal_swing_velocity_rad_s",
)
UNKNOWN_CONTROLLER = "unknown"
_CUMULATIVE_FIELDS = ("joint_mech_j", "motor_mech_j", "electrical_j", "battery_j", "clutch_j")


@dataclass(frozen=True)
class PhaseEnergy:
    """Duration [s] and energies [J] of one gait phase of one stride."""

    duration_s: float
    joint_mech_j: float
    motor_mech_j: float
    electrical_j: float
    battery_j: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class StrideRecord:
    """One stride (heel strike -> next heel strike): kinematics, energies [J], efficiencies
    (Fig 5.11; None where undefined), flags and the per-phase breakdown."""

    index: int
    t_start_s: float
    t_end_s: float
    duration_s: float
    swing_duration_s: float
    walking_speed_m_s: float
    peak_flexion_rad: float
    terminal_swing_velocity_rad_s: float
    controller: str
    joint_mech_j: float
    motor_mech_j: float
    electrical_j: float
    battery_j: float
    clutch_j: float
    embedded_j: float
    regen_efficiency: float | None
    reverse_drive_efficiency: float | None
    motor_efficiency: float | None
    flags: tuple[str, ...]
    phases: dict[str, PhaseEnergy]

    def to_dict(self) -> dict[str, Any]:
        out = {name: getattr(self, name) for name in self.__dataclass_fields__ if name not in ("flags", "phases")}
        out["flags"] = list(self.flags)
        out["phases"] = {name: phase.to_dict() for name, phase in self.phases.items()}
        return out


@dataclass(frozen=True)
class CumulativeEnergy:
    """Running integrals [J] from the first sample of: P_K (5.1), P_M, P_E (5.3), battery
    power V·I_batt (discharge positive) and clutch power V·(I_carrier + I_ring)."""

    joint_mech_j: FloatArray
    motor_mech_j: FloatArray
    electrical_j: FloatArray
    battery_j: FloatArray
    clutch_j: FloatArray
    missing_clutch_fields: tuple[str, ...]

    def between(self, name: str, first: IntArray, last: IntArray) -> FloatArray:
        """Integral of `name` over samples first..last (element-wise over index arrays) [J]."""
        running: FloatArray = getattr(self, name)
        return running[last] - running[first]


def cumulative_energy(samples: TrialSamples) -> CumulativeEnergy:
    """Running energies of a trial: joint, motor and electrical from the powers of (5.1)–(5.3),
    battery and clutches from V·I (section 5.4.4); a missing clutch current column counts as 0 A."""
    t = samples.t_s
    powers = power_signals(
        samples["knee_angle_rad"], samples["knee_velocity_rad_s"], samples["motor_current_a"], samples.device.drive
    )
    voltage = samples["battery_voltage_v"]
    clutch_names = ("clutch_carrier_current_a", "clutch_ring_current_a")
    clutch_current = np.zeros_like(t)
    for name in clutch_names:
        column = samples.get(name)
        if column is not None:
            clutch_current = clutch_current + column
    return CumulativeEnergy(
        joint_mech_j=cumulative_trapezoid(powers.joint_w, t),
        motor_mech_j=cumulative_trapezoid(powers.motor_w, t),
        electrical_j=cumulative_trapezoid(powers.electrical_w, t),
        battery_j=cumulative_trapezoid(voltage * samples["battery_current_a"], t),
        clutch_j=cumulative_trapezoid(voltage * clutch_current, t),
        missing_clutch_fields=tuple(name for name in clutch_names if samples.get(name) is None),
    )


def efficiency(numerator_j: float, denominator_j: float, min_energy_j: float) -> float | None:
    """Energy ratio of Fig 5.11 (E_E/E_K, E_M/E_K or E_E/E_M).  Defined only when the
    denominator is energy absorbed (below −min_energy_j); negative values are kept, they
    mean the numerator side consumed energy while the denominator side absorbed it."""
    if not denominator_j < -min_energy_j:
        return None
    return float(numerator_j / denominator_j)


def walking_speeds(samples: TrialSamples, seg: StrideSegmentation) -> list[float]:
    """Walking speed per stride [m/s]: the time mean of a logged `walking_speed_m_s` over the
    stride; otherwise (section 5.5) the magnitude of the time-mean shank angular velocity
    during stance support (the shank rotates backwards over the foot, so the mean is
    negative) times `device.walking_speed_scale_m_per_rad`.  A zero-length stance support
    is replaced by the whole stance (heel strike -> toe-off)."""
    t = samples.t_s
    logged = samples.get("walking_speed_m_s")
    if logged is not None:
        return _time_means(logged, t, seg.start_idx, seg.end_idx).tolist()
    last = np.where(seg.onset_idx > seg.start_idx, seg.onset_idx, seg.toe_off_idx)
    mean = _time_means(samples["shank_velocity_rad_s"], t, seg.start_idx, last)
    return (samples.device.walking_speed_scale_m_per_rad * np.abs(mean)).tolist()


def _time_means(values: FloatArray, t: FloatArray, first: IntArray, last: IntArray) -> FloatArray:
    running = cumulative_trapezoid(values, t)
    return (running[last] - running[first]) / (t[last] - t[first])


def controller_labels(samples: TrialSamples, seg: StrideSegmentation) -> list[str]:
    """Most common `controller` value over each stride's samples ("unknown" if not logged): the
    controller configuration of section 5.4 (Fig 5.7 (b)) that the stride is compared under."""
    column = samples.get("controller")
    if column is None:
        return [UNKNOWN_CONTROLLER] * len(seg)
    values = np.asarray(column, dtype=object)
    run_starts = np.concatenate(([0], np.flatnonzero(values[1:] != values[:-1]) + 1))
    names = [value if isinstance(value, str) and value else UNKNOWN_CONTROLLER for value in values[run_starts]]
    unique = sorted(set(names))
    run_codes = np.array([unique.index(name) for name in names], dtype=np.int64)
    codes = np.repeat(run_codes, np.diff(np.append(run_starts, values.shape[0])))
    out = []
    for first, last in zip(seg.start_idx, seg.end_idx):
        counts = np.bincount(codes[first:last], minlength=len(unique))
        out.append(unique[int(np.argmax(counts))])
    return out


def _phase_energies(energy: CumulativeEnergy, t: FloatArray, seg: StrideSegmentation) -> dict[str, dict[str, FloatArray]]:
    out: dict[str, dict[str, FloatArray]] = {}
    for phase, (first, last) in seg.phase_bounds().items():
        values = {name: energy.between(name, first, last) for name in PHASE_FIELDS[1:]}
        out[phase] = {"duration_s": t[last] - t[first], **values}
    return out


def terminal_swing_index(samples: TrialSamples, seg: StrideSegmentation, params: GaitParams) -> IntArray:
    """Sample of the knee's terminal impact velocity (the extension stop of section 5.3.1, the
    terminal velocity goal of section 5.3.3): the last sample of swing extension, within
    `impact_window_s` before heel strike, where the knee still extends faster than
    `impact_velocity_floor_rad_s` (the knee may hit the extension stop slightly before the
    load rises); the last swing sample if there is none."""
    t, velocity = samples.t_s, samples["knee_velocity_rad_s"]
    last_swing = np.maximum(seg.end_idx - 1, seg.toe_off_idx)
    moving = np.flatnonzero(velocity < -params.impact_velocity_floor_rad_s)
    if moving.size == 0:
        return last_swing
    k = np.searchsorted(moving, seg.end_idx, side="left") - 1
    candidate = moving[np.maximum(k, 0)]
    window_start = np.searchsorted(t, t[seg.end_idx] - params.impact_window_s, side="left")
    ok = (k >= 0) & (candidate >= np.maximum(seg.peak_idx, window_start))
    return np.where(ok, candidate, last_swing).astype(np.int64)


def _kinematics(samples: TrialSamples, seg: StrideSegmentation, params: GaitParams) -> dict[str, FloatArray]:
    t = samples.t_s
    terminal = terminal_swing_index(samples, seg, params)
    return {
        "t_start_s": t[seg.start_idx],
        "t_end_s": t[seg.end_idx],
        "duration_s": t[seg.end_idx] - t[seg.start_idx],
        "swing_duration_s": t[seg.end_idx] - t[seg.toe_off_idx],
        "peak_flexion_rad": samples["knee_angle_rad"][seg.peak_idx],
        "terminal_swing_velocity_rad_s": samples["knee_velocity_rad_s"][terminal],
    }


def stride_records(
    samples: TrialSamples,
    seg: StrideSegmentation,
    params: GaitParams = GaitParams(),
    energy: CumulativeEnergy | None = None,
) -> tuple[StrideRecord, ...]:
    """Stride records of every complete stride in `seg` (flagged ones included): energies per
    stride and phase, efficiencies and kinematics as section 5.4 reports them (Figs 5.9–5.13)."""
    if len(seg) == 0:
        return ()
    energy = cumulative_energy(samples) if energy is None else energy
    kin = _kinematics(samples, seg, params)
    totals = {name: energy.between(name, seg.start_idx, seg.end_idx) for name in _CUMULATIVE_FIELDS}
    totals["embedded_j"] = samples.device.drive.embedded_power_w * kin["duration_s"]
    phases = _phase_energies(energy, samples.t_s, seg)
    speeds, labels, tol = walking_speeds(samples, seg), controller_labels(samples, seg), params.efficiency_min_energy_j
    records = []
    for j in range(len(seg)):
        e = {name: float(values[j]) for name, values in totals.items()}
        records.append(
            StrideRecord(
                index=j,
                **{name: float(values[j]) for name, values in kin.items()},
                walking_speed_m_s=speeds[j],
                controller=labels[j],
                **e,
                regen_efficiency=efficiency(e["electrical_j"], e["joint_mech_j"], tol),
                reverse_drive_efficiency=efficiency(e["motor_mech_j"], e["joint_mech_j"], tol),
                motor_efficiency=efficiency(e["electrical_j"], e["motor_mech_j"], tol),
                flags=seg.flags[j],
                phases={
                    phase: PhaseEnergy(**{name: float(values[name][j]) for name in PHASE_FIELDS})
                    for phase, values in phases.items()
                },
            )
        )
    return tuple(records)
