"""Motor-based damping emulation: parameters and run records (dissertation sections 4.2–4.3).

A current-controlled motor emulates a viscous damper τ_REF = −B·q̂ (4.8) on the mechanism
I_0·q̈ + B_0·q̇ = τ_E + τ_M (4.7).  Two motor controllers are compared: conventional
complementary switching, v_M = u·v_E with u ∈ [−1, 1] (4.1)–(4.4), and passive switching,
which only modulates how much of the back-EMF drives the winding, u ∈ [0, 1] (4.5), (4.6).
This module holds the rig, controller and scenario parameters, the run record and the
closed forms; the linear analysis lives in `emulation_linear` ((4.10), (4.13), Fig 4.3), the
time simulations in `emulation_sim` (Figs 4.4–4.5) and run figures in `emulation_summary`.

Gearhead.  The dissertation writes (4.10) without a gear.  The rig of Table 4.1 has a 72.1:1
gearhead and its I_0, B_0, τ_0 are given at the gearhead output, so everything here is
referred to the output: motor torque τ_M = k·n·i_M, back-EMF v_EMF = k·n·q̇, current
reference i_REF = −B·q̂/(k·n), and the short-circuit limit B_MAX = (k·n)²/R (section 4.6,
(4.16) at u = 1).  In the formulas of this package K = k·n replaces the dissertation's k.

Digital loops.  The continuous model (4.10) with the Table 4.1 values is stable far beyond
B_MAX: over k_P ∈ [1e-4, 1] 1/A, k_I ∈ [1, 1e5] 1/(A·s) and T_F ∈ [1, 100] ms it never loses
stability below B ≈ 8 N·m·s/rad.
The dissertation states that the limit "depends on the control gains, the real-time differentiating
filter time constant, the period of the digital control loops" (section 4.3.2), and the rig
runs its damping loop at 1 kHz and its current loops at 5.8 kHz (section 4.4.1).  The two
loop delays are therefore controller parameters and enter the models as first-order Padé
approximants; with both delays at zero the models are exactly (4.10)–(4.13).  With the
default delays (2 ms and 0.26 ms) and the ``high`` gains B_crit ≈ 1.2 N·m·s/rad; the rig's
measured limit of ≈ 0.69 (section 4.5.1; the rig also has gearhead backlash, section 4.5.2,
and other dynamics the model lacks) corresponds to a reference delay of about 3.9 ms in this model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from regenlab_schema import PwmDriveParams

from ..errors import ParameterError

#: Damping-loop rate of the rig, 1 kHz (section 4.4.1, PIC32 outer loop).
OUTER_LOOP_PERIOD_S = 1.0e-3
#: Current-loop rate of the rig, 5.8 kHz (section 4.4.1, dsPIC33 inner PI loops).
INNER_LOOP_PERIOD_S = 1.0 / 5.8e3

FloatArray = npt.NDArray[np.float64]


def _require(name: str, value: float, low: float, high: float = math.inf, *, low_open: bool = False) -> None:
    ok = (value > low if low_open else value >= low) and value <= high and math.isfinite(value)
    if not ok:
        bracket = "(" if low_open else "["
        raise ParameterError(name, f"{value!r} is outside the allowed range {bracket}{low}, {high}]")


@dataclass(frozen=True)
class DampingRig:
    """The mechanism of the damping-emulation rig, referred to the gearhead output (Table 4.1).

    Values come from the dissertation's least-squares identification with the motor electrically
    disconnected but mechanically connected (section 4.4.1), so I_0 and B_0 include the
    reflected motor rotor and gearhead.
    """

    #: I_0, moment of inertia at the gearhead output [kg·m²] (Table 4.1).
    inertia_kg_m2: float = 0.002
    #: B_0, intrinsic viscous damping at the output [N·m·s/rad] (Table 4.1).
    damping_nms_rad: float = 0.013
    #: τ_0, Coulomb friction at the output [N·m] (Table 4.1, used in (4.14)); (4.7) omits it.
    coulomb_friction_nm: float = 0.0173
    #: l, lever arm length from the output shaft to the handle [m] (Table 4.1).
    lever_arm_m: float = 0.1

    def __post_init__(self) -> None:
        _require("inertia_kg_m2", self.inertia_kg_m2, 0.0, 100.0, low_open=True)
        _require("damping_nms_rad", self.damping_nms_rad, 0.0, 1000.0)
        _require("coulomb_friction_nm", self.coulomb_friction_nm, 0.0, 1000.0)
        _require("lever_arm_m", self.lever_arm_m, 0.0, 10.0, low_open=True)


@dataclass(frozen=True)
class EmulationController:
    """PI current controller, velocity filter and digital-loop delays (sections 4.2–4.3).

    The same structure serves both schemes: u = k_P·e + k_I·e_I with ė_I = e, where
    e = i_REF − i_M for complementary switching (4.2)–(4.4) and e = |i_REF| − |i_M| for
    passive switching (4.6).  The dissertation gives no gain values; the presets below are chosen
    to reproduce its qualitative findings (see `EMULATION_CONTROLLER_PRESETS`).

    The delays model the digital implementation (section 4.4.1) as pure delays, each
    represented by one first-order Padé state: `reference_delay_s` between the filtered
    velocity q̂ and the current reference i_REF (1 kHz damping loop: ½ period for the
    backward-difference velocity, ½ period zero-order hold, one period computation, 2 ms in
    all), `duty_delay_s` between the PI output and the bridge (5.8 kHz current loop: ½ period
    hold plus one period computation, 1.5 periods).  Zero disables a delay.
    """

    #: k_P, proportional gain, duty per ampere of error [1/A] ((4.4)).
    proportional_gain_per_a: float = 0.02
    #: k_I, integral gain, duty per ampere-second of integrated error [1/(A·s)] ((4.4)).
    integral_gain_per_a_s: float = 200.0
    #: T_F, time constant of the first-order velocity filter q̇ → q̂ [s] (section 4.3.2).
    velocity_filter_time_constant_s: float = 5.0e-3
    #: Delay from q̂ to i_REF [s]; 2 periods of the 1 kHz damping loop by default.
    reference_delay_s: float = 2.0 * OUTER_LOOP_PERIOD_S
    #: Delay from the PI output to the bridge duty [s]; 1.5 periods of the 5.8 kHz loop.
    duty_delay_s: float = 1.5 * INNER_LOOP_PERIOD_S

    def __post_init__(self) -> None:
        _require("proportional_gain_per_a", self.proportional_gain_per_a, 0.0, 1.0e3)
        _require("integral_gain_per_a_s", self.integral_gain_per_a_s, 0.0, 1.0e7)
        _require("velocity_filter_time_constant_s", self.velocity_filter_time_constant_s, 0.0, 10.0, low_open=True)
        _require("reference_delay_s", self.reference_delay_s, 0.0, 1.0)
        _require("duty_delay_s", self.duty_delay_s, 0.0, 1.0)


#: Controller presets (the dissertation gives no gain values; these reproduce its findings).
#: ``high`` (the default): gains raised and shared by both schemes as in Fig 4.5; complementary
#: switching then loses stability below B_MAX (B_crit ≈ 1.2 N·m·s/rad) while passive switching
#: only tracks worse.  ``moderate``: lower gains for the Fig 4.4 case (B = 1.4 N·m·s/rad, 5 Hz),
#: where the conventional loop stays stable but leaks energy; the same values also give the
#: passive loop good tracking, so the two separately tuned sets of Fig 4.4 coincide here.
#: Lower conventional gains leave more of the motor's own back-EMF damping unrejected, which
#: raises the stability limit at the cost of tracking (the trade-off of section 4.5.2).
EMULATION_CONTROLLER_PRESETS: dict[str, EmulationController] = {
    "high": EmulationController(),
    "moderate": EmulationController(proportional_gain_per_a=0.01, integral_gain_per_a_s=30.0),
}


def output_torque_constant_nm_per_a(drive: PwmDriveParams) -> float:
    """K = k·n, motor torque per ampere and back-EMF per output rad/s at the gearhead output
    [N·m/A] = [V·s/rad] (section 4.4.1, τ_M ≈ k·n·i_M)."""
    return drive.torque_constant_nm_per_a * drive.gear_ratio


def ideal_damper_velocity_amplitude(
    damping_nms_rad: float, rig: DampingRig, torque_amplitude_nm: float, frequency_hz: float
) -> float:
    """Steady-state velocity amplitude of the ideal emulation (4.9) under τ_E = a·sin(2πft).

    |q̇| = a / √((B_0 + B)² + (I_0·2πf)²)  [rad/s]; B = 0 gives the rig without motor torque.
    """
    _require("damping_nms_rad", damping_nms_rad, 0.0)
    _require("frequency_hz", frequency_hz, 0.0, low_open=True)
    omega = 2.0 * math.pi * frequency_hz
    total_damping = rig.damping_nms_rad + damping_nms_rad
    return abs(torque_amplitude_nm) / math.hypot(total_damping, rig.inertia_kg_m2 * omega)


@dataclass(frozen=True)
class EmulationScenario:
    """External torque and damping schedule of one run (section 4.3.3).

    τ_E = a·sin(2πft) [N·m]; B = `damping_nms_rad` until `step_time_s`, then
    `damping_after_nms_rad` (no step when `step_time_s` is None).  The default is the
    Fig 4.5 case: 5 Hz, B stepping 0.1 → 1.5 N·m·s/rad at t = 1 s; a = 0.5 N·m is 5 N at the
    0.1 m lever arm (Table 4.1).  `imposed_velocity_rad_s` replaces (4.7) by a constant
    imposed velocity (τ_E is then ignored).  A run stops and is marked diverged when
    |q̇| exceeds `divergence_factor`·v_E/K, the speed at which the back-EMF equals the
    supply (section 4.4.2).  `output_step_s` is the spacing of the returned samples.
    `max_solver_evaluations` bounds the work of one run: a conventional loop saturating in a
    fast limit cycle can otherwise need millions of right-hand-side evaluations.
    """

    torque_amplitude_nm: float = 0.5
    frequency_hz: float = 5.0
    damping_nms_rad: float = 0.1
    damping_after_nms_rad: float = 1.5
    step_time_s: float | None = 1.0
    duration_s: float = 2.0
    imposed_velocity_rad_s: float | None = None
    include_coulomb_friction: bool = False
    divergence_factor: float = 10.0
    output_step_s: float = 2.0e-4
    max_solver_evaluations: int = 400_000

    def __post_init__(self) -> None:
        _require("torque_amplitude_nm", self.torque_amplitude_nm, 0.0, 1.0e3)
        _require("frequency_hz", self.frequency_hz, 0.0, 1.0e4, low_open=True)
        _require("damping_nms_rad", self.damping_nms_rad, 0.0, 1.0e3)
        _require("damping_after_nms_rad", self.damping_after_nms_rad, 0.0, 1.0e3)
        _require("duration_s", self.duration_s, 0.0, 1.0e3, low_open=True)
        if self.step_time_s is not None:
            _require("step_time_s", self.step_time_s, 0.0, self.duration_s, low_open=True)
        if self.imposed_velocity_rad_s is not None:
            _require("imposed_velocity_rad_s", self.imposed_velocity_rad_s, -1.0e4, 1.0e4)
        _require("divergence_factor", self.divergence_factor, 0.0, 1.0e6, low_open=True)
        _require("output_step_s", self.output_step_s, 0.0, self.duration_s, low_open=True)
        _require("max_solver_evaluations", self.max_solver_evaluations, 1.0, 1.0e9)

    def damping_at(self, time_s: FloatArray) -> FloatArray:
        """Commanded B(t) [N·m·s/rad] on a time array [s]."""
        t = np.asarray(time_s, dtype=np.float64)
        if self.step_time_s is None:
            return np.full_like(t, self.damping_nms_rad)
        return np.where(t < self.step_time_s, self.damping_nms_rad, self.damping_after_nms_rad)

    def external_torque(self, time_s: FloatArray) -> FloatArray:
        """τ_E(t) = a·sin(2πft) [N·m]."""
        t = np.asarray(time_s, dtype=np.float64)
        return self.torque_amplitude_nm * np.sin(2.0 * math.pi * self.frequency_hz * t)


@dataclass(frozen=True)
class EmulationRun:
    """One simulated run, all arrays of shape (m,) on the output grid.

    scheme: ``conventional``, ``conventional_linear`` or ``passive``.  time_s [s],
    velocity_rad_s q̇, filtered_velocity_rad_s q̂ [rad/s], motor_current_a i_M [A],
    motor_torque_nm τ_M = K·i_M and ideal_damper_torque_nm −B·q̇ [N·m], duty u as applied by the
    bridge [1], motor_power_w τ_M·q̇ (positive into the mechanism) [W], motor_energy_j its
    integral [J], active_energy_j the integral of its positive part [J], resistive_energy_j
    ∫R·i² [J], supply_energy_j ∫v_M·i (positive = the supply delivers) [J], magnetic_energy_j
    ½·L·i_M² [J], damping_nms_rad the commanded B [N·m·s/rad].  Energy balance of (4.1):
    supply = magnetic + resistive + motor.  diverged_at_s is the time |q̇| crossed the divergence
    limit (None if it never did).
    """

    scheme: str
    scenario: EmulationScenario
    time_s: FloatArray
    velocity_rad_s: FloatArray
    filtered_velocity_rad_s: FloatArray
    motor_current_a: FloatArray
    motor_torque_nm: FloatArray
    ideal_damper_torque_nm: FloatArray
    duty: FloatArray
    motor_power_w: FloatArray
    motor_energy_j: FloatArray
    active_energy_j: FloatArray
    resistive_energy_j: FloatArray
    supply_energy_j: FloatArray
    magnetic_energy_j: FloatArray
    damping_nms_rad: FloatArray
    diverged_at_s: float | None

    @property
    def diverged(self) -> bool:
        """True when the run stopped at the divergence limit."""
        return self.diverged_at_s is not None

    def to_dict(self, every: int = 1) -> dict[str, object]:
        """Plain lists of floats for plotting, keeping every `every`-th sample."""
        if every < 1:
            raise ParameterError("every", f"{every!r} is outside the allowed range [1, inf)")
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        out: dict[str, object] = {name: values[::every].tolist() for name, values in arrays.items()}
        out.update(scheme=self.scheme, diverged=self.diverged, diverged_at_s=self.diverged_at_s)
        return out


_ARRAY_FIELDS = (
    "time_s",
    "velocity_rad_s",
    "filtered_velocity_rad_s",
    "motor_current_a",
    "motor_torque_nm",
    "ideal_damper_torque_nm",
    "duty",
    "motor_power_w",
    "motor_energy_j",
    "active_energy_j",
    "resistive_energy_j",
    "supply_energy_j",
    "magnetic_energy_j",
    "damping_nms_rad",
)
