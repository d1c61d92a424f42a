"""u-inversion of the crank-slider paper, (W13)–(W17), for each of the three models.

The motor equation of the model (see `models`) solved for u·x_3 (x_3 = q_C) on the
reference motion gives (W17) and its friction forms,

    u·x_3 = (RC/α)·(J_m θ̈_m + η(m l² θ̈_m − l G (M_k − Kϕ_k)) + (α²/R) θ̇_m + Φ_fric(θ̇_m)),

(W6) multiplied by x_3 (W13) and integrated (W14)–(W15) gives (W16),

    x_3(t)² = 2·(−(1/(RC))∫₀ᵗ (u x_3)² dτ + (α/R)∫₀ᵗ (u x_3) θ̇_m dτ) + x_3(0)²,

and u = (u x_3)/x_3.  The integrals are cumulative trapezoids on the gait grid.  For the
efficiency model η is read from the reference (W11); for the Coulomb model the sign of
(W7)–(W8) from the reference θ̇_m.  A design is feasible when its geometry is (kinematics),
x_3² stays positive (u real and the capacitor charged) and |u| ≤ 1.  Everything is
vectorised over a `DesignBatch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .gait_input import KneeGait
from .kinematics import MotorMotion, motor_motion
from .models import (
    ActuatorModel,
    DesignBatch,
    coulomb_friction_nm,
    coulomb_friction_torques_nm,
    load_torque_nm,
    screw_efficiency,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Inversion:
    """u(t) and x_3(t) = q_C(t) of each design (rows) along the stride (columns), (W13)–(W17)."""

    motion: MotorMotion
    u_charge_c: FloatArray  # u·x_3 of (W17)
    charge_c: FloatArray  # x_3 from (W16) (NaN where x_3² ≤ 0)
    u: FloatArray
    efficiency: FloatArray  # η of (W11) along the stride (1 for the basic and Coulomb models)
    friction_nm: FloatArray  # Φ_fric of (W7) along the stride (0 unless Coulomb)
    feasible: BoolArray
    reason: npt.NDArray[np.str_]

    @property
    def delta_charge_c(self) -> FloatArray:
        """q_C(T) − q_C(0), minus the cost (W18) [C] (NaN when infeasible)."""
        return np.where(self.feasible, self.charge_c[:, -1] - self.charge_c[:, 0], np.nan)

    @property
    def u_max(self) -> FloatArray:
        """max |u| over the stride (inf where u is not real)."""
        return np.where(np.all(np.isfinite(self.u), axis=-1), np.nanmax(np.abs(self.u), axis=-1, initial=0.0), np.inf)


def cumulative_trapezoid(values: FloatArray, step_s: float) -> FloatArray:
    """∫₀ᵗ values dτ on a uniform grid (0 at t = 0), along the last axis: the integrals of (W14)–(W16)."""
    out = np.zeros_like(values)
    np.cumsum(0.5 * step_s * (values[..., 1:] + values[..., :-1]), axis=-1, out=out[..., 1:])
    return out


def invert(model: ActuatorModel, designs: DesignBatch, gait: KneeGait) -> Inversion:
    """u of each design that makes the model follow the gait exactly, (W13)–(W17)."""
    fixed = model.fixed
    alpha, resistance = fixed.motor_constant_nm_per_a, fixed.armature_resistance_ohm
    lead = designs.lead_m_per_rad
    motion = motor_motion(gait.knee_angle_rad, gait.knee_velocity_rad_s, gait.knee_accel_rad_s2, designs.a_m,
                          designs.d_m, fixed.offset_c_m, designs.gamma_rad, designs.phi_l_rad, lead)
    w, wd = motion.motor_velocity_rad_s, motion.motor_accel_rad_s2
    load = load_torque_nm(lead, motion.crank_ratio_rad_per_m, gait.knee_moment_nm, designs.spring_nm_rad,
                          gait.knee_angle_rad, fixed.nut_mass_kg, wd)
    eta = (screw_efficiency(load * w, model.ballscrew.force_driven_efficiency) if model.name == "efficiency"
           else np.ones_like(load))
    friction = np.zeros_like(load)
    if model.name == "coulomb":
        extension, retraction = coulomb_friction_torques_nm(lead, model.ballscrew, model.preload_n)
        friction = coulomb_friction_nm(w, motion.sense, extension, retraction)
    rc = resistance * designs.capacitance_f
    u_x3 = rc / alpha * (fixed.motor_inertia_kg_m2 * wd - eta * load + alpha**2 / resistance * w + friction)
    x3_squared = (2.0 * (-cumulative_trapezoid(u_x3**2, gait.step_s) / rc
                         + alpha / resistance * cumulative_trapezoid(u_x3 * w, gait.step_s))
                  + designs.charge0_c**2)
    with np.errstate(invalid="ignore", divide="ignore"):
        x3 = np.where(x3_squared > 0.0, np.sqrt(np.maximum(x3_squared, 0.0)), np.nan)
        u = u_x3 / x3
    feasible, reason = _feasibility(motion, x3_squared, u)
    return Inversion(motion, u_x3, x3, u, eta, friction, feasible, reason)


def _feasibility(motion: MotorMotion, x3_squared: FloatArray, u: FloatArray) -> tuple[BoolArray, npt.NDArray[np.str_]]:
    """Section IV's constraints: real b and G, real u (x_3² > 0), −1 ≤ u ≤ 1."""
    geometry = motion.feasible
    with np.errstate(invalid="ignore"):
        real_u = geometry & np.all(x3_squared > 0.0, axis=-1)
        bounded = real_u & np.all(np.abs(np.nan_to_num(u, nan=np.inf)) <= 1.0, axis=-1)
    reason = np.where(~geometry, motion.reason,
                      np.where(~real_u, "u is not real: x_3² of (W16) reaches zero (the capacitor would empty)",
                               np.where(~bounded, "|u| exceeds 1 somewhere in the stride", "")))
    return bounded, reason
