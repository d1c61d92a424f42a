"""Averaged model of passive PWM switching, dissertation section 3.3.1, (3.7)–(3.16), (3.24).

Each PWM period shorts the motor leads for t_P = u·T_PWM (behaviour P, low-side switches on)
and leaves them open for t_R = (1 − u)·T_PWM, when the inductor current flows through the
diodes into the supply (behaviour R) until it reaches zero (behaviour N, open leads).  The
current in each behaviour obeys the first-order law (3.7) with the constants of Table 3.1.

Everything here is in magnitudes at the motor shaft: ω ≥ 0 is |motor speed|, the current
magnitude j = |i| ≥ 0 and the damping |z| = k·j/ω ≥ 0 resists motion (the dissertation's z ≤ 0).
In magnitude form the forcing terms of Table 3.1 are f_P = kω/L and f_R = (kω − v_E − 2v_D)/L.
The model is symmetric in the direction of motion, so negative speeds give the same
magnitudes.  The gear ratio n is not applied here; at the output damping scales with n².

The arithmetic is scalar numba code (`operating_point_kernel`) so that one feedforward call
costs about a microsecond and arrays are evaluated without temporaries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numba
import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError

FloatArray = npt.NDArray[np.float64]

# ω = 0 has no damping quotient; its limit is evaluated at this speed instead.
_OMEGA_FLOOR_RAD_S = 1e-6


class Regime(IntEnum):
    """Current regime over one PWM period (section 3.3.1)."""

    OPEN = 0  #: no current flows (u = 0 below ω_MAX, or ω = 0)
    DISCONTINUOUS = 1  #: current returns to zero within t_R: t_N ≤ t_R (3.10)
    CONTINUOUS = 2  #: current builds up from period to period: t_N > t_R


REGIME_NAMES = {Regime.OPEN: "open", Regime.DISCONTINUOUS: "discontinuous", Regime.CONTINUOUS: "continuous"}


@dataclass(frozen=True)
class SwitchingCircuit:
    """The constants of Table 3.1 for one parameter set, as plain floats for the kernels.

    `shorted_resistance_ohm` is R_W + 2R_ON (behaviour P), `regenerating_resistance_ohm`
    R_W + 2R_D + R_E (behaviour R), `clamp_voltage_v` v_E + 2v_D.
    """

    torque_constant_nm_per_a: float
    inductance_h: float
    shorted_resistance_ohm: float
    regenerating_resistance_ohm: float
    clamp_voltage_v: float
    supply_voltage_v: float
    pwm_period_s: float

    @classmethod
    def from_params(cls, params: PwmDriveParams) -> "SwitchingCircuit":
        """Table 3.1's λ_P, λ_R and forcing terms from a parameter set."""
        return cls(
            torque_constant_nm_per_a=params.torque_constant_nm_per_a,
            inductance_h=params.inductance_h,
            shorted_resistance_ohm=params.winding_resistance_ohm + 2 * params.switch_on_resistance_ohm,
            regenerating_resistance_ohm=params.winding_resistance_ohm
            + 2 * params.diode_resistance_ohm
            + params.supply_resistance_ohm,
            clamp_voltage_v=params.supply_voltage_v + 2 * params.diode_forward_voltage_v,
            supply_voltage_v=params.supply_voltage_v,
            pwm_period_s=params.pwm_period_s,
        )

    def as_tuple(self) -> tuple[float, float, float, float, float, float, float]:
        """The kernels' argument order: k, L, R_P, R_R, v_E + 2v_D, v_E, T_PWM."""
        return (
            self.torque_constant_nm_per_a,
            self.inductance_h,
            self.shorted_resistance_ohm,
            self.regenerating_resistance_ohm,
            self.clamp_voltage_v,
            self.supply_voltage_v,
            self.pwm_period_s,
        )


@numba.njit(cache=True, inline="always")
def _phase_end_current(t_s: float, start_a: float, lam_s: float, f_a_per_s: float) -> float:
    """(3.8): i(t, i0) = (i0 − λf)·e^(−t/λ) + λf."""
    return (start_a - lam_s * f_a_per_s) * math.exp(-t_s / lam_s) + lam_s * f_a_per_s


@numba.njit(cache=True, inline="always")
def _phase_charge(t_s: float, start_a: float, lam_s: float, f_a_per_s: float) -> float:
    """t·i_AVG(t, i0) of (3.9), i.e. ∫₀ᵗ i dt = λf·t + λ(i0 − λf)(1 − e^(−t/λ)); finite at t = 0."""
    return lam_s * f_a_per_s * t_s - lam_s * (start_a - lam_s * f_a_per_s) * math.expm1(-t_s / lam_s)


@numba.njit(cache=True)
def operating_point_kernel(
    u: float, omega_rad_s: float, k: float, inductance_h: float, r_p: float, r_r: float,
    clamp_v: float, period_s: float,
) -> tuple[float, float, float, int]:
    """One operating point: (average current [A], charge into the supply per period [C],
    t_N [s] (inf when the current cannot return to zero), regime code).

    Table 3.1 and (3.7)–(3.8) for each behaviour, t_N from (3.10), the regime test t_N ≤ t_R,
    the average current (3.11) (discontinuous) or (3.12)–(3.14) (continuous), all in
    magnitudes for ω ≥ 0 and u in [0, 1].
    """
    lam_p = inductance_h / r_p
    lam_r = inductance_h / r_r
    f_p = k * omega_rad_s / inductance_h
    f_r = (k * omega_rad_s - clamp_v) / inductance_h
    t_p = u * period_s
    t_r = period_s - t_p
    peak = lam_p * f_p * -math.expm1(-t_p / lam_p)  # i_P(t_P, 0)
    t_n = lam_r * math.log1p(peak / (lam_r * -f_r)) if f_r < 0.0 else math.inf
    if t_n <= t_r:
        if peak <= 0.0:
            return 0.0, 0.0, 0.0, 0
        charge_r = _phase_charge(t_n, peak, lam_r, f_r)
        return (_phase_charge(t_p, 0.0, lam_p, f_p) + charge_r) / period_s, charge_r, t_n, 1
    e_p = math.exp(-t_p / lam_p)
    e_r = math.exp(-t_r / lam_r)
    # (3.13)–(3.14): the periodic steady state i_P* = i_P(t_P, i_R*), i_R* = i_R(t_R, i_P*)
    into_r = (lam_p * f_p * (1.0 - e_p) + e_p * lam_r * f_r * (1.0 - e_r)) / (1.0 - e_p * e_r)
    into_p = e_r * into_r + lam_r * f_r * (1.0 - e_r)
    charge_r = _phase_charge(t_r, into_r, lam_r, f_r)
    return (_phase_charge(t_p, into_p, lam_p, f_p) + charge_r) / period_s, charge_r, t_n, 2


@numba.njit(cache=True)
def _evaluate_arrays(
    u: FloatArray, omega: FloatArray, k: float, inductance_h: float, r_p: float, r_r: float,
    clamp_v: float, supply_v: float, period_s: float,
    current_out: FloatArray, damping_out: FloatArray, power_out: FloatArray, regime_out: npt.NDArray[np.int8],
) -> None:
    for index in range(u.size):
        speed = max(abs(omega[index]), _OMEGA_FLOOR_RAD_S)
        current, charge_r, _t_n, regime = operating_point_kernel(
            u[index], speed, k, inductance_h, r_p, r_r, clamp_v, period_s)
        standing = omega[index] == 0.0  # no current or power; the damping is its limit at ω → 0
        current_out[index] = 0.0 if standing else current
        damping_out[index] = k * current / speed
        power_out[index] = 0.0 if standing else supply_v * charge_r / period_s
        regime_out[index] = regime


@dataclass(frozen=True)
class OperatingPoints:
    """The averaged model over arrays of duty cycle and speed (all arrays share one shape).

    `damping_nms_rad` is |z| of (3.15) at the motor shaft, `avg_current_a` |i_AVG|,
    `regenerated_power_w` the power into the supply (3.24), `regime` the `Regime` codes.
    """

    duty: FloatArray
    omega_rad_s: FloatArray
    avg_current_a: FloatArray
    damping_nms_rad: FloatArray
    regenerated_power_w: FloatArray
    regime: npt.NDArray[np.int8]


def _checked_duty(u: npt.ArrayLike) -> FloatArray:
    duty = np.asarray(u, dtype=np.float64)
    if not np.all(np.isfinite(duty)) or np.any((duty < 0.0) | (duty > 1.0)):
        raise ParameterError("u", "duty cycle must be finite and within [0, 1]")
    return duty


def _checked_speed(omega_rad_s: npt.ArrayLike) -> FloatArray:
    speed = np.asarray(omega_rad_s, dtype=np.float64)
    if not np.all(np.isfinite(speed)):
        raise ParameterError("omega_rad_s", "motor speed must be finite")
    return speed


def operating_points(u: npt.ArrayLike, omega_rad_s: npt.ArrayLike, params: PwmDriveParams) -> OperatingPoints:
    """Average current (3.11)/(3.12), damping z(u, ω) (3.15), supply power (3.24) and regime
    (t_N ≤ t_R, (3.10)) for duty cycles u in [0, 1] and motor speeds ω [rad/s], broadcast."""
    duty, speed = np.broadcast_arrays(_checked_duty(u), _checked_speed(omega_rad_s))
    shape = duty.shape
    flat_u = np.ascontiguousarray(duty, dtype=np.float64).ravel()
    flat_w = np.ascontiguousarray(speed, dtype=np.float64).ravel()
    current, damping, power = (np.empty(flat_u.size) for _ in range(3))
    regime = np.empty(flat_u.size, dtype=np.int8)
    circuit = SwitchingCircuit.from_params(params)
    k, inductance, r_p, r_r, clamp_v, supply_v, period = circuit.as_tuple()
    _evaluate_arrays(flat_u, flat_w, k, inductance, r_p, r_r, clamp_v, supply_v, period,
                     current, damping, power, regime)
    return OperatingPoints(
        duty=flat_u.reshape(shape),
        omega_rad_s=flat_w.reshape(shape),
        avg_current_a=current.reshape(shape),
        damping_nms_rad=damping.reshape(shape),
        regenerated_power_w=power.reshape(shape),
        regime=regime.reshape(shape),
    )


def damping(u: npt.ArrayLike, omega_rad_s: npt.ArrayLike, params: PwmDriveParams) -> FloatArray:
    """|z(u, ω)| = k·|i_AVG(u, ω)|/|ω| at the motor shaft [N·m·s/rad], (3.15)."""
    return operating_points(u, omega_rad_s, params).damping_nms_rad


def max_speed_rad_s(params: PwmDriveParams) -> float:
    """ω_MAX = (v_E + 2v_D)/k [rad/s], (3.16): above it the diodes conduct even with u = 0."""
    return (params.supply_voltage_v + 2 * params.diode_forward_voltage_v) / params.torque_constant_nm_per_a


def bridge_short_circuit_damping_nms_rad(params: PwmDriveParams) -> float:
    """z(1, ω) = k²/(R_W + 2R_ON) [N·m·s/rad]: leads shorted through the bridge every period (line B
    of Fig 3.2, section 3.2.1); with R_ON = 0 it is the winding's B_E = k²/R_W of `MotorParams`."""
    circuit = SwitchingCircuit.from_params(params)
    return circuit.torque_constant_nm_per_a**2 / circuit.shorted_resistance_ohm


@numba.njit(cache=True)
def _boundary_duty_kernel(
    omega: FloatArray, k: float, inductance_h: float, r_p: float, r_r: float, clamp_v: float, period_s: float,
    out: FloatArray,
) -> None:
    # t_N(u) − t_R(u) grows monotonically with u, so bisect on the regime test.
    for index in range(omega.size):
        speed = max(abs(omega[index]), _OMEGA_FLOOR_RAD_S)
        low, high = 0.0, 1.0
        if k * speed >= clamp_v:
            high = 0.0
        for _ in range(60):
            if high - low <= 1e-13:
                break
            middle = 0.5 * (low + high)
            regime = operating_point_kernel(middle, speed, k, inductance_h, r_p, r_r, clamp_v, period_s)[3]
            if regime == 2:
                high = middle
            else:
                low = middle
        out[index] = high


def regime_boundary_duty(omega_rad_s: npt.ArrayLike, params: PwmDriveParams) -> FloatArray:
    """The build-up threshold of Fig 3.4: for each speed [rad/s], the duty cycle where t_N = t_R
    in (3.10); above it the current is continuous.  0 at and above ω_MAX (3.16)."""
    speed = _checked_speed(omega_rad_s)
    flat = np.ascontiguousarray(speed, dtype=np.float64).ravel()
    out = np.empty(flat.size)
    k, inductance, r_p, r_r, clamp_v, _supply_v, period = SwitchingCircuit.from_params(params).as_tuple()
    _boundary_duty_kernel(flat, k, inductance, r_p, r_r, clamp_v, period, out)
    return out.reshape(speed.shape)
