"""Controllability and generation metrics of passive PWM braking, dissertation section 3.4,
(3.22)–(3.25), and their sweeps over supply voltage and PWM frequency (Fig 3.5).

All three scores are evaluated on the averaged model (`averaged.operating_points`) at the
design speed ω_D (700 rad/s in section 3.4.1), at the motor shaft (the gear ratio cancels
from every ratio), in magnitudes (|z| ≥ 0):

* range S_R (3.22): (z(1, ω_D) − z(0, ω_D)) / z(1, ω_D); 1 while ω_D ≤ ω_MAX (3.16).
* linearity S_L (3.23): the mean over ω in [0, ω_D] of 2∫₀¹(z(u, ω) − z(0, ω))du / (z(1, ω) −
  z(0, ω)), the area under z relative to the straight line between its end points.
* generation S_P (3.25): max over u of the supply power P_E(MODEL) (3.24) over the ideal
  maximum-power-transfer power P_E(IDEAL) = b_E·ω_D²/4, b_E = k²/R_W.

S_P ≤ 1 by maximum power transfer: the motor is the source k·ω behind R_W, and over a
periodic steady state the inductor stores no net energy, so the power leaving the motor
terminals is kω⟨|i|⟩ − R_W⟨i²⟩ ≤ kω⟨|i|⟩ − R_W⟨|i|⟩² (since ⟨i²⟩ ≥ ⟨|i|⟩²) ≤ (kω)²/(4R_W) =
b_E·ω²/4, and the supply receives at most that power (the bridge only dissipates).

Quadrature of (3.23): composite Gauss–Legendre with `nodes` points per panel, the ω axis split
at ω_MAX (where z(0, ω) leaves zero) and the u axis split at the regime boundary duty of each
speed (`averaged.regime_boundary_duty`), so each panel's integrand is smooth.  The error
estimate is the difference to the rule with twice the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize_scalar

from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams
from regenlab_schema.quantities import Bounds, MotorSpeedRadS, PwmFrequencyHz, SupplyVoltageV, bounds_of

from ..errors import ParameterError
from .averaged import damping, max_speed_rad_s, operating_points, regime_boundary_duty

FloatArray = npt.NDArray[np.float64]

DESIGN_SPEED_RAD_S = 700.0  #: ω_D of section 3.4.1
SWEEP_VOLTAGES_V = np.linspace(1.0, 48.0, 48)  #: Fig 3.5 (top), 1 V steps
SWEEP_FREQUENCIES_HZ = np.geomspace(50.0, 200e3, 49)  #: Fig 3.5 (bottom), log-spaced
_DEFAULT_NODES = 32
_POWER_GRID = 201
_SPEED = bounds_of(MotorSpeedRadS)


@dataclass(frozen=True)
class ControllabilityMetrics:
    """S_R (3.22), S_L (3.23) and S_P (3.25) of one parameter set at ω_D, with the duty cycle
    of maximum supply power and the two powers of (3.25)."""

    omega_design_rad_s: float
    range_score: float
    linearity_score: float
    linearity_error_estimate: float
    generation_score: float
    best_duty: float
    max_supply_power_w: float
    ideal_supply_power_w: float

    def to_dict(self) -> dict[str, float]:
        """Plain numbers for JSON."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(frozen=True)
class MetricSweep:
    """Fig 3.5: the three metrics along one design axis (`axis` names the swept field of
    `PwmDriveParams`, `values` its values), the duty of maximum supply power at each, the
    electrical time constant λ_P = L/(R_W + 2R_ON) (Table 3.1) for reference, and the lowest
    supply voltage with ω_MAX ≥ ω_D, k·ω_D − 2v_D (3.16), where S_R reaches 1."""

    axis: str
    values: FloatArray
    range_score: FloatArray
    linearity_score: FloatArray
    generation_score: FloatArray
    best_duty: FloatArray
    omega_design_rad_s: float
    time_constant_s: float
    full_range_voltage_v: float

    def to_dict(self) -> dict[str, Any]:
        """Lists and numbers for JSON."""
        out: dict[str, Any] = {name: getattr(self, name) for name in self.__dataclass_fields__}
        for name in ("values", "range_score", "linearity_score", "generation_score", "best_duty"):
            out[name] = out[name].tolist()
        return out


def _checked_design_speed(omega_design_rad_s: float) -> float:
    """ω_D within the bounds of a motor speed: a denormal or tiny ω_D makes P_E(IDEAL) of (3.25)
    underflow to zero."""
    if omega_design_rad_s not in _SPEED:
        raise ParameterError("omega_design_rad_s", _SPEED.message(omega_design_rad_s))
    return float(omega_design_rad_s)


def ideal_supply_power_w(params: PwmDriveParams, omega_rad_s: npt.ArrayLike) -> FloatArray:
    """P_E(IDEAL) = b_E·ω²/4 [W], b_E = k²/R_W: maximum power transfer into the electrical
    domain at z_MPT = −b_E/2 (section 3.4.1, from (3.3)); magnitude."""
    speed = np.asarray(omega_rad_s, dtype=np.float64)
    return params.short_circuit_damping_nms_rad * speed**2 / 4.0


def range_score(params: PwmDriveParams, omega_design_rad_s: float = DESIGN_SPEED_RAD_S) -> float:
    """S_R = (z(1, ω_D) − z(0, ω_D)) / z(1, ω_D), (3.22) (magnitudes)."""
    speed = _checked_design_speed(omega_design_rad_s)
    z_open, z_short = damping(np.array([0.0, 1.0]), speed, params)
    return float((z_short - z_open) / z_short)


def _gauss_panels(edges: list[float], nodes: int) -> tuple[FloatArray, FloatArray]:
    """Composite Gauss–Legendre nodes and weights over consecutive [edges[j], edges[j+1]]."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    points, weights = [], []
    for low, high in zip(edges[:-1], edges[1:]):
        if high > low:
            points.append(low + (x + 1.0) * (high - low) / 2.0)
            weights.append(w * (high - low) / 2.0)
    return np.concatenate(points), np.concatenate(weights)


def _linearity(params: PwmDriveParams, omega_design_rad_s: float, nodes: int) -> float:
    """(3.23) on the composite rule with `nodes` points per panel."""
    kink = max_speed_rad_s(params)
    edges = [0.0, kink, omega_design_rad_s] if kink < omega_design_rad_s else [0.0, omega_design_rad_s]
    speeds, speed_weights = _gauss_panels(edges, nodes)
    x, w = np.polynomial.legendre.leggauss(nodes)
    t, half_w = (x + 1.0) / 2.0, w / 2.0
    boundary = regime_boundary_duty(speeds, params)[:, None]
    duty = np.concatenate([boundary * t, boundary + (1.0 - boundary) * t], axis=1)
    duty_weights = np.concatenate([boundary * half_w, (1.0 - boundary) * half_w], axis=1)
    z = damping(duty, speeds[:, None], params)
    z_ends = damping(np.array([[0.0, 1.0]]), speeds[:, None], params)
    z_open, z_span = z_ends[:, 0], z_ends[:, 1] - z_ends[:, 0]
    area = ((z - z_open[:, None]) * duty_weights).sum(axis=1)
    return float(np.sum(2.0 * area / z_span * speed_weights) / omega_design_rad_s)


def linearity_score(params: PwmDriveParams, omega_design_rad_s: float = DESIGN_SPEED_RAD_S,
                    nodes: int = _DEFAULT_NODES) -> float:
    """S_L, (3.23): (1/ω_D)∫₀^ω_D 2∫₀¹(z(u,ω) − z(0,ω))du / (z(1,ω) − z(0,ω)) dω, by composite
    Gauss–Legendre quadrature split at ω_MAX (3.16) and at the regime boundary (3.10)."""
    if nodes < 2:
        raise ParameterError("nodes", "quadrature needs at least 2 nodes per panel")
    return _linearity(params, _checked_design_speed(omega_design_rad_s), nodes)


def best_supply_power(params: PwmDriveParams, omega_rad_s: float) -> tuple[float, float]:
    """(duty, power [W]) maximising P_E(MODEL) of (3.24) over u in [0, 1] at one speed: a
    201-point grid, then scipy's bounded scalar minimiser between the best point's neighbours."""
    grid = np.linspace(0.0, 1.0, _POWER_GRID)
    power = operating_points(grid, omega_rad_s, params).regenerated_power_w
    best = int(np.argmax(power))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    found = minimize_scalar(lambda u: -float(operating_points(u, omega_rad_s, params).regenerated_power_w),
                            bounds=(low, high), method="bounded", options={"xatol": 1e-10})
    if -found.fun > power[best]:
        return float(found.x), float(-found.fun)
    return float(grid[best]), float(power[best])


def generation_score(params: PwmDriveParams, omega_design_rad_s: float = DESIGN_SPEED_RAD_S) -> float:
    """S_P = max_u P_E(MODEL) / P_E(IDEAL) at ω_D, (3.24)–(3.25); ≤ 1 by maximum power transfer."""
    speed = _checked_design_speed(omega_design_rad_s)
    return best_supply_power(params, speed)[1] / float(ideal_supply_power_w(params, speed))


def controllability_metrics(params: PwmDriveParams, omega_design_rad_s: float = DESIGN_SPEED_RAD_S,
                            nodes: int = _DEFAULT_NODES) -> ControllabilityMetrics:
    """S_R (3.22), S_L (3.23) with its quadrature error estimate, and S_P (3.24)–(3.25) at ω_D."""
    speed = _checked_design_speed(omega_design_rad_s)
    linearity = linearity_score(params, speed, nodes)
    duty, power = best_supply_power(params, speed)
    ideal = float(ideal_supply_power_w(params, speed))
    return ControllabilityMetrics(
        omega_design_rad_s=speed,
        range_score=range_score(params, speed),
        linearity_score=linearity,
        linearity_error_estimate=abs(_linearity(params, speed, 2 * nodes) - linearity),
        generation_score=power / ideal,
        best_duty=duty,
        max_supply_power_w=power,
        ideal_supply_power_w=ideal,
    )


def _checked_axis(values: npt.ArrayLike, name: str, bounds: Bounds) -> FloatArray:
    axis = np.asarray(values, dtype=np.float64).ravel()
    if axis.size == 0 or not all(float(value) in bounds for value in axis):
        raise ParameterError(name, f"values must be non-empty, finite and within {bounds}")
    return axis


def _sweep(params: PwmDriveParams, axis: str, values: FloatArray, omega_design_rad_s: float) -> MetricSweep:
    base = params.model_dump()
    rows = [controllability_metrics(PwmDriveParams(**{**base, axis: float(value)}), omega_design_rad_s)
            for value in values]
    inductance, shorted = params.inductance_h, params.winding_resistance_ohm + 2 * params.switch_on_resistance_ohm
    return MetricSweep(
        axis=axis,
        values=values,
        range_score=np.array([row.range_score for row in rows]),
        linearity_score=np.array([row.linearity_score for row in rows]),
        generation_score=np.array([row.generation_score for row in rows]),
        best_duty=np.array([row.best_duty for row in rows]),
        omega_design_rad_s=omega_design_rad_s,
        time_constant_s=inductance / shorted,
        full_range_voltage_v=params.torque_constant_nm_per_a * omega_design_rad_s - 2 * params.diode_forward_voltage_v,
    )


def supply_voltage_sweep(params: PwmDriveParams | None = None, voltages_v: npt.ArrayLike = SWEEP_VOLTAGES_V, *,
                         pwm_frequency_hz: float = 45e3,
                         omega_design_rad_s: float = DESIGN_SPEED_RAD_S) -> MetricSweep:
    """Fig 3.5 (top), section 3.4.2: S_R, S_L, S_P (3.22)–(3.25) against supply voltage v_E
    (default 1–48 V) at a fixed PWM frequency (default 45 kHz); base set Table 3.2."""
    base = PWM_DRIVE_PRESETS["table3.2"] if params is None else params
    values = _checked_axis(voltages_v, "voltages_v", bounds_of(SupplyVoltageV))
    frequency = float(_checked_axis(pwm_frequency_hz, "pwm_frequency_hz", bounds_of(PwmFrequencyHz))[0])
    base = PwmDriveParams(**{**base.model_dump(), "pwm_frequency_hz": frequency})
    return _sweep(base, "supply_voltage_v", values, _checked_design_speed(omega_design_rad_s))


def pwm_frequency_sweep(params: PwmDriveParams | None = None, frequencies_hz: npt.ArrayLike = SWEEP_FREQUENCIES_HZ,
                        *, supply_voltage_v: float = 24.0,
                        omega_design_rad_s: float = DESIGN_SPEED_RAD_S) -> MetricSweep:
    """Fig 3.5 (bottom), section 3.4.2: S_R, S_L, S_P (3.22)–(3.25) against PWM frequency
    (default 50 Hz–200 kHz, log-spaced) at a fixed supply voltage (default 24 V); base set
    Table 3.2."""
    base = PWM_DRIVE_PRESETS["table3.2"] if params is None else params
    values = _checked_axis(frequencies_hz, "frequencies_hz", bounds_of(PwmFrequencyHz))
    voltage = float(_checked_axis(supply_voltage_v, "supply_voltage_v", bounds_of(SupplyVoltageV))[0])
    base = PwmDriveParams(**{**base.model_dump(), "supply_voltage_v": voltage})
    return _sweep(base, "pwm_frequency_hz", values, _checked_design_speed(omega_design_rad_s))
