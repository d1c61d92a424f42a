"""One actuator design evaluated on a gait: u-inversion, online simulation, energies, (W19), (W20).

`evaluate_design` is what `regenlab actuator evaluate` prints.  The Coulomb model's preload F_P
defaults to 10 % of the basic model's peak axial force (W20) for the same design, as the paper
selects its ballscrew (section V-B).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import numpy.typing as npt

from regenlab_schema import BallscrewFriction, CrankSliderDesign, CrankSliderFixed

from ..errors import ParameterError
from .gait_input import KneeGait
from .inversion import Inversion, invert
from .models import ActuatorModel, DesignBatch
from .simulation import ENERGY_ELEMENTS, Simulation, simulate

FloatArray = npt.NDArray[np.float64]

#: the paper's preload: 10 % of the peak axial force (section V-B, after Slocum)
PRELOAD_FRACTION_OF_PEAK_FORCE = 0.1


def axial_force_n(model: ActuatorModel, designs: DesignBatch, inversion: Inversion) -> FloatArray:
    """F_axial = (1/l)·((m l² + J_m) θ̈_m + (α²/R) θ̇_m − (αu/(RC)) q_C), (W20), along the stride [N].

    On the inverted motion of the basic model it equals G·(M_k − Kϕ_k), the force the crank puts on the nut."""
    fixed, lead = model.fixed, designs.lead_m_per_rad
    alpha, res = fixed.motor_constant_nm_per_a, fixed.armature_resistance_ohm
    motion = inversion.motion
    return ((fixed.nut_mass_kg * lead**2 + fixed.motor_inertia_kg_m2) * motion.motor_accel_rad_s2
            + alpha**2 / res * motion.motor_velocity_rad_s
            - alpha * inversion.u_charge_c / (res * designs.capacitance_f)) / lead


def peak_axial_force_n(designs: DesignBatch, gait: KneeGait, fixed: CrankSliderFixed) -> FloatArray:
    """max |F_axial| of (W20) over the stride, on the basic model's inversion [N] (NaN where infeasible)."""
    basic = ActuatorModel("basic", fixed, BallscrewFriction())
    inversion = invert(basic, designs, gait)
    peak = np.max(np.abs(axial_force_n(basic, designs, inversion)), axis=-1)
    return np.where(inversion.motion.feasible, peak, np.nan)


@dataclass(frozen=True)
class DesignEvaluation:
    """What one design does on one stride.  Energies [J]: positive = taken up (human: put in)."""

    model: str
    feasible: bool
    reason: str
    delta_charge_c: float | None = None
    delta_energy_j: float | None = None
    human_energy_j: float | None = None
    rms_tracking_rad: float | None = None
    peak_axial_force_n: float | None = None
    u_max: float | None = None
    preload_n: float | None = None
    energy_j: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def actuator_model(name: str, design: CrankSliderDesign, gait: KneeGait, fixed: CrankSliderFixed | None = None,
                   ballscrew: BallscrewFriction | None = None) -> ActuatorModel:
    """The named model with its preload resolved: F_P given, or 10 % of the peak (W20) force (section V-B)."""
    fixed, ballscrew = fixed or CrankSliderFixed(), ballscrew or BallscrewFriction()
    preload = 0.0
    if name == "coulomb":
        preload = ballscrew.preload_n if ballscrew.preload_n is not None else float(
            PRELOAD_FRACTION_OF_PEAK_FORCE * peak_axial_force_n(DesignBatch.of([design]), gait, fixed)[0])
    return ActuatorModel(name, fixed, ballscrew, 0.0 if np.isnan(preload) else preload)


def evaluate_design(name: str, design: CrankSliderDesign, gait: KneeGait, fixed: CrankSliderFixed | None = None,
                    ballscrew: BallscrewFriction | None = None) -> DesignEvaluation:
    """u-inversion (W13)–(W17) of the model, then its simulation: Δq_C, Δ capacitor energy, human
    input, (W19) tracking, peak (W20) force, max |u| and every element's energy (Figs 5–6)."""
    return simulate_design(name, design, gait, fixed, ballscrew)[0]


def simulate_design(name: str, design: CrankSliderDesign, gait: KneeGait, fixed: CrankSliderFixed | None = None,
                    ballscrew: BallscrewFriction | None = None) -> tuple[DesignEvaluation, Simulation | None]:
    """`evaluate_design`'s evaluation ((W13)–(W17), simulation, (W19), (W20)) and the simulation it came from
    (None for an infeasible design)."""
    # overflow on the way to an infeasible design is expected: the feasibility checks judge the result
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        model = actuator_model(name, design, gait, fixed, ballscrew)
        batch = DesignBatch.of([design])
        inversion = invert(model, batch, gait)
    preload = model.preload_n if name == "coulomb" else None
    if not bool(inversion.feasible[0]):
        return DesignEvaluation(name, False, str(inversion.reason[0]), preload_n=preload,
                                u_max=_finite_or_none(inversion.u_max[0])), None
    _check_step_stable(model, design, gait, float(inversion.u_max[0]))
    simulation = simulate(model, batch, gait, inversion)
    energy = simulation.energy
    return DesignEvaluation(
        model=name,
        feasible=True,
        reason="",
        delta_charge_c=float(simulation.delta_charge_c[0]),
        delta_energy_j=float(energy.capacitor_j[0]),
        human_energy_j=float(energy.human_j[0]),
        rms_tracking_rad=float(simulation.rms_tracking_rad[0]),
        peak_axial_force_n=float(np.max(np.abs(axial_force_n(model, batch, inversion)))),
        u_max=float(inversion.u_max[0]),
        preload_n=preload,
        energy_j={element: float(getattr(energy, element)[0]) for element in ENERGY_ELEMENTS}
        | {"balance_residual_j": float(energy.balance_residual_j[0])},
    ), simulation


#: RK4 is stable on y' = −λy for λh up to 2.785 (the edge of its stability region on the real axis)
RK4_REAL_STABILITY_LIMIT = 2.785


def _check_step_stable(model: ActuatorModel, design: CrankSliderDesign, gait: KneeGait, u_max: float) -> None:
    """Refuse a design whose electrical damping is too fast for the simulation's RK4 step.

    Linearised, (W5)/(W9)/(W12) and (W6) couple θ̇_m and q_C through a matrix of determinant 0 and
    trace −λ, λ = (1/R)(α²/(J_m + η m l²) + u²/C): its fast mode decays at λ, which the step 2h must resolve."""
    fixed = model.fixed
    eta = model.ballscrew.force_driven_efficiency if model.name == "efficiency" else 1.0
    inertia = fixed.motor_inertia_kg_m2 + eta * fixed.nut_mass_kg * design.lead_m_per_rad**2
    rate = (fixed.motor_constant_nm_per_a**2 / inertia + u_max**2 / design.capacitance_f) / fixed.armature_resistance_ohm
    step = 2.0 * gait.step_s
    if rate * step > RK4_REAL_STABILITY_LIMIT:
        raise ParameterError("fixed.armature_resistance_ohm", (
            f"the electrical time constant 1/λ = {1.0 / rate:.3g} s (λ = (α²/(J_m + η m l²) + u²/C)/R) is too short for "
            f"the simulation's {step:g} s RK4 step (it needs at least {step / RK4_REAL_STABILITY_LIMIT:.3g} s): raise "
            "R, J_m or C, or lower α"))


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None

