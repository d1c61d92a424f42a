"""Online simulation of an actuator model under the inverted u, with the energy of every element.

The state (ϕ_k, θ̇_m, q_C) follows (W4), the model's motor equation ((W5), (W9) or (W12), see
`models`) and (W6), driven only by the time series M_k(t) and u(t): G comes from the simulated
ϕ_k through (W1)–(W3), the friction sign (W7) and the efficiency switch (W11) from the
simulated state.  Classical RK4 with step 2h takes its stages at the gait grid (t, t + h, t + 2h),
where u is known from the inversion.  The state is augmented with the energies that flow:
human input ∫M_k ϕ̇_k, motor resistance ∫R i² (i = (αθ̇_m − u q_C/C)/R, Fig 4) and friction
(∫Φ_fric θ̇_m, or ∫(1 − η) τ_load θ̇_m); spring ½Kϕ_k², inertia ½(J_m + m l²)θ̇_m² and capacitor
q_C²/(2C) are state functions.  Their balance
human = Δspring + Δinertia + resistance + friction + Δcapacitor closes to the integrator's error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .gait_input import KneeGait
from .inversion import Inversion
from .kinematics import crank_angle_rad, screw_discriminant_m2
from .models import (
    ActuatorModel,
    DesignBatch,
    coulomb_friction_nm,
    coulomb_friction_torques_nm,
    motor_accel_rad_s2,
)

FloatArray = npt.NDArray[np.float64]

#: energy elements in the order of `EnergyBreakdown` (the paper's Figs 5–6)
ENERGY_ELEMENTS = ("human_j", "spring_j", "inertia_j", "resistance_j", "friction_j", "capacitor_j")


@dataclass(frozen=True)
class EnergyBreakdown:
    """Energy over the stride per element [J], positive = taken up by the element (human: put in)."""

    human_j: FloatArray
    spring_j: FloatArray
    inertia_j: FloatArray
    resistance_j: FloatArray
    friction_j: FloatArray
    capacitor_j: FloatArray

    @property
    def balance_residual_j(self) -> FloatArray:
        """human − (spring + inertia + resistance + friction + capacitor), 0 for an exact model [J]."""
        return self.human_j - (self.spring_j + self.inertia_j + self.resistance_j + self.friction_j + self.capacitor_j)


@dataclass(frozen=True)
class Simulation:
    """Simulated trajectories at the RK4 steps (every other gait sample) and the energies."""

    t_s: FloatArray
    knee_angle_rad: FloatArray
    motor_velocity_rad_s: FloatArray
    charge_c: FloatArray
    u: FloatArray
    energy: EnergyBreakdown
    rms_tracking_rad: FloatArray  # (W19) over the RK4 steps

    @property
    def delta_charge_c(self) -> FloatArray:
        return self.charge_c[:, -1] - self.charge_c[:, 0]


def crank_ratio_at(knee_angle_rad: FloatArray, designs: DesignBatch, offset_c_m: float) -> FloatArray:
    """G of (W3) at the simulated knee angle, through (W2) and b from (W1): √D/(ad·|sin θ_2|) [rad/m]."""
    theta2 = crank_angle_rad(knee_angle_rad, designs.phi_l_rad[:, 0])
    disc = screw_discriminant_m2(theta2, designs.a_m[:, 0], designs.d_m[:, 0], offset_c_m, designs.gamma_rad[:, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(disc) / (designs.a_m[:, 0] * designs.d_m[:, 0] * np.abs(np.sin(theta2)))


class _Rates:
    """d/dt of (ϕ_k, θ̇_m, q_C, E_human, E_resistance, E_friction) for (W4), (W5)/(W9)/(W12), (W6)."""

    def __init__(self, model: ActuatorModel, designs: DesignBatch, sense: FloatArray) -> None:
        self.model, self.designs = model, designs
        self.lead = designs.lead_m_per_rad[:, 0]
        self.cap = designs.capacitance_f[:, 0]
        self.spring = designs.spring_nm_rad[:, 0]
        self.sense = sense
        self.friction_torques = coulomb_friction_torques_nm(self.lead, model.ballscrew, model.preload_n)

    def __call__(self, state: FloatArray, moment_nm: FloatArray, u: FloatArray) -> FloatArray:
        fixed, lead = self.model.fixed, self.lead
        alpha, res = fixed.motor_constant_nm_per_a, fixed.armature_resistance_ohm
        phi, omega, charge = state[0], state[1], state[2]
        ratio = crank_ratio_at(phi, self.designs, fixed.offset_c_m)
        drive = lead * ratio * (moment_nm - self.spring * phi)
        electrical = -alpha**2 / res * omega + alpha * u * charge / (res * self.cap)
        friction = np.zeros_like(omega)
        if self.model.name == "coulomb":
            friction = coulomb_friction_nm(omega, self.sense, *self.friction_torques)
        accel, eta = motor_accel_rad_s2(self.model, lead, omega, drive, electrical, friction)
        current = (alpha * omega - u * charge / self.cap) / res
        phi_dot = ratio * lead * omega
        load = drive - fixed.nut_mass_kg * lead**2 * accel
        friction_power = friction * omega + (1.0 - eta) * load * omega
        return np.stack([phi_dot, accel, u * current, moment_nm * phi_dot, res * current**2, friction_power])


def simulate(model: ActuatorModel, designs: DesignBatch, gait: KneeGait, inversion: Inversion) -> Simulation:
    """RK4 of the model under the inversion's u from the reference initial state; energies and (W19)."""
    motion = inversion.motion
    rates = _Rates(model, designs, motion.sense[:, 0])
    u = np.nan_to_num(inversion.u)
    moment = np.broadcast_to(gait.knee_moment_nm, u.shape)
    steps = (gait.t_s.size - 1) // 2
    step = 2.0 * gait.step_s
    size = designs.size
    state = np.zeros((6, size))
    state[0] = gait.knee_angle_rad[0]
    state[1] = motion.motor_velocity_rad_s[:, 0]
    state[2] = designs.charge0_c[:, 0]
    trajectory = np.empty((steps + 1, 3, size))
    trajectory[0] = state[:3]
    for k in range(steps):
        i = 2 * k
        k1 = rates(state, moment[:, i], u[:, i])
        k2 = rates(state + 0.5 * step * k1, moment[:, i + 1], u[:, i + 1])
        k3 = rates(state + 0.5 * step * k2, moment[:, i + 1], u[:, i + 1])
        k4 = rates(state + step * k3, moment[:, i + 2], u[:, i + 2])
        state = state + step / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        trajectory[k + 1] = state[:3]
    phi, omega, charge = (trajectory[:, j, :].T for j in range(3))
    energy = _energy(model, designs, phi, omega, charge, state)
    error = gait.knee_angle_rad[::2] - phi
    return Simulation(gait.t_s[::2], phi, omega, charge, u[:, ::2], energy, np.sqrt(np.sum(error**2, axis=-1)))


def _energy(model: ActuatorModel, designs: DesignBatch, phi: FloatArray, omega: FloatArray, charge: FloatArray,
            final: FloatArray) -> EnergyBreakdown:
    fixed = model.fixed
    inertia = fixed.motor_inertia_kg_m2 + fixed.nut_mass_kg * designs.lead_m_per_rad[:, 0] ** 2
    cap, spring = designs.capacitance_f[:, 0], designs.spring_nm_rad[:, 0]
    return EnergyBreakdown(
        human_j=final[3],
        spring_j=0.5 * spring * (phi[:, -1] ** 2 - phi[:, 0] ** 2),
        inertia_j=0.5 * inertia * (omega[:, -1] ** 2 - omega[:, 0] ** 2),
        resistance_j=final[4],
        friction_j=final[5],
        capacitor_j=(charge[:, -1] ** 2 - charge[:, 0] ** 2) / (2.0 * cap),
    )
