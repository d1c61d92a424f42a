"""`GET /api/trials/{trial_id}/timeseries`: a log's signals in a time window, min/max-decimated
for plotting, with the powers of (5.1) and (5.3) derived the way the stride energies are."""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
import orjson
from fastapi import APIRouter, Query, Response

from regenlab_core.energy import power_signals
from regenlab_schema import DeviceProfile
from regenlab_worker.storage import ColumnsUnavailable

from ...models import Trial
from ...problems import Problem, invalid_request
from ...schemas import TimeseriesOut
from ...trial_store import trial_ref, trial_store
from ..deps import CanRead, ServicesDep, SessionDep, get_owned

router = APIRouter(prefix="/trials", tags=["trials"])


def decimate_min_max(t_s: np.ndarray, signals: dict[str, np.ndarray], max_points: int
                     ) -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    """At most `max_points` points per signal that keep every bucket's minimum and maximum.

    The samples are cut into buckets of equal count; each bucket yields two points, at its
    first and last sample time, carrying its extremes in the order they occur.  A plot
    of the result has the same envelope as one of every sample.
    """
    n = t_s.shape[0]
    if n <= max_points:
        return np.asarray(t_s), {name: np.asarray(values) for name, values in signals.items()}, 1
    size = -(-n // (max_points // 2))
    n_buckets = -(-n // size)
    first = np.arange(n_buckets) * size
    last = np.minimum(first + size - 1, n - 1)
    t_out = np.column_stack([t_s[first], t_s[last]]).ravel()
    rows = np.arange(n_buckets)
    out = {}
    for name, values in signals.items():
        padded = np.concatenate([values, np.repeat(values[-1:], n_buckets * size - n)]).reshape(n_buckets, size)
        at_min, at_max = padded.argmin(axis=1), padded.argmax(axis=1)
        low, high = padded[rows, at_min], padded[rows, at_max]
        min_first = at_min <= at_max
        out[name] = np.column_stack([np.where(min_first, low, high), np.where(min_first, high, low)]).ravel()
    return t_out, out, size


def _window(t_s: np.ndarray, t0: float | None, t1: float | None) -> tuple[int, int, float, float]:
    for name, value in (("t0", t0), ("t1", t1)):
        if value is not None and not math.isfinite(value):
            raise invalid_request(name, "must be a finite time [s]")
    start = float(t_s[0]) if t0 is None else t0
    end = float(t_s[-1]) if t1 is None else t1
    if end < start:
        raise invalid_request("t1", f"the window ends ({end} s) before it starts ({start} s)")
    lo, hi = int(np.searchsorted(t_s, start, "left")), int(np.searchsorted(t_s, end, "right"))
    return lo, hi, start, end


DERIVED_POWERS_W = ("joint_power_w", "motor_power_w", "electrical_power_w", "battery_power_w")
_POWER_INPUTS = ("knee_angle_rad", "knee_velocity_rad_s", "motor_current_a", "battery_current_a", "battery_voltage_v")


def with_derived_powers(columns: dict[str, np.ndarray], lo: int, hi: int, device: DeviceProfile) -> dict[str, np.ndarray]:
    """The window's columns plus P_K (5.1), P_M, P_E (5.3) and battery V·I [W], computed by the
    core exactly as the stride energies integrate them."""
    window = {name: np.asarray(values[lo:hi]) for name, values in columns.items()}
    if not all(name in window for name in _POWER_INPUTS):
        return window
    powers = power_signals(window["knee_angle_rad"], window["knee_velocity_rad_s"], window["motor_current_a"], device.drive)
    window["joint_power_w"] = powers.joint_w
    window["motor_power_w"] = powers.motor_w
    window["electrical_power_w"] = powers.electrical_w
    window["battery_power_w"] = window["battery_voltage_v"] * window["battery_current_a"]
    return window


def _pick_fields(columns: dict[str, np.ndarray], fields: str | None) -> list[str]:
    available = [name for name in columns if name != "t_s"]
    if not fields:
        return available
    wanted = [name.strip() for name in fields.split(",") if name.strip()]
    unknown = [name for name in wanted if name not in columns or name == "t_s"]
    if unknown:
        raise invalid_request("fields", f"no numeric signal {', '.join(map(repr, unknown))} in this log; "
                                 f"available: {', '.join(available)}", "unknown_field")
    return wanted


@router.get("/{trial_id}/timeseries", response_model=TimeseriesOut,
            responses={503: {"description": "the decoded columns of the log cannot be stored"}})
def get_timeseries(
    trial_id: str, user: CanRead, session: SessionDep, services: ServicesDep,
    t0: Annotated[float | None, Query(description="Window start [s]")] = None,
    t1: Annotated[float | None, Query(description="Window end [s]")] = None,
    max_points: Annotated[int, Query(ge=4, le=200_000, description="Points per signal at most")] = 2000,
    fields: Annotated[str | None, Query(description="Comma-separated signal names; default all numeric")] = None,
) -> Response:
    """Signals of the log in a time window, min/max-decimated for plotting; besides the raw
    columns, `joint_power_w`, `motor_power_w`, `electrical_power_w` and `battery_power_w`."""
    trial = trial_ref(session, get_owned(session, Trial, trial_id, user))
    session.close()  # a read of the blob below may take a while; do not hold a connection
    store, limits = trial_store(services.settings), services.settings.read_limits
    try:
        columns = store.numeric_columns(trial, limits)
    except ColumnsUnavailable:
        raise Problem(503, "Service unavailable", "the decoded columns of this log cannot be stored; try again",
                      code="column_cache_unavailable") from None
    lo, hi, start, end = _window(columns["t_s"], t0, t1)
    window = with_derived_powers(columns, lo, hi, store.device(trial, limits))
    names = _pick_fields(window, fields)
    t_out, signals, decimation = decimate_min_max(window["t_s"], {name: window[name] for name in names}, max_points)
    body = {"t_s": t_out, "signals": signals, "t0": start, "t1": end, "n_total": hi - lo, "decimation": decimation}
    return Response(orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY), media_type="application/json")
