"""The three actuator models of the crank-slider paper: what each adds to the motor equation.

All three share (W4) ϕ̇_k = G·l·θ̇_m and (W6) q̇_C = (αu/R)·θ̇_m − u²q_C/(RC).  Their second
state equation is one form,

    J_m·θ̈_m + η·(m·l²·θ̈_m − l·G·(M_k − K·ϕ_k)) + (α²/R)·θ̇_m − (αu/(RC))·q_C + Φ_fric(θ̇_m) = 0,

with η = 1, Φ_fric = 0 for the basic model (W5); η = 1 and the Coulomb ballscrew friction
(W7)–(W8) for the Coulomb model (W9); and Φ_fric = 0 with η switched between η_F and 1/η_F by
the direction of the screw's power flow (W10)–(W11) for the efficiency model (W12).
τ_load = l·G·(M_k − K·ϕ_k) − m·l²·θ̈_m is the torque the force side puts on the screw; its power
τ_load·θ̇_m > 0 means the force drives the screw (η = η_F), otherwise the torque does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt
from regenlab_schema import (
    ACTUATOR_MODELS,
    BallscrewFriction,
    CrankSliderDesign,
    CrankSliderFixed,
)

from ..errors import ParameterError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DesignBatch:
    """Designs as columns (shape (P, 1) each), so that they broadcast against a stride (N,)."""

    capacitance_f: FloatArray
    spring_nm_rad: FloatArray
    a_m: FloatArray
    d_m: FloatArray
    gamma_rad: FloatArray
    phi_l_rad: FloatArray
    lead_mm_per_rev: FloatArray
    charge0_c: FloatArray

    @classmethod
    def of(cls, designs: Sequence[CrankSliderDesign]) -> DesignBatch:
        """A batch of the given designs, in order."""
        return cls(**{f.name: np.array([[getattr(d, f.name)] for d in designs], dtype=np.float64) for f in fields(cls)})

    @classmethod
    def from_matrix(cls, x: FloatArray) -> DesignBatch:
        """Rows of (C, K, a, d, γ, ϕ_l, l [mm/rev], q_C0), the order of `CrankSliderDesign`'s fields."""
        return cls(*(np.ascontiguousarray(x[:, j : j + 1], dtype=np.float64) for j in range(len(fields(cls)))))

    @property
    def size(self) -> int:
        return int(self.capacitance_f.shape[0])

    @property
    def lead_m_per_rad(self) -> FloatArray:
        """l of (W4)–(W20): nut travel per radian of screw [m/rad]."""
        return self.lead_mm_per_rev * 1e-3 / (2.0 * math.pi)

    def design(self, index: int) -> CrankSliderDesign:
        """Row `index` as a validated design."""
        return CrankSliderDesign(**{f.name: float(getattr(self, f.name)[index, 0]) for f in fields(self)})


@dataclass(frozen=True)
class ActuatorModel:
    """One of the paper's models with its fixed parameters (Table III) and ballscrew.

    `preload_n` is the resolved F_P of (W8) (used by the Coulomb model only)."""

    name: str
    fixed: CrankSliderFixed
    ballscrew: BallscrewFriction
    preload_n: float = 0.0

    def __post_init__(self) -> None:
        if self.name not in ACTUATOR_MODELS:
            raise ParameterError("model", f"{self.name!r} is not one of {', '.join(ACTUATOR_MODELS)}")

    @property
    def resistance_ohm(self) -> float:
        return self.fixed.armature_resistance_ohm

    @property
    def motor_constant(self) -> float:
        return self.fixed.motor_constant_nm_per_a


def coulomb_friction_torques_nm(lead_m_per_rad: npt.ArrayLike, ballscrew: BallscrewFriction,
                                preload_n: float) -> tuple[FloatArray, FloatArray]:
    """|τ_fric| of (W8) for screw extension (upper signs) and retraction (lower signs) [N·m].

    τ_fric = F_P·R_pitch·(2πR_pitch·μ ± l·cos α)/(2πR_pitch·cos α ∓ μ·l), with l the lead in the
    unit of (W4)–(W6) (m/rad), as the paper writes one symbol l throughout (at μ = 0 both are
    F_P·l/(2π); read with l in m/rev they would be the preload's whole lead torque F_P·l)."""
    lead = np.asarray(lead_m_per_rad, dtype=np.float64)
    r, mu, cos_a = ballscrew.pitch_radius_m, ballscrew.friction_coefficient, math.cos(ballscrew.thread_angle_rad)
    extension = preload_n * r * (2 * math.pi * r * mu + lead * cos_a) / (2 * math.pi * r * cos_a - mu * lead)
    retraction = preload_n * r * (2 * math.pi * r * mu - lead * cos_a) / (2 * math.pi * r * cos_a + mu * lead)
    return np.abs(extension), np.abs(retraction)


def coulomb_friction_nm(motor_velocity_rad_s: FloatArray, sense: npt.ArrayLike, extension_nm: npt.ArrayLike,
                        retraction_nm: npt.ArrayLike) -> FloatArray:
    """Φ_fric(θ̇_m) = |τ_fric|·sign(θ̇_m), (W7); extension (ḃ = σ·l·θ̇_m > 0) takes (W8)'s upper signs."""
    extending = np.asarray(sense) * motor_velocity_rad_s > 0.0
    return np.where(extending, extension_nm, retraction_nm) * np.sign(motor_velocity_rad_s)


def screw_efficiency(load_power_w: FloatArray, force_driven_efficiency: float) -> FloatArray:
    """η of (W11): η_F where the force drives the screw (τ_load·θ̇_m > 0), η_τ = 1/η_F where the torque does (W10)."""
    return np.where(load_power_w > 0.0, force_driven_efficiency, 1.0 / force_driven_efficiency)


def load_torque_nm(lead: npt.ArrayLike, ratio: FloatArray, moment_nm: npt.ArrayLike, spring_nm_rad: npt.ArrayLike,
                   knee_angle_rad: FloatArray, nut_mass_kg: float, motor_accel_rad_s2: FloatArray) -> FloatArray:
    """τ_load = l·G·(M_k − K·ϕ_k) − m·l²·θ̈_m, the force side's torque on the screw in (W5), (W9), (W12) [N·m]."""
    lead = np.asarray(lead)
    return lead * ratio * (moment_nm - np.asarray(spring_nm_rad) * knee_angle_rad) - nut_mass_kg * lead**2 * motor_accel_rad_s2


def motor_accel_rad_s2(model: ActuatorModel, lead: FloatArray, motor_velocity_rad_s: FloatArray,
                       drive_torque_nm: FloatArray, electrical_torque_nm: FloatArray,
                       friction_nm: FloatArray) -> tuple[FloatArray, FloatArray]:
    """θ̈_m of (W5) / (W9) / (W12) and the η it used, given l·G·(M_k − Kϕ_k), the motor's
    −(α²/R)θ̇_m + (αu/(RC))q_C and Φ_fric.  For (W12) η is chosen so that the sign of τ_load·θ̇_m
    that selects it (W11) is the one the resulting θ̈_m gives (η = 1 on the boundary between)."""
    jm, m = model.fixed.motor_inertia_kg_m2, model.fixed.nut_mass_kg
    if model.name != "efficiency":
        return (drive_torque_nm + electrical_torque_nm - friction_nm) / (jm + m * lead**2), np.ones_like(drive_torque_nm)
    eta_f = model.ballscrew.force_driven_efficiency
    result = np.zeros(np.broadcast(drive_torque_nm, electrical_torque_nm).shape)
    eta_used = np.ones_like(result)
    unresolved = np.ones(result.shape, dtype=bool)
    for eta in (eta_f, 1.0 / eta_f, 1.0):
        accel = (eta * drive_torque_nm + electrical_torque_nm) / (jm + m * lead**2 * eta)
        load = drive_torque_nm - m * lead**2 * accel
        chosen = screw_efficiency(load * motor_velocity_rad_s, eta_f)
        consistent = unresolved if eta == 1.0 else unresolved & (chosen == eta)
        result = np.where(consistent, accel, result)
        eta_used = np.where(consistent, eta, eta_used)
        unresolved &= ~consistent
    return result, eta_used
