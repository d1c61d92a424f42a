"""Request and response models of the crank-slider actuator routes (`/api/actuator/...`).

A design is evaluated on one stride of Winter's cadence average (`regenlab_core.crank_slider`):
the evaluation is the `regenlab actuator evaluate --json` contract plus every element's energy;
the explorer adds the stride's tracking series and the mechanism of Fig 2 at sampled knee angles.
An optimisation is an `actuator_optimize` job (`ActuatorOptimizeParams`), its record the job's result.
Every bound is the schema's, so that no request computes for long; numbers that come out
non-finite (a design that diverges) are null.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from regenlab_schema import BallscrewFriction, CrankSliderDesign, CrankSliderFixed
from regenlab_schema.crank_slider import ActuatorModelName
from regenlab_schema.jobs import ActuatorOptimizeParams
from regenlab_schema.metadata import labelled
from regenlab_schema.quantities import BodyMassKg

from .models import JobState
from .schemas import UtcDateTime


class ActuatorEvaluateIn(BaseModel):
    """One design of one model on one stride of Winter's cadence average."""

    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True,
                              json_schema_extra=labelled(body_mass_kg=("body mass", "m_B")))

    model: ActuatorModelName = Field("basic", description="basic (W4)-(W6), coulomb (W7)-(W9) or efficiency (W10)-(W12)")
    design: CrankSliderDesign = Field(default_factory=CrankSliderDesign, description="Table II's variables "
                                      "(default: Table IV)")
    cadence: Literal["slow", "natural", "fast"] = Field("fast", description="Winter (1983) cadence average")
    body_mass_kg: BodyMassKg = Field(75.0, description="Body mass scaling Winter's per-kg knee moment [kg] "
                                     "(75 kg reproduces Table IV)")
    fixed: CrankSliderFixed = Field(default_factory=CrankSliderFixed, description="Table III's fixed parameters")
    ballscrew: BallscrewFriction = Field(default_factory=BallscrewFriction,
                                         description="The ballscrew beyond its lead (W8), (W10)-(W12)")


class ActuatorViewerIn(ActuatorEvaluateIn):
    """A design to replay in 3D on the leg walking Winter's stride (see `ActuatorEvaluateIn`)."""

    model_config = ConfigDict(extra="forbid", json_schema_serialization_defaults_required=True,
                              json_schema_extra=labelled(body_mass_kg=("body mass", "m_B"),
                                                         hip_height_m=("hip height", "H_hip")))

    hip_height_m: float = Field(1.0, ge=0.6, le=1.3, description="Hip to floor, sizing the drawn thigh, shank and foot "
                                "in Winter's proportions [m]")


class DesignEvaluationOut(BaseModel):
    """`regenlab actuator evaluate --json`'s fields, the Coulomb preload and every element's energy."""

    model: ActuatorModelName
    feasible: bool
    reason: str = Field(description="Why the design is infeasible (empty when feasible)")
    delta_charge_c: float | None = Field(description="Capacitor charge gained over the stride, (W16) [C]")
    delta_energy_j: float | None = Field(description="Capacitor energy gained over the stride [J]")
    human_energy_j: float | None = Field(description="Energy the human puts in over the stride [J]")
    rms_tracking_rad: float | None = Field(description="(W19) tracking error of the simulated knee angle [rad]")
    peak_axial_force_n: float | None = Field(description="Peak |F_axial| of (W20) [N]")
    u_max: float | None = Field(description="Max |u| of the inverted control (W13)-(W17) [1]")
    preload_n: float | None = Field(description="Ballscrew preload of (W8) (Coulomb model) [N]")
    energy_j: dict[str, float | None] = Field(description="Energy per element over the stride [J], positive = taken "
                                              "up (human: put in): human_j, spring_j, inertia_j, resistance_j, "
                                              "friction_j, capacitor_j and balance_residual_j")


class TrackingSeriesOut(BaseModel):
    """The stride under the inverted u, thinned for plotting."""

    t_s: list[float | None]
    reference_knee_angle_rad: list[float | None] = Field(description="Winter's knee angle, the target of (W19) [rad]")
    simulated_knee_angle_rad: list[float | None] = Field(description="The simulated knee angle [rad]")
    u: list[float | None] = Field(description="Converter modulation u of (W13)-(W17) [1]")
    charge_c: list[float | None] = Field(description="Capacitor charge q_C of (W6) [C]")
    knee_moment_nm: list[float | None] = Field(description="Knee moment M_k, the human input [N·m]")


class MechanismGeometryOut(BaseModel):
    """Fig 2 at each sampled knee angle: points [m], x forward, y up, knee at the origin; d along the
    thigh, a turned from d by θ_2 of (W2); the screw from d's end along c, then b, to a's end."""

    knee_angle_rad: list[float]
    crank_angle_rad: list[float] = Field(description="θ_2 of (W2) [rad]")
    screw_length_m: list[float | None] = Field(description="b of (W1), null where not real [m]")
    feasible: list[bool] = Field(description="b real and positive at this knee angle (W1)")
    thigh_mount_m: list[tuple[float, float]] = Field(description="End of link d on the thigh [m]")
    offset_end_m: list[tuple[float, float] | None] = Field(description="End of link c, where the screw starts [m]")
    crank_end_m: list[tuple[float, float]] = Field(description="End of link a on the shank, the nut's pivot [m]")


class ActuatorEvaluateOut(BaseModel):
    evaluation: DesignEvaluationOut
    series: TrackingSeriesOut | None = Field(description="The simulated stride; null for an infeasible design")
    geometry: MechanismGeometryOut


class TopDesignOut(BaseModel):
    design: CrankSliderDesign
    cost_c: float | None = Field(description="Cost (W18) with the penalties [C]")


class ActuatorOptimizationRecord(BaseModel):
    """A finished BBO run: the best design, its re-evaluation and the convergence history."""

    model: ActuatorModelName
    cadence: str
    body_mass_kg: float
    settings: dict[str, Any] = Field(description="Table I's settings the run used")
    best_design: CrankSliderDesign
    best_cost_c: float | None = Field(description="Cost (W18) of the best design, −Δq_C [C]")
    cost_history_c: list[float | None] = Field(description="Best cost at the start and after each generation [C]")
    evaluations: int
    evaluation: DesignEvaluationOut = Field(description="The best design on the evaluation grid")
    top_designs: list[TopDesignOut] = Field(description="The final population's best distinct designs")


class ActuatorOptimizationOut(BaseModel):
    """A BBO run: its job's state and, once it succeeded, its record.  Its id is its job's
    (`GET /api/jobs/{id}/events` follows its progress)."""

    id: str
    state: JobState
    progress: float = Field(description="0-100 [%]")
    message: str = Field(description="What it is doing: the generation and its best cost while it runs")
    error: dict[str, Any] | None
    created_at: UtcDateTime
    finished_at: UtcDateTime | None
    params: ActuatorOptimizeParams
    best_cost_c: float | None = Field(description="The best cost once it succeeded [C]")
    result: ActuatorOptimizationRecord | None = Field(description="null until it succeeded, and in lists")
