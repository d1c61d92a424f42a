"""Average strides on a normalised time base with their spread (dissertation Fig 5.8).

Every stride (heel strike to the next heel strike) is resampled at `POINTS` instants of its
own normalised time, 0 to 100 % of the stride, by linear interpolation between log samples;
the average stride is the mean of the strides at each instant and its band the sample
standard deviation (ddof = 1) there.  Two time bases:

- ``"stride"``: percent of the stride's duration from its heel strike;
- ``"toe_off"``: aligned at toe-off: each stride's stance is stretched onto 0..P % and its
  swing onto P..100 %, P being the mean stance share of every stride averaged (of both groups
  of a comparison), so toe-off falls at the same instant in every stride.

Channels (`CHANNELS`): the logged knee angle and commanded damping, and the powers the stride
energies integrate, P_K (5.1), P_M and P_E (5.3) from `energy.power_signals` and the battery's
V·I, computed sample by sample before resampling.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_schema import DriveParams

from .energy import power_signals
from .errors import ParameterError

__all__ = ["CHANNELS", "POINTS", "TIME_BASES", "StrideSignals", "average", "resample", "stride_percent",
           "toe_off_percents"]

FloatArray = npt.NDArray[np.float64]

POINTS = 101  #: instants per stride: 0, 1, ..., 100 %
TIME_BASES = ("stride", "toe_off")
LOGGED_CHANNELS = ("knee_angle_rad", "commanded_damping_nms_rad")
POWER_CHANNELS = ("joint_power_w", "motor_power_w", "electrical_power_w", "battery_power_w")
CHANNELS = LOGGED_CHANNELS + POWER_CHANNELS
_POWER_INPUTS = ("knee_angle_rad", "knee_velocity_rad_s", "motor_current_a")


class StrideSignals:
    """One trial's samples as the average strides use them: `t_s` [s] and each of `CHANNELS`
    (None when the log lacks it); the powers are derived from the columns on first use."""

    def __init__(self, columns: Mapping[str, npt.ArrayLike], drive: DriveParams) -> None:
        self._columns = columns
        self._drive = drive
        self._derived: dict[str, FloatArray | None] = {}
        self.t_s = np.asarray(columns["t_s"], dtype=np.float64)

    def channel(self, name: str) -> FloatArray | None:
        """The samples of one channel (aligned with `t_s`), or None."""
        if name in LOGGED_CHANNELS:
            column = self._columns.get(name)
            return None if column is None else np.asarray(column, dtype=np.float64)
        if name not in POWER_CHANNELS:
            raise KeyError(name)
        if name not in self._derived:
            self._derive()
        return self._derived[name]

    def _derive(self) -> None:
        """P_K, P_M, P_E of (5.1) and (5.3) and the battery power V·I [W]."""
        columns = self._columns
        if all(name in columns for name in _POWER_INPUTS):
            powers = power_signals(columns["knee_angle_rad"], columns["knee_velocity_rad_s"],
                                   columns["motor_current_a"], self._drive)
            self._derived.update(joint_power_w=powers.joint_w, motor_power_w=powers.motor_w,
                                 electrical_power_w=powers.electrical_w)
        else:
            self._derived.update(joint_power_w=None, motor_power_w=None, electrical_power_w=None)
        if "battery_voltage_v" in columns and "battery_current_a" in columns:
            self._derived["battery_power_w"] = (np.asarray(columns["battery_voltage_v"], dtype=np.float64)
                                                * np.asarray(columns["battery_current_a"], dtype=np.float64))
        else:
            self._derived["battery_power_w"] = None


def stride_percent() -> FloatArray:
    """The normalised instants [%]: 0, 1, ..., 100."""
    return np.linspace(0.0, 100.0, POINTS)


def toe_off_percents(records: Sequence[Mapping[str, Any]]) -> FloatArray:
    """Each stride's toe-off as a percent of the stride: 100·(T − T_sw)/T."""
    duration = np.array([record["duration_s"] for record in records], dtype=np.float64)
    swing = np.array([record["swing_duration_s"] for record in records], dtype=np.float64)
    return 100.0 * (duration - swing) / duration


def _instants(records: Sequence[Mapping[str, Any]], time_base: str, toe_off_percent: float | None) -> FloatArray:
    """(stride, POINTS) sample times [s] of the normalised instants of each stride."""
    start = np.array([record["t_start_s"] for record in records], dtype=np.float64)[:, None]
    end = np.array([record["t_end_s"] for record in records], dtype=np.float64)[:, None]
    fraction = stride_percent()[None, :] / 100.0
    if time_base == "stride":
        return start + fraction * (end - start)
    if time_base != "toe_off":
        raise ParameterError("time_base", f"must be one of {', '.join(TIME_BASES)}, got {time_base!r}")
    if toe_off_percent is None or not 0.0 < toe_off_percent < 100.0:
        raise ParameterError("time_base", f"toe-off must fall inside the stride, got {toe_off_percent!r} %")
    toe_off = end - np.array([record["swing_duration_s"] for record in records], dtype=np.float64)[:, None]
    share = toe_off_percent / 100.0
    stance = start + (fraction / share) * (toe_off - start)
    swing = toe_off + ((fraction - share) / (1.0 - share)) * (end - toe_off)
    return np.where(fraction <= share, stance, swing)


def resample(records: Sequence[Mapping[str, Any]], signals: Sequence[Any], channel: str, *, time_base: str = "stride",
             toe_off_percent: float | None = None) -> FloatArray | None:
    """(stride, POINTS) values of `channel` at each stride's normalised instants; records[j]
    is a stride of the trial whose `StrideSignals` is signals[j].  None when a trial lacks the
    channel."""
    out = np.empty((len(records), POINTS), dtype=np.float64)
    if not records:
        return out
    instants = _instants(records, time_base, toe_off_percent)
    rows_of: dict[int, list[int]] = {}
    owners: dict[int, Any] = {}
    for row, owner in enumerate(signals):
        rows_of.setdefault(id(owner), []).append(row)
        owners[id(owner)] = owner
    for key, rows in rows_of.items():
        owner = owners[key]
        values = owner.channel(channel)
        if values is None:
            return None
        picked = np.asarray(rows)
        out[picked] = np.interp(instants[picked].ravel(), owner.t_s, values).reshape(len(rows), POINTS)
    return out


def _finite_list(values: FloatArray) -> list[float | None]:
    return [value if math.isfinite(value) else None for value in values.tolist()]


def average(resampled: FloatArray) -> dict[str, Any]:
    """The average stride of (stride, POINTS) values: {"mean": [...], "sd": [...] or None}
    (sd with ddof = 1, None below two strides; a NaN instant is null)."""
    n = resampled.shape[0]
    if n == 0:
        return {"mean": [None] * POINTS, "sd": None}
    mean = resampled.mean(axis=0)
    sd = _finite_list(resampled.std(axis=0, ddof=1)) if n > 1 else None
    return {"mean": _finite_list(mean), "sd": sd}
