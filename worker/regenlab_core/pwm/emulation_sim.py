"""Time simulation of damping emulation under a sinusoidal torque (section 4.3.3, Figs 4.4–4.5).

Both schemes drive the rig (4.7), I_0·q̈ + B_0·q̇ = τ_E + K·i_M with K = k·n, under
τ_E = a·sin(2πft), with the velocity filter T_F·dq̂/dt = q̇ − q̂ and the PI controller
u = k_P·e + k_I·e_I, ė_I = e, of `EmulationController`:

* conventional (complementary switching): e = i_REF − i_M (4.2)–(4.4), i_REF = −B·q̂/K,
  L·di/dt = v_E·u − R·i − K·q̇ (4.1) with u saturated to [−1, 1] (or not, to show the
  linear divergence of (4.10));
* passive switching: e = |i_REF| − |i_M| (4.6), L·di/dt = −R·i − K·sat(u, 0, 1)·q̇ (4.11).
  (4.12) is the time derivative of this PI law; integrating u = k_P·e + k_I·e_I directly is
  equivalent and needs no derivative of |·|.  (The first bracket of (4.12) as printed carries
  a minus sign that differentiating (4.6) does not give; the algebraic form is unaffected.)

The digital-loop delays of the controller are the same first-order Padé states as in
`emulation_linear`.  Energies are integrated as extra ODE states, so they do not depend on
the output decimation.  Power sign: positive = the motor delivers power into the mechanism
(DESIGN convention, battery → joint).  In the simplified passive model (4.11) the open-lead
phase is a pure R–L decay, so the supply port is v_M = (1 − u)·K·q̇ (from (4.1)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from regenlab_schema import PwmDriveParams

from ..errors import RegenLabError
from .damping_emulation import (
    DampingRig,
    EmulationController,
    EmulationRun,
    EmulationScenario,
    output_torque_constant_nm_per_a,
)

FloatArray = npt.NDArray[np.float64]

# State layout of the simulations.
_QD, _QH, _EI, _I, _ZR, _ZD, _WM, _WA, _WR, _WS = range(10)
_N_STATES = 10
# Absolute tolerances per state: rad/s, rad/s, A·s, A, rad/s, duty, J, J, J, J.
_ATOL = np.array([1e-7, 1e-7, 1e-9, 1e-6, 1e-7, 1e-8, 1e-9, 1e-9, 1e-9, 1e-9])
# Velocity scale of the tanh-regularised Coulomb friction [rad/s].
COULOMB_SMOOTHING_RAD_S = 0.01


Rhs = Callable[[float, FloatArray], FloatArray]


@dataclass(frozen=True)
class _Plant:
    """Scalars shared by both right-hand sides (plain floats for speed)."""

    gain_k: float
    resistance: float
    inductance: float
    supply: float
    inertia: float
    rig_damping: float
    coulomb: float
    filter_rate: float
    kp: float
    ki: float
    ref_rate: float  # 2/τ_ref, 0 when no delay
    duty_rate: float  # 2/τ_duty, 0 when no delay
    amplitude: float
    omega: float
    imposed: bool

    @classmethod
    def build(
        cls, drive: PwmDriveParams, rig: DampingRig, controller: EmulationController, scenario: EmulationScenario
    ) -> "_Plant":
        def rate(delay_s: float) -> float:
            return 2.0 / delay_s if delay_s > 0 else 0.0

        return cls(
            gain_k=output_torque_constant_nm_per_a(drive),
            resistance=drive.winding_resistance_ohm,
            inductance=drive.inductance_h,
            supply=drive.supply_voltage_v,
            inertia=rig.inertia_kg_m2,
            rig_damping=rig.damping_nms_rad,
            coulomb=rig.coulomb_friction_nm if scenario.include_coulomb_friction else 0.0,
            filter_rate=1.0 / controller.velocity_filter_time_constant_s,
            kp=controller.proportional_gain_per_a,
            ki=controller.integral_gain_per_a_s,
            ref_rate=rate(controller.reference_delay_s),
            duty_rate=rate(controller.duty_delay_s),
            amplitude=scenario.torque_amplitude_nm,
            omega=2.0 * math.pi * scenario.frequency_hz,
            imposed=scenario.imposed_velocity_rad_s is not None,
        )

    def delayed_velocity(self, x: FloatArray) -> float:
        """q̂ after the reference delay (Padé output 2·z − q̂)."""
        return 2.0 * x[_ZR] - x[_QH] if self.ref_rate else x[_QH]

    def applied_duty(self, x: FloatArray, command: float) -> float:
        """PI output after the duty delay (Padé output 2·z − u)."""
        return 2.0 * x[_ZD] - command if self.duty_rate else command

    def common(self, t: float, x: FloatArray, command: float, dx: FloatArray) -> None:
        """Mechanics (4.7), filter, delay states and energy integrals into dx."""
        velocity, current = x[_QD], x[_I]
        power = self.gain_k * current * velocity
        if not self.imposed:
            friction = self.coulomb * math.tanh(velocity / COULOMB_SMOOTHING_RAD_S) if self.coulomb else 0.0
            torque_e = self.amplitude * math.sin(self.omega * t)
            dx[_QD] = (torque_e + self.gain_k * current - self.rig_damping * velocity - friction) / self.inertia
        dx[_QH] = self.filter_rate * (velocity - x[_QH])
        dx[_ZR] = self.ref_rate * (x[_QH] - x[_ZR])
        dx[_ZD] = self.duty_rate * (command - x[_ZD])
        dx[_WM] = power
        dx[_WA] = power if power > 0.0 else 0.0
        dx[_WR] = self.resistance * current * current


def _conventional_rhs(plant: _Plant, damping: float, saturate: bool) -> Rhs:
    """ẋ of complementary switching, (4.1)–(4.4) with v_M = sat(u, −1, 1)·v_E."""

    def rhs(t: float, x: FloatArray) -> FloatArray:
        dx = np.zeros(_N_STATES)
        error = -damping * plant.delayed_velocity(x) / plant.gain_k - x[_I]  # (4.2)
        command = plant.kp * error + plant.ki * x[_EI]  # (4.4)
        duty = plant.applied_duty(x, command)
        if saturate:
            duty = min(1.0, max(-1.0, duty))
        voltage = plant.supply * duty
        dx[_EI] = error  # (4.3)
        dx[_I] = (voltage - plant.resistance * x[_I] - plant.gain_k * x[_QD]) / plant.inductance  # (4.1)
        dx[_WS] = voltage * x[_I]
        plant.common(t, x, command, dx)
        return dx

    return rhs


def _passive_rhs(plant: _Plant, damping: float) -> Rhs:
    """ẋ of passive switching, (4.11) with the PI on magnitudes (4.6)."""

    def rhs(t: float, x: FloatArray) -> FloatArray:
        dx = np.zeros(_N_STATES)
        error = damping * abs(plant.delayed_velocity(x)) / plant.gain_k - abs(x[_I])  # (4.6)
        command = plant.kp * error + plant.ki * x[_EI]
        duty = min(1.0, max(0.0, plant.applied_duty(x, command)))
        emf = plant.gain_k * x[_QD]
        dx[_EI] = error
        dx[_I] = (-plant.resistance * x[_I] - duty * emf) / plant.inductance  # (4.11)
        dx[_WS] = (1.0 - duty) * emf * x[_I]  # terminal voltage of the open phase is the EMF
        plant.common(t, x, command, dx)
        return dx

    return rhs


def _initial_state(scenario: EmulationScenario) -> FloatArray:
    """Rest with zero current; an imposed velocity starts the filter and delay in steady state."""
    x0 = np.zeros(_N_STATES)
    if scenario.imposed_velocity_rad_s is not None:
        x0[[_QD, _QH, _ZR]] = scenario.imposed_velocity_rad_s
    return x0


def _segments(scenario: EmulationScenario) -> list[tuple[float, float, float]]:
    """(start, end, B) pieces of constant commanded damping."""
    if scenario.step_time_s is None or scenario.step_time_s >= scenario.duration_s:
        return [(0.0, scenario.duration_s, scenario.damping_nms_rad)]
    return [
        (0.0, scenario.step_time_s, scenario.damping_nms_rad),
        (scenario.step_time_s, scenario.duration_s, scenario.damping_after_nms_rad),
    ]


class SolverBudgetExceeded(RegenLabError):
    """A run needed more right-hand-side evaluations than its scenario allows."""


class _EvaluationBudget:
    """Counts right-hand-side evaluations across a run's segments and stops the run at the limit."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.used = 0

    def counted(self, rhs: Rhs) -> Rhs:
        def guarded(t: float, x: FloatArray) -> FloatArray:
            self.used += 1
            if self.used > self.limit:
                raise SolverBudgetExceeded(
                    f"damping emulation stopped at t = {t:.3f} s after {self.limit:,} solver evaluations "
                    "(a saturated fast limit cycle); shorten the duration or lower the PI gains"
                )
            return rhs(t, x)

        return guarded


def _integrate(
    make_rhs: Callable[[float], Rhs], scenario: EmulationScenario, velocity_limit: float
) -> tuple[FloatArray, FloatArray, float | None]:
    """solve_ivp over each constant-B segment; returns output times, states (m, 10), divergence time.

    LSODA switches to its stiff (BDF) mode on the fast current and delay poles (~10⁴ 1/s) and
    back on the slow mechanics; max_step keeps at least 40 steps per forcing period.
    """

    def runaway(t: float, x: FloatArray) -> float:
        return velocity_limit - abs(x[_QD])

    runaway.terminal = True  # type: ignore[attr-defined]
    budget = _EvaluationBudget(scenario.max_solver_evaluations)
    grid = np.arange(0.0, scenario.duration_s + 0.5 * scenario.output_step_s, scenario.output_step_s)
    times, states, state = [], [], _initial_state(scenario)
    max_step = 1.0 / (40.0 * scenario.frequency_hz)
    for start, end, damping in _segments(scenario):
        last = end >= scenario.duration_s
        t_eval = grid[(grid >= start) & ((grid <= end) if last else (grid < end))]
        sol = solve_ivp(
            budget.counted(make_rhs(damping)), (start, end), state, method="LSODA", t_eval=t_eval,
            rtol=1e-7, atol=_ATOL, max_step=max_step, events=runaway,
        )  # fmt: skip
        if sol.status < 0:
            raise RegenLabError(f"damping emulation: integration failed at B = {damping}: {sol.message}")
        times.append(sol.t)
        states.append(sol.y.T)
        if sol.status == 1:
            return np.concatenate(times), np.vstack(states), float(sol.t_events[0][0])
        state = sol.y[:, -1]
    return np.concatenate(times), np.vstack(states), None


def _duty_from_states(
    plant: _Plant, states: FloatArray, damping: FloatArray, passive: bool, saturate: bool
) -> FloatArray:
    """Applied bridge duty on the output grid, the same algebra as the right-hand sides."""
    delayed = 2.0 * states[:, _ZR] - states[:, _QH] if plant.ref_rate else states[:, _QH]
    if passive:
        error = damping * np.abs(delayed) / plant.gain_k - np.abs(states[:, _I])
    else:
        error = -damping * delayed / plant.gain_k - states[:, _I]
    command = plant.kp * error + plant.ki * states[:, _EI]
    duty = 2.0 * states[:, _ZD] - command if plant.duty_rate else command
    if passive:
        return np.clip(duty, 0.0, 1.0)
    return np.clip(duty, -1.0, 1.0) if saturate else duty


def _run(
    scheme: str,
    drive: PwmDriveParams,
    rig: DampingRig,
    controller: EmulationController,
    scenario: EmulationScenario,
    saturate: bool,
) -> EmulationRun:
    plant = _Plant.build(drive, rig, controller, scenario)
    passive = scheme == "passive"

    def make_rhs(damping: float) -> Rhs:
        return _passive_rhs(plant, damping) if passive else _conventional_rhs(plant, damping, saturate)

    limit = scenario.divergence_factor * drive.supply_voltage_v / plant.gain_k
    time_s, states, diverged_at = _integrate(make_rhs, scenario, limit)
    damping = scenario.damping_at(time_s)
    velocity, current = states[:, _QD], states[:, _I]
    torque = plant.gain_k * current
    return EmulationRun(
        scheme=scheme,
        scenario=scenario,
        time_s=time_s,
        velocity_rad_s=velocity,
        filtered_velocity_rad_s=states[:, _QH],
        motor_current_a=current,
        motor_torque_nm=torque,
        ideal_damper_torque_nm=-damping * velocity,
        duty=_duty_from_states(plant, states, damping, passive, saturate),
        motor_power_w=torque * velocity,
        motor_energy_j=states[:, _WM],
        active_energy_j=states[:, _WA],
        resistive_energy_j=states[:, _WR],
        supply_energy_j=states[:, _WS],
        magnetic_energy_j=0.5 * drive.inductance_h * current**2,
        damping_nms_rad=damping,
        diverged_at_s=diverged_at,
    )


def simulate_conventional(
    drive: PwmDriveParams,
    rig: DampingRig,
    controller: EmulationController,
    scenario: EmulationScenario,
    *,
    saturate: bool = True,
) -> EmulationRun:
    """Damping emulation with complementary switching, (4.1)–(4.4), (4.7), (4.8); Figs 4.4–4.5.

    v_M = u·v_E with u saturated to [−1, 1]; ``saturate=False`` runs the linear system (4.10)
    (plus delays), whose growth above B_crit is the eigenvalue of `emulation_linear`.
    """
    return _run("conventional" if saturate else "conventional_linear", drive, rig, controller, scenario, saturate)


def simulate_passive(
    drive: PwmDriveParams, rig: DampingRig, controller: EmulationController, scenario: EmulationScenario
) -> EmulationRun:
    """Damping emulation with passive switching, (4.6), (4.7), (4.11) (PI law of (4.12)); Figs 4.4–4.5."""
    return _run("passive", drive, rig, controller, scenario, saturate=True)
