"""Plot data for the drive designer page, from the averaged passive-switching model.

* `damping_surface`: the damping z(u, ω) at the motor shaft on a duty × speed grid with the
  regime boundary line (t_N = t_R, (3.10)) drawn on it: Fig 3.4 (a), (3.15).
* `torque_velocity_region`: the torques reachable passively at the gear output for a speed
  range, between the open-leads (u = 0) and shorted-leads (u = 1) curves, with the motor
  current axis and duty-cycle contour levels: Fig 4.12, (4.16).
* `supply_power_map`: the power into the supply P_E(MODEL) (3.24) on a duty × speed grid, with
  the absorbed mechanical power, the ideal maximum-power-transfer bound b_E·ω²/4 and the best
  duty at every speed (section 3.4.1).

Grids are 2-D arrays indexed [speed, duty]; everything is SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError
from .averaged import (
    REGIME_NAMES,
    damping,
    max_speed_rad_s,
    operating_points,
    regime_boundary_duty,
    short_circuit_damping_nms_rad,
)
from .metrics import best_supply_power, ideal_supply_power_w

FloatArray = npt.NDArray[np.float64]

DEFAULT_DUTY_LEVELS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
_SPEED_MARGIN = 1.25  # default speed axis: up to 1.25·ω_MAX


def _lists(record: Any) -> dict[str, Any]:
    """A frozen dataclass as JSON-ready values (arrays to nested lists)."""
    out: dict[str, Any] = {}
    for name in record.__dataclass_fields__:
        value = getattr(record, name)
        out[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return out


def _points(count: int, name: str, minimum: int = 2) -> int:
    if count < minimum or count > 2001:
        raise ParameterError(name, f"must be within [{minimum}, 2001]")
    return int(count)


def _speed_limit(value: float | None, default: float, name: str) -> float:
    limit = default if value is None else float(value)
    if not (math.isfinite(limit) and limit > 0.0):
        raise ParameterError(name, "must be finite and > 0 rad/s")
    return limit


@dataclass(frozen=True)
class DampingSurface:
    """Fig 3.4 (a): |z(u, ω)| [N·m·s/rad] at the motor shaft, (3.15), grids [speed, duty].

    The regime boundary line runs from ω = 0 to ω_MAX (3.16) (where its duty reaches 0):
    `boundary_omega_rad_s`, `boundary_duty` and the damping on it, `boundary_damping_nms_rad`.
    Above the line the current is continuous.  `regime` holds `averaged.Regime` codes,
    `regime_names` their names.
    """

    duty: FloatArray
    omega_rad_s: FloatArray
    damping_nms_rad: FloatArray
    avg_current_a: FloatArray
    regime: npt.NDArray[np.int8]
    boundary_omega_rad_s: FloatArray
    boundary_duty: FloatArray
    boundary_damping_nms_rad: FloatArray
    max_speed_rad_s: float
    short_circuit_damping_nms_rad: float
    regime_names: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """Lists and numbers for JSON."""
        out = _lists(self)
        out["regime_names"] = list(self.regime_names)
        return out


def damping_surface(params: PwmDriveParams, *, omega_max_rad_s: float | None = None, omega_points: int = 121,
                    duty_points: int = 101, boundary_points: int = 121) -> DampingSurface:
    """z(u, ω) of (3.15) on u in [0, 1] × ω in [0, omega_max_rad_s] (default 1.25·ω_MAX, (3.16)),
    with the regime boundary line of Fig 3.4 (t_N = t_R in (3.10))."""
    limit = max_speed_rad_s(params)
    speeds = np.linspace(0.0, _speed_limit(omega_max_rad_s, _SPEED_MARGIN * limit, "omega_max_rad_s"),
                         _points(omega_points, "omega_points"))
    duty = np.linspace(0.0, 1.0, _points(duty_points, "duty_points"))
    grid = operating_points(duty[None, :], speeds[:, None], params)
    line_speeds = np.linspace(0.0, min(limit, float(speeds[-1])), _points(boundary_points, "boundary_points"))
    line_duty = regime_boundary_duty(line_speeds, params)
    return DampingSurface(
        duty=duty,
        omega_rad_s=speeds,
        damping_nms_rad=grid.damping_nms_rad,
        avg_current_a=grid.avg_current_a,
        regime=grid.regime,
        boundary_omega_rad_s=line_speeds,
        boundary_duty=line_duty,
        boundary_damping_nms_rad=damping(line_duty, line_speeds, params),
        max_speed_rad_s=limit,
        short_circuit_damping_nms_rad=short_circuit_damping_nms_rad(params),
        regime_names=tuple(REGIME_NAMES[code] for code in sorted(REGIME_NAMES)),
    )


@dataclass(frozen=True)
class TorqueVelocityRegion:
    """Fig 4.12: the passively reachable torque band at the gear output against output speed.

    Torques are signed and oppose the output speed q̇ (passive quadrants): τ = −z(u, n·q̇)·n²·q̇
    with z at the motor shaft (3.15); motor currents follow τ = n·k·i.  The band lies between
    the open-leads curve (u = 0: zero below ω_MAX (3.16), the diode-clamped line above) and
    the shorted-leads curve (u = 1: τ = −n²k²/(R_W + 2R_ON)·q̇, (4.16) at u = 1).
    `contour_torque_nm[j]` is the curve of duty `duty_levels[j]`.
    """

    gear_ratio: float
    output_speed_rad_s: FloatArray
    motor_speed_rad_s: FloatArray
    open_torque_nm: FloatArray
    shorted_torque_nm: FloatArray
    open_current_a: FloatArray
    shorted_current_a: FloatArray
    duty_levels: FloatArray
    contour_torque_nm: FloatArray
    contour_current_a: FloatArray
    output_max_speed_rad_s: float
    output_short_circuit_damping_nms_rad: float

    def to_dict(self) -> dict[str, Any]:
        """Lists and numbers for JSON."""
        return _lists(self)


def torque_velocity_region(params: PwmDriveParams, *, output_speed_max_rad_s: float | None = None,
                           speed_points: int = 201,
                           duty_levels: npt.ArrayLike = DEFAULT_DUTY_LEVELS) -> TorqueVelocityRegion:
    """Fig 4.12 data for output speeds in [−q̇_max, q̇_max] (default q̇_max = 1.25·ω_MAX/n, (3.16)):
    torque between z(0, ω)·ω·n² and z(1, ω)·ω·n² (section 4.6, (4.16)), motor current, and the
    torque and current of each duty-cycle level."""
    n, k = params.gear_ratio, params.torque_constant_nm_per_a
    default = _SPEED_MARGIN * max_speed_rad_s(params) / n
    limit = _speed_limit(output_speed_max_rad_s, default, "output_speed_max_rad_s")
    output = np.linspace(-limit, limit, _points(speed_points, "speed_points"))
    levels = np.asarray(duty_levels, dtype=np.float64).ravel()
    if not np.all(np.isfinite(levels) & (levels >= 0.0) & (levels <= 1.0)):
        raise ParameterError("duty_levels", "duty levels must be finite and within [0, 1]")
    motor = n * output
    duty = np.concatenate([[0.0, 1.0], levels])[:, None]
    torque = -damping(duty, motor[None, :], params) * n * n * output[None, :]
    current = torque / (n * k)
    return TorqueVelocityRegion(
        gear_ratio=n,
        output_speed_rad_s=output,
        motor_speed_rad_s=motor,
        open_torque_nm=torque[0],
        shorted_torque_nm=torque[1],
        open_current_a=current[0],
        shorted_current_a=current[1],
        duty_levels=levels,
        contour_torque_nm=torque[2:],
        contour_current_a=current[2:],
        output_max_speed_rad_s=max_speed_rad_s(params) / n,
        output_short_circuit_damping_nms_rad=n * n * short_circuit_damping_nms_rad(params),
    )


@dataclass(frozen=True)
class SupplyPowerMap:
    """P_E(MODEL) of (3.24) [W] into the supply on a [speed, duty] grid, the mechanical power
    absorbed at the shaft |z|·ω² [W], the ideal MPT bound b_E·ω²/4 per speed (section 3.4.1),
    and per speed the duty of maximum supply power with that power (at ω = 0, where nothing
    is generated, duty 1 and 0 W)."""

    duty: FloatArray
    omega_rad_s: FloatArray
    supply_power_w: FloatArray
    mechanical_power_w: FloatArray
    ideal_power_w: FloatArray
    best_duty: FloatArray
    best_power_w: FloatArray

    def to_dict(self) -> dict[str, Any]:
        """Lists for JSON."""
        return _lists(self)


def supply_power_map(params: PwmDriveParams, *, omega_max_rad_s: float | None = None, omega_points: int = 61,
                     duty_points: int = 101) -> SupplyPowerMap:
    """The supply-power map of (3.24) on u in [0, 1] × ω in [0, omega_max_rad_s] (default
    1.25·ω_MAX, (3.16)), with the maximum over u at each speed as used by (3.25)."""
    limit = _speed_limit(omega_max_rad_s, _SPEED_MARGIN * max_speed_rad_s(params), "omega_max_rad_s")
    speeds = np.linspace(0.0, limit, _points(omega_points, "omega_points"))
    duty = np.linspace(0.0, 1.0, _points(duty_points, "duty_points"))
    grid = operating_points(duty[None, :], speeds[:, None], params)
    best = np.array([best_supply_power(params, float(speed)) if speed > 0.0 else (1.0, 0.0) for speed in speeds])
    return SupplyPowerMap(
        duty=duty,
        omega_rad_s=speeds,
        # at standstill nothing moves: the averaged model's limit speed would leave ~1e-20 W
        supply_power_w=np.where(grid.omega_rad_s > 0.0, grid.regenerated_power_w, 0.0),
        mechanical_power_w=grid.damping_nms_rad * grid.omega_rad_s**2,
        ideal_power_w=ideal_supply_power_w(params, speeds),
        best_duty=best[:, 0],
        best_power_w=best[:, 1],
    )
