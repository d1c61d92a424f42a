"""What a swing simulation is given: the exogenous signals of (5.4) from toe-off to heel strike,
the initial state and walking speed, and their checked batch form."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
import numpy.typing as npt

from regenlab_schema import ControllerParams

from .. import control
from ..errors import ParameterError
from ..reference_gait import ReferenceStride
from .kernel import KernelInputs

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SwingInputs:
    """Exogenous signals, toe-off to heel strike: arrays (n_steps,) shared or (n_sets, n_steps);
    initial conditions and walking speed: scalars or (n_sets,)."""

    t_s: FloatArray
    thigh_angle_rad: FloatArray
    thigh_velocity_rad_s: FloatArray
    knee_accel_x_m_s2: FloatArray
    knee_accel_y_m_s2: FloatArray
    initial_knee_angle_rad: FloatArray | float
    initial_knee_velocity_rad_s: FloatArray | float
    walking_speed_m_s: FloatArray | float

    @classmethod
    def from_reference(cls, ref: ReferenceStride) -> "SwingInputs":
        """The swing of a reference stride: from toe-off to the stride end."""
        i = ref.toe_off_index
        return cls(
            t_s=ref.t_s[i:],
            thigh_angle_rad=ref.thigh_angle_rad[i:],
            thigh_velocity_rad_s=ref.thigh_velocity_rad_s[i:],
            knee_accel_x_m_s2=ref.knee_accel_x_m_s2[i:],
            knee_accel_y_m_s2=ref.knee_accel_y_m_s2[i:],
            initial_knee_angle_rad=float(ref.knee_angle_rad[i]),
            initial_knee_velocity_rad_s=float(ref.knee_velocity_rad_s[i]),
            walking_speed_m_s=ref.walking_speed_m_s,
        )

    @classmethod
    def stack(cls, swings: Sequence["SwingInputs"], n_steps: int | None = None) -> "SwingInputs":
        """One batch from single swings, each resampled (linearly) to `n_steps` uniform samples
        over its own duration (default: the longest swing's sample count)."""
        n = n_steps or max(np.asarray(s.t_s).shape[-1] for s in swings)
        rows: dict[str, list[FloatArray]] = {name: [] for name in SIGNALS}
        for s in swings:
            t = np.asarray(s.t_s, dtype=np.float64)
            grid = np.linspace(t[0], t[-1], n)
            rows["t_s"].append(grid)
            for name in SIGNALS[1:]:
                rows[name].append(np.interp(grid, t, np.asarray(getattr(s, name), dtype=np.float64)))
        scalars = {name: np.array([float(getattr(s, name)) for s in swings]) for name in _PER_SET}
        return cls(**{name: np.vstack(v) for name, v in rows.items()}, **scalars)


SIGNALS = ("t_s", "thigh_angle_rad", "thigh_velocity_rad_s", "knee_accel_x_m_s2", "knee_accel_y_m_s2")
_PER_SET = ("initial_knee_angle_rad", "initial_knee_velocity_rad_s", "walking_speed_m_s")


@dataclass(frozen=True)
class Batch:
    """Inputs broadcast to (n_sets, n_steps) and (n_sets,), with one parameter set per row."""

    signals: KernelInputs
    walking_speed_m_s: FloatArray
    params: object  # control.ControllerParamArrays


def batch(inputs: SwingInputs, params: ControllerParams | Sequence[ControllerParams]) -> Batch:
    """Broadcast the exogenous inputs of (5.4) and the parameter sets to one batch; ParameterError
    naming what does not fit."""
    arrays = [np.atleast_2d(np.asarray(getattr(inputs, name), dtype=np.float64)) for name in SIGNALS]
    scalars = [np.atleast_1d(np.asarray(getattr(inputs, name), dtype=np.float64)) for name in _PER_SET]
    param_list = [params] if isinstance(params, ControllerParams) else list(params)
    n_sets = max([a.shape[0] for a in arrays] + [s.shape[0] for s in scalars] + [len(param_list)])
    n_steps = arrays[0].shape[1]
    if n_steps < 2:
        raise ParameterError("t_s", "a swing needs at least two samples")
    try:
        arrays = [np.broadcast_to(a, (n_sets, n_steps)) for a in arrays]
        scalars = [np.broadcast_to(s, (n_sets,)) for s in scalars]
    except ValueError:
        raise ParameterError("inputs", f"signal shapes do not broadcast to ({n_sets}, {n_steps})") from None
    if len(param_list) not in (1, n_sets):
        raise ParameterError("params", f"{len(param_list)} parameter sets for a batch of {n_sets}")
    stacked = control.stack_params(param_list * (n_sets if len(param_list) == 1 else 1))
    t = arrays[0]
    dt = t[:, 1] - t[:, 0]
    if np.any(dt <= 0) or not _uniform(t, dt):
        raise ParameterError("t_s", "time must be a strictly increasing uniform grid in every row")
    return Batch(KernelInputs(*arrays, *scalars[:2]), scalars[2], params=stacked)


@numba.njit(cache=True)
def _uniform(t: FloatArray, dt: FloatArray) -> bool:  # pragma: no cover - compiled
    """Every interval of row i within 1e-9 s + 1e-6·dt[i] of dt[i]."""
    for i in range(t.shape[0]):
        tol = 1e-9 + 1e-6 * dt[i]
        for j in range(t.shape[1] - 1):
            if abs((t[i, j + 1] - t[i, j]) - dt[i]) > tol:
                return False
    return True
