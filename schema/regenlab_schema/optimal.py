"""The servo problem of the dissertation's Appendix I: a first-order mass-damper driven by a DC
motor under a constant backdriving torque, (5.10)–(5.11), whose regeneration over a fixed
horizon T is optimised (5.15), optionally against terminal kinematic goals (5.21).

What `regenlab optimal servo --json` and `GET /api/optimal/servo` take; the answer's fields
are those of `ServoSolution`.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from .metadata import labelled
from .quantities import (
    ExternalTorqueNm,
    HorizonS,
    InertiaKgM2,
    PositionGoalWeight,
    ShaftAngleRad,
    ShaftVelocityRadS,
    TorqueConstantNmPerA,
    VelocityGoalWeight,
    ViscousFrictionNmsRad,
    WindingResistanceOhm,
)

MIN_POINTS = 2
MAX_POINTS = 10_001


class ServoProblem(BaseModel):
    """I, b, k, R of Fig 5.14, the horizon, the initial state, τ and the goals of (5.21)."""

    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_extra=labelled(
        inertia_kg_m2=("inertia", "I"), friction_nms_rad=("viscous friction", "b"),
        torque_constant_nm_per_a=("torque constant", "k"), resistance_ohm=("winding resistance", "R"),
        horizon_s=("horizon", "T"), velocity0_rad_s=("initial velocity", "q̇0"),
        position0_rad=("initial position", "q0"), torque_nm=("backdriving torque", "τ"),
        position_goal_rad=("position goal", "q_DES"), position_weight_j_per_rad2=("position goal weight", "σ1"),
        velocity_goal_rad_s=("velocity goal", "q̇_DES"), velocity_weight_j_s2_per_rad2=("velocity goal weight", "σ2"),
        points=("points", "N")))

    inertia_kg_m2: InertiaKgM2 = Field(..., description="I: inertia reflected to the motor shaft, (5.11) [kg·m²]")
    friction_nms_rad: ViscousFrictionNmsRad = Field(..., description="b: viscous friction, (5.11) [N·m·s/rad]")
    torque_constant_nm_per_a: TorqueConstantNmPerA = Field(..., description="k: motor torque constant [N·m/A]")
    resistance_ohm: WindingResistanceOhm = Field(..., description="R: winding resistance, (5.10) [Ω]")
    horizon_s: HorizonS = Field(..., description="T: the fixed optimisation horizon of (5.15) [s]")
    velocity0_rad_s: ShaftVelocityRadS = Field(..., description="q̇(0): initial velocity [rad/s]")
    position0_rad: ShaftAngleRad = Field(0.0, description="q(0): initial position [rad]")
    torque_nm: ExternalTorqueNm = Field(0.0, description="τ: constant backdriving torque, (5.11) [N·m]")
    position_goal_rad: ShaftAngleRad = Field(0.0, description="q_DES: terminal position goal, (5.21) [rad]")
    position_weight_j_per_rad2: PositionGoalWeight = Field(0.0, description="σ1: weight of the position goal, (5.21) [J/rad²]")
    velocity_goal_rad_s: ShaftVelocityRadS = Field(0.0, description="q̇_DES: terminal velocity goal, (5.21) [rad/s]")
    velocity_weight_j_s2_per_rad2: VelocityGoalWeight = Field(0.0, description="σ2: weight of the velocity goal, (5.21) [J·s²/rad²]")
    points: int = Field(201, ge=MIN_POINTS, le=MAX_POINTS, description="samples of the trajectory, t = 0 … T")


class ServoSolution(BaseModel):
    """The optimal trajectory of a `ServoProblem` and the constant behaviours it is set against."""

    model_config = ConfigDict(frozen=True)

    t_s: list[float] = Field(..., description="time from the start of the horizon [s]")
    damping_nms_rad: list[float | None] = Field(
        ..., description="B*(t) of (5.19), the optimal emulated damping; null where q̇ = 0 [N·m·s/rad]")
    current_a: list[float] = Field(..., description="i*(t) of (5.18) [A]")
    velocity_rad_s: list[float] = Field(..., description="q̇(t) under i* [rad/s]")
    position_rad: list[float] = Field(..., description="q(t) under i* [rad]")
    b_mpt: float = Field(..., description="B_MPT = k²/(2R), maximum power transfer, (5.12) [N·m·s/rad]")
    b_eff: float = Field(..., description="B_EFF = √(b² + B_E·b) − b, peak efficiency, (5.13) [N·m·s/rad]")
    b_e: float = Field(..., description="B_E = k²/R, the short-circuit damping; regeneration for 0 < B < B_E [N·m·s/rad]")
    energy_j: float = Field(..., description="E of (5.15): electrical energy, negative = regenerated [J]")
    cost_j: float = Field(..., description="J of (5.21): E plus the kinematic-goal terms [J]")
    eigenvalues: list[float] = Field(..., description="λ = ±(√b/I)·√(k_M² + b) of (5.20) [1/s]")
