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
V·I.  A power is computed at the log samples on either side of each instant and interpolated
between them: the value interpolating the sample-by-sample power would give, at a fraction of
the cost (two samples per instant instead of every sample of the log).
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

__all__ = ["CHANNELS", "POINTS", "TIME_BASES", "StrideSignals", "averages", "resample", "stride_percent",
           "toe_off_percents"]

FloatArray = npt.NDArray[np.float64]

POINTS = 101  #: instants per stride: 0, 1, ..., 100 %
TIME_BASES = ("stride", "toe_off")
LOGGED_CHANNELS = ("knee_angle_rad", "commanded_damping_nms_rad")
POWER_CHANNELS = ("joint_power_w", "motor_power_w", "electrical_power_w", "battery_power_w")
CHANNELS = LOGGED_CHANNELS + POWER_CHANNELS
_POWER_INPUTS = ("knee_angle_rad", "knee_velocity_rad_s", "motor_current_a")


class StrideSignals:
    """One trial's samples as the average strides use them: `t_s` [s] and, at any sample
    indices, each of `CHANNELS` (None when the log lacks it).  The powers are computed at the
    samples asked for only, each exactly as `energy.power_signals` computes it at every sample."""

    def __init__(self, columns: Mapping[str, npt.ArrayLike], drive: DriveParams) -> None:
        self._columns = columns
        self._drive = drive
        self.t_s = np.asarray(columns["t_s"], dtype=np.float64)

    def has(self, name: str) -> bool:
        """Whether the log holds what `name` needs."""
        if name in LOGGED_CHANNELS:
            return name in self._columns
        if name == "battery_power_w":
            return "battery_voltage_v" in self._columns and "battery_current_a" in self._columns
        if name in POWER_CHANNELS:
            return all(column in self._columns for column in _POWER_INPUTS)
        raise KeyError(name)

    def _column(self, name: str, at: npt.NDArray[np.intp]) -> FloatArray:
        return np.asarray(self._columns[name], dtype=np.float64).take(at)

    def at(self, names: Sequence[str], samples: npt.NDArray[np.intp]) -> dict[str, FloatArray]:
        """The channels `names` at the given sample indices: logged columns, P_K (5.1), P_M and
        P_E (5.3) from `energy.power_signals` (computed once for all three), the battery power
        V·I [W]."""
        missing = [name for name in names if not self.has(name)]
        if missing:
            raise KeyError(f"the log has no {', '.join(missing)}")
        out = {name: self._column(name, samples) for name in names if name in LOGGED_CHANNELS}
        if "battery_power_w" in names:
            out["battery_power_w"] = self._column("battery_voltage_v", samples) * self._column("battery_current_a",
                                                                                               samples)
        motor = [name for name in names if name in POWER_CHANNELS and name != "battery_power_w"]
        if motor:
            powers = power_signals(*(self._column(column, samples) for column in _POWER_INPUTS), self._drive)
            derived = {"joint_power_w": powers.joint_w, "motor_power_w": powers.motor_w,
                       "electrical_power_w": powers.electrical_w}
            out.update({name: derived[name] for name in motor})
        return {name: out[name] for name in names}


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


def resample(records: Sequence[Mapping[str, Any]], signals: Sequence[Any], channels: Sequence[str], *,
             time_base: str = "stride", toe_off_percent: float | None = None) -> tuple[tuple[str, ...], FloatArray]:
    """The channels kept and their (channel, stride, POINTS) values at each stride's normalised
    instants, linearly interpolated between the log samples around each instant (as
    `numpy.interp` would over the whole log); records[j] is a stride of the trial whose
    `StrideSignals` is signals[j].  A channel some trial lacks is left out."""
    rows_of: dict[int, list[int]] = {}
    owners: dict[int, Any] = {}
    for row, owner in enumerate(signals):
        rows_of.setdefault(id(owner), []).append(row)
        owners[id(owner)] = owner
    kept = tuple(name for name in channels if all(owner.has(name) for owner in owners.values()))
    block = np.empty((len(kept), len(records), POINTS), dtype=np.float64)
    if not records or not kept:
        return kept, block
    instants = _instants(records, time_base, toe_off_percent)
    for key, rows in rows_of.items():
        owner, picked = owners[key], np.asarray(rows)
        t = owner.t_s
        wanted = instants[picked].ravel()
        before = np.clip(np.searchsorted(t, wanted, side="right") - 1, 0, t.shape[0] - 2)
        weight = (wanted - t[before]) / (t[before + 1] - t[before])
        around = owner.at(kept, np.concatenate([before, before + 1]))  # the samples on either side, in one read
        for k, name in enumerate(kept):
            values = around[name]
            low, high = values[: before.shape[0]], values[before.shape[0]:]
            block[k, picked] = (low + weight * (high - low)).reshape(len(rows), POINTS)
    return kept, block


def _finite_list(values: FloatArray) -> list[float | None]:
    if np.isfinite(values).all():
        return values.tolist()
    return [value if math.isfinite(value) else None for value in values.tolist()]


def averages(names: Sequence[str], block: FloatArray) -> dict[str, dict[str, Any]]:
    """The average stride of every channel of a (channel, stride, POINTS) block, by channel
    name: {"mean": [...], "sd": [...] or None} (sd with ddof = 1, None below two strides; a NaN
    instant is null)."""
    n = block.shape[1]
    if n == 0:
        return {name: {"mean": [None] * POINTS, "sd": None} for name in names}
    mean = block.mean(axis=1)
    deviation = block - mean[:, None, :]
    sd = np.sqrt(np.einsum("csp,csp->cp", deviation, deviation) / (n - 1)) if n > 1 else None
    return {name: {"mean": _finite_list(mean[k]), "sd": None if sd is None else _finite_list(sd[k])}
            for k, name in enumerate(names)}
