"""Parameters of the crank-slider ballscrew knee actuator (the crank-slider paper).

`CrankSliderFixed` is Table III (motor, nut mass, offset c) with the paper's values as
defaults.  `CrankSliderDesign` holds the eight variables the paper optimises (Table II):
C, K, a, d, γ, ϕ_l, the lead l and q_C0; `TABLE_IV_DESIGN` and `TABLE_V_DESIGN` are the
paper's example optima of the basic and the efficiency-friction model.  `BallscrewFriction`
is what (W7)–(W8) and (W10)–(W12) need beyond the lead.  `DESIGN_SEARCH_SPACE` and
`LEAD_SET_MM_PER_REV` are Table II's search space and discrete lead set; `BboSettings` is
Table I.  All quantities are SI except the lead, in mm/rev as the paper gives it.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .metadata import labelled
from .quantities import (
    AxialForceN,
    CapacitanceF,
    CapacitorChargeC,
    CrankLinkLengthM,
    CrankOffsetM,
    FrictionCoefficient,
    InertiaKgM2,
    MountAngleRad,
    NutMassKg,
    PitchRadiusM,
    ScrewEfficiency,
    ScrewLeadMmPerRev,
    ThreadAngleRad,
    TorqueConstantNmPerA,
    TorsionSpringNmRad,
    WindingResistanceOhm,
)

#: the three actuator models of the crank-slider paper: (W4)–(W6), (W7)–(W9), (W10)–(W12)
ActuatorModelName = Literal["basic", "coulomb", "efficiency"]
ACTUATOR_MODELS: tuple[str, ...] = ("basic", "coulomb", "efficiency")
#: BBO survivor selection: "generational" (Table I's reading of Simon 2008: the offspring replace the
#: population, the old elites replace the worst offspring) or "greedy" (each habitat keeps the better of
#: itself and its offspring, then the old elites are merged in and the worst trimmed: the variant of
#: Simon 2008 that mealpy's OriginalBBO implements)
BboSelection = Literal["generational", "greedy"]
BBO_SELECTIONS: tuple[str, ...] = ("generational", "greedy")
#: BBO mutation: "per_habitat" (Table I: with p_m per habitat, one of its variables redrawn) or
#: "per_variable" (with p_m per variable, each redrawn: mealpy's OriginalBBO)
BboMutation = Literal["per_habitat", "per_variable"]
BBO_MUTATIONS: tuple[str, ...] = ("per_habitat", "per_variable")
#: Table II: the discrete ballscrew lead set [mm/rev]
LEAD_SET_MM_PER_REV: tuple[float, ...] = (1.0, 1.25, 2.0, 2.5, 3.0, 4.0, 5.0, 5.08, 6.0, 6.35)
#: Table II: (minimum, maximum) of each continuous design variable, by `CrankSliderDesign` field
DESIGN_SEARCH_SPACE: dict[str, tuple[float, float]] = {
    "capacitance_f": (0.0, 500.0),
    "spring_nm_rad": (0.0, 100.0),
    "a_m": (0.0, 0.15),
    "d_m": (0.0, 0.3),
    "gamma_rad": (0.0, math.pi),
    "phi_l_rad": (0.0, math.pi),
    "lead_mm_per_rev": (1.0, 6.35),
    "charge0_c": (0.0, 8000.0),
}


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", json_schema_serialization_defaults_required=True)


class CrankSliderFixed(_Frozen):
    """Table III: the parameters fixed for all actuator models."""

    model_config = ConfigDict(json_schema_extra=labelled(
        motor_constant_nm_per_a=("motor constant", "α"), armature_resistance_ohm=("armature resistance", "R"),
        motor_inertia_kg_m2=("motor inertia", "J_m"), nut_mass_kg=("estimated nut mass", "m"),
        offset_c_m=("link length", "c")))

    motor_constant_nm_per_a: TorqueConstantNmPerA = Field(0.054, description="Motor constant α [N·m/A] (Table III)")
    armature_resistance_ohm: WindingResistanceOhm = Field(0.0821, description="Armature resistance R [Ω] (Table III)")
    motor_inertia_kg_m2: InertiaKgM2 = Field(1.29e-4, description="Motor inertia J_m [kg·m²] (Table III)")
    nut_mass_kg: NutMassKg = Field(2.1, description="Estimated ballnut mass m [kg] (Table III)")
    offset_c_m: CrankOffsetM = Field(0.0, description="Link length c of Fig 2 [m] (Table III: 0)")


class CrankSliderDesign(_Frozen):
    """The optimised variables of Table II (defaults: Table IV, the basic model's example optimum)."""

    model_config = ConfigDict(json_schema_extra=labelled(
        capacitance_f=("capacitance", "C"), spring_nm_rad=("spring constant", "K"), a_m=("link length", "a"),
        d_m=("link length", "d"), gamma_rad=("angle", "γ"), phi_l_rad=("angle", "ϕ_l"),
        lead_mm_per_rev=("screw lead", "l"), charge0_c=("initial capacitor charge", "q_C0")))

    capacitance_f: CapacitanceF = Field(221.54, description="Supercapacitor capacitance C [F]")
    spring_nm_rad: TorsionSpringNmRad = Field(47.64, description="Knee torsion spring constant K [N·m/rad]")
    a_m: CrankLinkLengthM = Field(0.055, description="Link length a of Fig 2 [m]")
    d_m: CrankLinkLengthM = Field(0.25, description="Link length d of Fig 2 [m]")
    gamma_rad: MountAngleRad = Field(1.32, description="Angle γ of Fig 2 [rad]")
    phi_l_rad: MountAngleRad = Field(1.17, description="Angle ϕ_l of (W2) [rad]")
    lead_mm_per_rev: ScrewLeadMmPerRev = Field(5.08, description="Ballscrew lead l [mm/rev]")
    charge0_c: CapacitorChargeC = Field(6726.0, description="Initial capacitor charge q_C0 [C]")

    @property
    def lead_m_per_rad(self) -> float:
        """l in the equations' unit: metres of nut travel per radian of screw."""
        return self.lead_mm_per_rev * 1e-3 / (2.0 * math.pi)


class BallscrewFriction(_Frozen):
    """The ballscrew beyond its lead: (W8)'s μ, α, R_pitch and preload F_P, and (W10)–(W12)'s η_F.

    The pitch radius default is half the 0.631 in nominal diameter of the PowerTrac 0631-0200
    screw the paper selects (its ball circle radius is not given in the paper).  A preload of
    None is 10 % of the basic model's peak axial force (W20), as the paper chooses it."""

    model_config = ConfigDict(json_schema_extra=labelled(
        friction_coefficient=("friction coefficient", "μ"), thread_angle_rad=("thread angle", "α"),
        pitch_radius_m=("pitch radius", "R_pitch"), preload_n=("preload", "F_P"),
        force_driven_efficiency=("efficiency, force driving the screw", "η_F")))

    friction_coefficient: FrictionCoefficient = Field(0.005, description="μ of (W8), high-precision lightly preloaded")
    thread_angle_rad: ThreadAngleRad = Field(math.pi / 4, description="Thread angle α of (W8) [rad] (45° for a ballscrew)")
    pitch_radius_m: PitchRadiusM = Field(0.631 * 0.0254 / 2, description="R_pitch of (W8), the ball circle radius [m]")
    preload_n: AxialForceN | None = Field(None, description="Preload F_P of (W8) [N]; None: 10 % of the peak axial force")
    force_driven_efficiency: ScrewEfficiency = Field(
        0.9, description="η_F of (W11) when the force drives the screw; 1/η_F when the torque does")


class BboSettings(_Frozen):
    """Table I: biogeography-based optimisation (Simon 2008) as the paper tuned it.

    The defaults are Table I's reading (generational replacement, mutation per habitat); `selection`
    "greedy" with `mutation` "per_variable" is the variant mealpy's OriginalBBO implements."""

    population: int = Field(200, ge=4, le=100_000, description="Population size")
    generations: int = Field(100, ge=1, le=100_000, description="Number of generations")
    elites: int = Field(2, ge=0, le=1000, description="Elite individuals kept across generations")
    mutation_probability: float = Field(0.02, ge=0.0, le=1.0, description="Mutation probability per generation, per "
                                        "habitat or per variable as `mutation` says")
    selection: BboSelection = Field("generational", description="Survivor selection: generational (Table I's reading, "
                                    "elites replace the worst offspring) or greedy (each habitat keeps the better of "
                                    "itself and its offspring, elites merged then trimmed: mealpy's OriginalBBO)")
    mutation: BboMutation = Field("per_habitat", description="Mutation: per_habitat (Table I: one variable of a habitat "
                                  "redrawn with p_m) or per_variable (each variable redrawn with p_m: mealpy's OriginalBBO)")
    seed: int = Field(0, ge=0, description="Seed of the random generator")


TABLE_IV_DESIGN = CrankSliderDesign()
TABLE_V_DESIGN = CrankSliderDesign(
    capacitance_f=122.89, spring_nm_rad=32.32, a_m=0.061, d_m=0.30, gamma_rad=0.49, phi_l_rad=1.32,
    lead_mm_per_rev=5.0, charge0_c=4078.0)
