"""PI current feedback with back-calculation anti-windup (3.20)–(3.21), the combined
feedforward + feedback controller of section 3.3.2.3, and a tracking simulation (Fig 3.10).

Controller.  The setpoint is i_DES = |z_DES·ω/k| (3.20), the error e = i_DES − |i_AVG|, and
u = sat[0,1](u_FF + k_p·e + k_i·e_INT) (3.21) with u_FF = 0 for feedback alone.  The integral
accumulates e_INT ← e_INT + T_s·e each period; when u saturates, back-calculation [71] with
tracking time T_t = T_s resets it to the value that puts the unsaturated output exactly on
the limit, e_INT ← e_INT + (u − v)/k_i (v the unsaturated output).  The next period's output
is then limit + k_p·(e' − e) + k_i·T_s·e', which is inside [0, 1] as soon as e' has the
opposite sign of e: the controller leaves saturation in one step.  Saturation and
anti-windup act on the total u_FF + u_FB, as section 3.3.2.3 requires.

Plant.  `simulate_tracking` assumes the averaged current follows the averaged model's
steady-state current (3.11)/(3.12) at the applied duty with a first-order lag of
λ_P = L/(R_W + 2R_ON) (Table 3.1), integrated exactly over each feedback period with the duty
held, and that the controller measures this averaged current (no PWM ripple, no noise).
The plant may use other parameters than the controller's nominal set, to show the
feedforward's steady-state error under model error (section 3.3.2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError
from .averaged import SwitchingCircuit, damping, operating_point_kernel
from .inversion import FeedforwardInverter
from .lookup import FeedforwardTable, build_table, lookup
from .metrics import DESIGN_SPEED_RAD_S

FloatArray = npt.NDArray[np.float64]
Mode = Literal["feedforward", "feedback", "combined"]

#: the dissertation's rates (section 3.3.2 experiments and section 4.4.1): feedback at 5.8 kHz, feedforward 500 Hz–1 kHz
FEEDBACK_RATE_HZ = 5800.0
FEEDFORWARD_RATE_HZ = 1000.0
_OMEGA_FLOOR_RAD_S = 1e-6


def desired_current_a(target_damping_nms_rad: npt.ArrayLike, omega_rad_s: npt.ArrayLike,
                      torque_constant_nm_per_a: float) -> FloatArray:
    """The current setpoint i_DES = |z_DES·ω/k| [A] of (3.20)."""
    return np.abs(np.asarray(target_damping_nms_rad, dtype=np.float64)
                  * np.asarray(omega_rad_s, dtype=np.float64) / torque_constant_nm_per_a)


@dataclass(frozen=True)
class PiGains:
    """Gains of (3.21): k_p [duty/A], k_i [duty/(A·s)], at the feedback period T_s [s]."""

    kp_per_a: float
    ki_per_a_s: float
    sample_period_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.kp_per_a) and self.kp_per_a >= 0.0):
            raise ParameterError("kp_per_a", "proportional gain must be finite and ≥ 0")
        if not (math.isfinite(self.ki_per_a_s) and self.ki_per_a_s >= 0.0):
            raise ParameterError("ki_per_a_s", "integral gain must be finite and ≥ 0")
        if not 0.0 < self.sample_period_s <= 1.0:
            raise ParameterError("sample_period_s", "feedback period must be within (0, 1] s")


def default_pi_gains(params: PwmDriveParams, sample_rate_hz: float = FEEDBACK_RATE_HZ) -> PiGains:
    """PI gains of (3.21) for a drive (a choice of this module; the dissertation gives none).

    In the continuous regime the plant's static gain is about g = (v_E + 2v_D)/(R_W + 2R_ON)
    amperes per unit duty (the plane slope α1 of section 4.4.2); the gains put the integral
    loop gain per period at k_i·T_s·g = 0.3 and the proportional one at k_p·g = 0.2, which is
    well damped with the λ_P lag at 5.8 kHz.  In the discontinuous regime g is far smaller,
    so the same gains are slow there (the control nonlinearity of section 3.4).
    """
    if not 1.0 <= sample_rate_hz <= 1e6:
        raise ParameterError("sample_rate_hz", "feedback rate must be within [1, 1e6] Hz")
    circuit = SwitchingCircuit.from_params(params)
    gain_a = circuit.clamp_voltage_v / circuit.shorted_resistance_ohm
    period = 1.0 / sample_rate_hz
    return PiGains(kp_per_a=0.2 / gain_a, ki_per_a_s=0.3 / (gain_a * period), sample_period_s=period)


class PiCurrentController:
    """Discrete PI current controller (3.20)–(3.21) with back-calculation anti-windup [71] on
    the total duty u_FF + u_FB (section 3.3.2.3).  `integral_a_s` is e_INT."""

    def __init__(self, gains: PiGains, *, anti_windup: bool = True) -> None:
        self.gains = gains
        self.anti_windup = anti_windup
        self.integral_a_s = 0.0

    def step(self, desired_current_a: float, measured_current_a: float, u_feedforward: float = 0.0) -> float:
        """One period: the duty u = sat[0,1](u_FF + k_p·e + k_i·e_INT), e = i_DES − |i_AVG| (3.21)."""
        gains = self.gains
        error = desired_current_a - abs(measured_current_a)
        self.integral_a_s += gains.sample_period_s * error
        unsaturated = u_feedforward + gains.kp_per_a * error + gains.ki_per_a_s * self.integral_a_s
        duty = min(max(unsaturated, 0.0), 1.0)
        if self.anti_windup and duty != unsaturated and gains.ki_per_a_s > 0.0:
            self.integral_a_s += (duty - unsaturated) / gains.ki_per_a_s
        return duty

    def reset(self) -> None:
        """Clear the integral term e_INT."""
        self.integral_a_s = 0.0


def square_wave_damping(t_s: npt.ArrayLike, omega_rad_s: npt.ArrayLike, params: PwmDriveParams, *,
                        low_fraction: float = 0.01, high_fraction: float = 0.75, period_s: float = 0.5) -> FloatArray:
    """The Fig 3.10 reference: damping switching between `low_fraction` and `high_fraction`
    of the maximum z(1, ω) (3.15) [N·m·s/rad], low for the first half of each period."""
    if not 0.0 <= low_fraction <= 1.0 or not 0.0 <= high_fraction <= 1.0:
        raise ParameterError("low_fraction", "damping fractions must be within [0, 1]")
    if not period_s > 0.0:
        raise ParameterError("period_s", "square-wave period must be positive")
    time = np.asarray(t_s, dtype=np.float64)
    high = np.mod(time, period_s) >= 0.5 * period_s
    return np.where(high, high_fraction, low_fraction) * damping(1.0, omega_rad_s, params)


@dataclass(frozen=True)
class TrackingTrace:
    """Time series of a tracking run, one entry per feedback period, for plotting.

    `damping_nms_rad` is k·|i|/ω of the plant's current `current_a`; `u` the applied
    duty, `u_feedforward` the held u_FF (0 when unused), `desired_current_a` i_DES (3.20).
    """

    mode: str
    t_s: FloatArray
    omega_rad_s: FloatArray
    reference_damping_nms_rad: FloatArray
    damping_nms_rad: FloatArray
    current_a: FloatArray
    desired_current_a: FloatArray
    u: FloatArray
    u_feedforward: FloatArray


def _feedforward_function(
    kind: str, params: PwmDriveParams, table: FeedforwardTable | None,
) -> Callable[[float, float, float], float]:
    if kind == "newton":
        inverter = FeedforwardInverter(params)
        return lambda z, w, i: inverter.update(z, w)
    if kind == "table":
        prepared = table or build_table(params, report_density=0)
        return lambda z, w, i: float(lookup(prepared, i, w))
    raise ParameterError("feedforward", "feedforward must be 'newton' (3.17)–(3.19) or 'table' (4.15)")


def simulate_tracking(
    params: PwmDriveParams, mode: Mode = "combined", *, duration_s: float = 1.0,
    omega_rad_s: float = 3.0 * DESIGN_SPEED_RAD_S / 8.0, reference: FloatArray | None = None,
    plant_params: PwmDriveParams | None = None, gains: PiGains | None = None,
    feedback_rate_hz: float = FEEDBACK_RATE_HZ, feedforward_rate_hz: float = FEEDFORWARD_RATE_HZ,
    feedforward: Literal["newton", "table"] = "newton", table: FeedforwardTable | None = None,
    shaped_setpoint: bool = False,
) -> TrackingTrace:
    """Damping tracking at constant motor speed with feedforward (3.17)–(3.19) or (4.15),
    PI feedback (3.20)–(3.21), or both (section 3.3.2.3), against the averaged plant.

    The loop runs at `feedback_rate_hz`; u_FF is recomputed at `feedforward_rate_hz` and held.
    `reference` gives z_DES per feedback period (default: the Fig 3.10 square wave, 1 %→75 %
    of z(1, ω) at 3ω_D/8 = 262.5 rad/s, period 0.5 s).  The controller uses `params`; the
    plant uses `plant_params` (default the same) and the lag λ_P = L/(R_W + 2R_ON).

    `shaped_setpoint=True` is a two-degree-of-freedom variant that is not in the dissertation: the PI
    compares the current with the i_DES the feedforward last acted on, delayed one period
    and lagged by the nominal λ_P (what an exact feedforward would produce), instead of
    i_DES itself, so a reference step does not wind the integral up while the current is
    still moving.
    """
    if mode not in ("feedforward", "feedback", "combined"):
        raise ParameterError("mode", "mode must be 'feedforward', 'feedback' or 'combined'")
    if not 0.0 < duration_s <= 60.0:
        raise ParameterError("duration_s", "duration must be within (0, 60] s")
    if not 0.0 < feedforward_rate_hz <= feedback_rate_hz:
        raise ParameterError("feedforward_rate_hz", "feedforward rate must be within (0, feedback rate]")
    gains = gains or default_pi_gains(params, feedback_rate_hz)
    period = 1.0 / feedback_rate_hz
    t_s = np.arange(int(round(duration_s * feedback_rate_hz))) * period
    speed = max(abs(omega_rad_s), _OMEGA_FLOOR_RAD_S)
    z_ref = square_wave_damping(t_s, speed, params) if reference is None else np.asarray(reference, dtype=np.float64)
    if z_ref.shape != t_s.shape:
        raise ParameterError("reference", f"reference needs one value per feedback period ({t_s.size})")
    plant = SwitchingCircuit.from_params(plant_params or params)
    k_p, l_p, r_pp, r_rp, clamp_p, _v, period_p = plant.as_tuple()
    decay = math.exp(-period / (l_p / r_pp))
    nominal = SwitchingCircuit.from_params(params)
    nominal_decay = math.exp(-period * nominal.shorted_resistance_ohm / nominal.inductance_h)
    i_des = desired_current_a(z_ref, speed, params.torque_constant_nm_per_a)
    controller = PiCurrentController(gains)
    feedforward_of = _feedforward_function(feedforward, params, table) if mode != "feedback" else None
    current, duty, held = np.zeros(t_s.size), np.zeros(t_s.size), np.zeros(t_s.size)
    # the feedforward runs on feedback periods where its own clock ticks (held in between)
    ff_tick = np.floor(t_s * feedforward_rate_hz + 1e-9)
    ff_due = np.concatenate([[True], ff_tick[1:] != ff_tick[:-1]])
    i_now, u_ff, i_shaped, i_target = 0.0, 0.0, 0.0, 0.0
    for step in range(t_s.size):
        if feedforward_of is None:
            i_target = float(i_des[step])
        elif ff_due[step]:
            u_ff = feedforward_of(float(z_ref[step]), speed, float(i_des[step]))
            i_target = float(i_des[step])
        current[step] = i_now
        if mode == "feedforward":
            u = u_ff
        else:
            u = controller.step(i_shaped if shaped_setpoint else float(i_des[step]), i_now, u_ff)
        i_shaped = i_target + (i_shaped - i_target) * nominal_decay
        duty[step], held[step] = u, u_ff
        steady = operating_point_kernel(u, speed, k_p, l_p, r_pp, r_rp, clamp_p, period_p)[0]
        i_now = steady + (i_now - steady) * decay
    return TrackingTrace(mode, t_s, np.full(t_s.size, speed), z_ref,
                         plant.torque_constant_nm_per_a * current / speed, current, i_des, duty, held)


@dataclass(frozen=True)
class EdgeMetrics:
    """Response to one reference step: rise time to 90 % of the step [s], settling time into
    a ±`band` relative band around the new reference for good [s] (both inf if never), and
    the mean relative damping error over the last fifth of the plateau."""

    t_edge_s: float
    rising: bool
    rise_time_s: float
    settle_time_s: float
    steady_state_rel_error: float


def edge_metrics(trace: TrackingTrace, band: float = 0.02) -> list[EdgeMetrics]:
    """Rise time, settling time (±`band` relative) and steady-state error of the damping for
    every reference step after the first plateau: the square-wave task of section 3.5.2 (Fig 3.10)."""
    reference, response, t_s = trace.reference_damping_nms_rad, trace.damping_nms_rad, trace.t_s
    edges = np.flatnonzero(np.diff(reference) != 0.0) + 1
    ends = np.append(edges[1:], reference.size)
    out = []
    for start, end in zip(edges, ends):
        before, after = reference[start - 1], reference[start]
        progress = (response[start:end] - before) / (after - before)
        reached = np.flatnonzero(progress >= 0.9)
        rise = float(t_s[start + reached[0]] - t_s[start]) if reached.size else math.inf
        relative = np.abs(response[start:end] - after) / after
        outside = np.flatnonzero(relative > band)
        if outside.size == 0:
            settle = 0.0
        elif outside[-1] == end - start - 1:
            settle = math.inf
        else:
            settle = float(t_s[start + outside[-1] + 1] - t_s[start])
        steady = float(np.mean(relative[-max((end - start) // 5, 1):]))
        out.append(EdgeMetrics(float(t_s[start]), bool(after > before), rise, settle, steady))
    return out
