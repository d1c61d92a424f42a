"""Fidelity figures of the optimal-regeneration appendices and of the crank-slider paper.

Appendix I (section 5.7) states its results in words about Figs 5.15–5.16: B*(T) = B_MPT whatever
the horizon and the backdriving torque, B*(0) → B_EFF as T grows, an assisting torque starts lower,
a position goal moves B*(0) but not B*(T), a velocity goal B*(T) but not B*(0).  They are checked
on a geared motor like the ECT's (Table 5.2's k and R; the figures' own parameters are not given)
over a horizon of 20 time constants |λ|⁻¹ of (5.20).  Appendix II (section 5.8) solves each swing
phase by shooting "until the sum-squared error converges to zero, within a numerical tolerance of
10⁻⁴"; the optimum must also regenerate at least what the Table 5.3 laws do.  The crank-slider
paper's figures are its Table IV design under the basic and Coulomb models and its Table V design
under the efficiency model, on Winter's fast cadence at the default body mass.

`fidelity` builds its figure list from these at import, so the names it defines are imported here
inside the functions, once that module has them.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from regenlab_schema import TABLE_IV_DESIGN, TABLE_V_DESIGN, BallscrewFriction, DeviceProfile
from regenlab_schema.optimal import ServoProblem

if TYPE_CHECKING:
    from .fidelity import FigureDefinition

#: A geared motor like the ECT's on a shaft of modest inertia (the /optimal page's default).
SERVO_MOTOR = {"inertia_kg_m2": 2e-4, "friction_nms_rad": 1e-4, "torque_constant_nm_per_a": 0.0105,
               "resistance_ohm": 0.61, "velocity0_rad_s": 300.0}
SERVO_TIME_CONSTANTS = 20.0  #: |λ|·T of the Appendix I checks: B*(0) is B_EFF to ~e^{-40}
ASSISTING_TORQUE_NM = 0.01  #: τ of the same sign as q̇(0), Fig 5.15's assisting case
POSITION_GOAL = {"position_goal_rad": 50.0, "position_weight_j_per_rad2": 1e-3}
VELOCITY_GOAL = {"velocity_goal_rad_s": 100.0, "velocity_weight_j_s2_per_rad2": 1e-4}
SERVO_CASES: dict[str, dict[str, float]] = {"homogeneous": {}, "assisting": {"torque_nm": ASSISTING_TORQUE_NM},
                                            "position_goal": POSITION_GOAL, "velocity_goal": VELOCITY_GOAL}
SOLVER_DIGITS = 1e-6  #: the exact solution's agreement with a closed form, as the tests ask
#: the ballscrew the crank-slider paper selects for Table IV (section V-B): 5.08 mm/rev, preload 142.1 N
SELECTED_BALLSCREW = BallscrewFriction(preload_n=142.1)
CRANK_SLIDER_CADENCE = "fast"


def _servo_problem(**changes: float) -> ServoProblem:
    from .optimal.servo import eigenvalues

    rate = eigenvalues(ServoProblem(**SERVO_MOTOR, horizon_s=1.0))[1]
    return ServoProblem(**SERVO_MOTOR, horizon_s=SERVO_TIME_CONSTANTS / rate, **changes)


@lru_cache(maxsize=8)
def _servo_ends(case: str) -> tuple[float, float, float, float]:
    """B*(0), B*(T), B_EFF and B_MPT of one Appendix I case [N·m·s/rad]."""
    from .optimal.servo import behaviours, solve_servo

    problem = _servo_problem(**SERVO_CASES[case])
    damping = solve_servo(problem)["damping_nms_rad"]
    shown = behaviours(problem)
    return float(damping[0]), float(damping[-1]), shown.b_eff, shown.b_mpt


def _servo_inputs(case: str) -> dict[str, Any]:
    problem = _servo_problem(**SERVO_CASES[case])
    return {"source": "Appendix I servo problem (solve_servo)", "case": case,
            **problem.model_dump(exclude={"points"}), "time_constants": SERVO_TIME_CONSTANTS}


@lru_cache(maxsize=4)
def _swing_optima(profile_json: str) -> dict[tuple[float, str], tuple[float, float]]:
    """(boundary error, regenerated energy [J]) of each phase's optimum on the reference gait."""
    from .optimal.swing import PHASES, reference_phase, solve_swing_phase

    device = DeviceProfile.model_validate_json(profile_json)
    out = {}
    for speed in (0.8, 1.0, 1.2):
        for phase in PHASES:
            solution = solve_swing_phase(reference_phase(speed, phase), device)
            out[(speed, phase)] = (solution.boundary_error, -solution.energy_j)
    return out


@lru_cache(maxsize=4)
def _law_regeneration_j(profile_json: str, params_json: str, speed_m_s: float) -> float:
    """Swing regeneration of the Table 5.3 optimised-swing laws on the reference gait [J]."""
    from regenlab_schema import ControllerParams

    from .simulate import simulate_swing_reference

    result = simulate_swing_reference(speed_m_s, "optimized_swing", DeviceProfile.model_validate_json(profile_json),
                                      ControllerParams.model_validate_json(params_json))
    return -float(np.asarray(result.swing.electrical_j)[0])


def appendix_figures() -> list[FigureDefinition]:
    """The figures of Appendix I (Figs 5.15–5.16, (5.13), (5.19)) and Appendix II ((5.29), Table 5.4)."""
    from .fidelity import FigureDefinition, Target

    def ratio(case: str, pick: str) -> Any:
        def measure(_sources: Any) -> tuple[float, dict[str, Any]]:
            start, end, b_eff, b_mpt = _servo_ends(case)
            reference = {"start/eff": b_eff, "end/mpt": b_mpt,
                         "start/homogeneous": _servo_ends("homogeneous")[0]}[pick]
            return (start if pick.startswith("start") else end) / reference, _servo_inputs(case)
        return measure

    def boundary(speed: float, phase: str) -> Any:
        def measure(sources: Any) -> tuple[float, dict[str, Any]]:
            error, _energy = _swing_optima(sources.profile.model_dump_json())[(speed, phase)]
            return error, {"source": "Appendix II shooting (solve_swing_phase), reference gait", "speed_m_s": speed,
                           "phase": phase}
        return measure

    def over_laws(speed: float) -> Any:
        def measure(sources: Any) -> tuple[float, dict[str, Any]]:
            optima = _swing_optima(sources.profile.model_dump_json())
            optimal_j = optima[(speed, "swing_flexion")][1] + optima[(speed, "swing_extension")][1]
            laws_j = _law_regeneration_j(sources.profile.model_dump_json(), sources.params.model_dump_json(), speed)
            return optimal_j / laws_j, {"source": "Appendix II optimum and the swing model, reference gait",
                                        "speed_m_s": speed, "optimal_j": optimal_j, "optimized_swing_laws_j": laws_j}
        return measure

    digits = f"±{SOLVER_DIGITS:g}: the solver's digits against the closed form"
    fig_5_15, fig_5_16 = "section 5.7, Fig 5.15", "section 5.7, Fig 5.16"
    figures = [
        FigureDefinition("ch5.app1.end_damping.homogeneous", 5, fig_5_15,
                         "B*(T)/B_MPT of (5.19), homogeneous case (τ = 0), no goals", "1",
                         Target(value=1.0, tolerance=SOLVER_DIGITS),
                         f"'B* always converges to the MPT behavior at the end of the optimization window'; {digits}",
                         ratio("homogeneous", "end/mpt")),
        FigureDefinition("ch5.app1.end_damping.assisting", 5, fig_5_15,
                         f"B*(T)/B_MPT with a constant assisting torque τ = {ASSISTING_TORQUE_NM:g} N·m", "1",
                         Target(value=1.0, tolerance=SOLVER_DIGITS),
                         "'regardless of τ, it still holds that B*(T) = B_MPT' (p2(T) = 0); " + digits,
                         ratio("assisting", "end/mpt")),
        FigureDefinition("ch5.app1.start_damping.long_horizon", 5, fig_5_15,
                         f"B*(0)/B_EFF of (5.13), homogeneous case, horizon of {SERVO_TIME_CONSTANTS:g}/|λ| (5.20)",
                         "1", Target(value=1.0, tolerance=SOLVER_DIGITS),
                         "'In the homogeneous case, B*(0) converges to B_EFF as T grows'; " + digits,
                         ratio("homogeneous", "start/eff")),
        FigureDefinition("ch5.app1.start_damping.assisting", 5, fig_5_15,
                         "B*(0) with the assisting torque over B*(0) of the homogeneous case", "1",
                         Target(high=1.0 - SOLVER_DIGITS),
                         "'the optimal behavior B* with a constant τ that assists the motion starts with a lower "
                         "magnitude damping reference than in the homogeneous case'; only the direction is stated",
                         ratio("assisting", "start/homogeneous")),
        FigureDefinition("ch5.app1.end_damping.position_goal", 5, fig_5_16,
                         "B*(T)/B_MPT with a terminal position goal (5.21)", "1",
                         Target(value=1.0, tolerance=SOLVER_DIGITS),
                         "'Varying the terminal position goal ... affects the value of B*(0) but B*(T) remains at "
                         "B_MPT'; " + digits, ratio("position_goal", "end/mpt")),
        FigureDefinition("ch5.app1.start_damping.velocity_goal", 5, fig_5_16,
                         "B*(0) with a terminal velocity goal (5.21) over B*(0) without", "1",
                         Target(value=1.0, tolerance=SOLVER_DIGITS),
                         "'Varying the terminal velocity goal ... affects B*(T) but B*(0) remains unchanged' (on a "
                         "long horizon); " + digits, ratio("velocity_goal", "start/homogeneous")),
    ]
    for speed in (0.8, 1.0, 1.2):
        for phase in ("swing_flexion", "swing_extension"):
            figures.append(FigureDefinition(
                f"ch5.app2.boundary_error.{phase}@{speed:.1f}", 5, "section 5.8, (5.29)",
                f"Sum of squared boundary errors of (5.29) after shooting, {phase.replace('_', ' ')}, reference gait "
                f"at {speed:.1f} m/s, Table 5.4 weights", "1", Target(high=1e-4),
                "'The process repeats until the sum-squared error converges to zero, within a numerical tolerance "
                "of 10^-4'", boundary(speed, phase)))
        figures.append(FigureDefinition(
            f"ch5.app2.optimum_over_laws@{speed:.1f}", 5, "sections 5.3.3 and 5.8",
            f"Swing regeneration of the two phases' optima over that of the Table 5.3 optimised-swing laws, reference "
            f"gait at {speed:.1f} m/s", "1", Target(low=1.0),
            "the laws are fitted to the optima (section 5.3.3), so they can regenerate no more than the optima do",
            over_laws(speed)))
    return figures


@lru_cache(maxsize=4)
def _crank_slider(model: str) -> Any:
    from .crank_slider.design import evaluate_design
    from .crank_slider.gait_input import winter_knee_gait

    design = TABLE_V_DESIGN if model == "efficiency" else TABLE_IV_DESIGN
    ballscrew = SELECTED_BALLSCREW if model == "coulomb" else None
    return evaluate_design(model, design, winter_knee_gait(CRANK_SLIDER_CADENCE), ballscrew=ballscrew)


def crank_slider_figures() -> list[FigureDefinition]:
    """The crank-slider paper's Table IV (basic model), section V-B (Coulomb) and Table V (efficiency)."""
    from .crank_slider.gait_input import DEFAULT_BODY_MASS_KG
    from .fidelity import CRANK_SLIDER_PAPER, FigureDefinition, Target

    def evaluated(model: str, field_name: str) -> Any:
        def measure(_sources: Any) -> tuple[float, dict[str, Any]]:
            value = getattr(_crank_slider(model), field_name)
            return (float("nan") if value is None else float(value)), {
                "source": "crank-slider evaluate_design", "model": model,
                "design": "Table V" if model == "efficiency" else "Table IV", "cadence": CRANK_SLIDER_CADENCE,
                "body_mass_kg": DEFAULT_BODY_MASS_KG,
                **({"preload_n": SELECTED_BALLSCREW.preload_n} if model == "coulomb" else {})}
        return measure

    within = {5: "5 %: the paper states neither the body mass nor how it interpolated and differentiated Winter's "
                 "data (the README's sensitivity table shows what each moves)",
              15: "15 %: the friction models add what the paper leaves unstated (thread geometry beyond μ and the "
                  "45° angle, when η switches)"}
    rows = [
        ("table_iv.delta_charge", "Table IV", "basic", "delta_charge_c", "Charge gained per stride, basic model (W4)–(W6)",
         "C", 0.3932, 5),
        ("table_iv.delta_energy", "Table IV", "basic", "delta_energy_j",
         "Capacitor energy gained per stride, basic model", "J", 11.94, 5),
        ("coulomb.capacitor_energy", "section V-B", "coulomb", "delta_energy_j",
         "Capacitor energy per stride, Coulomb ballscrew (W7)–(W9), the selected 5.08 mm/rev screw", "J", 7.95, 15),
        ("coulomb.human_energy", "section V-B", "coulomb", "human_energy_j",
         "Energy from the human per stride, Coulomb ballscrew", "J", 26.58, 15),
        ("coulomb.peak_axial_force", "section V-B", "coulomb", "peak_axial_force_n",
         "Peak axial ballscrew force (W20), Coulomb ballscrew", "N", 1421.0, 15),
        ("table_v.capacitor_energy", "Table V", "efficiency", "delta_energy_j",
         "Capacitor energy per stride, efficiency model (W10)–(W12), Table V design", "J", 1.85, 15),
        ("table_v.rms_tracking", "Table V", "efficiency", "rms_tracking_rad",
         "RMS knee tracking error (W19) of the online simulation, Table V design", "rad", 0.0011, 15),
    ]
    return [FigureDefinition(f"crank_slider.{name}", None, reference, f"{description}, Winter fast cadence", unit,
                             Target(value=value, tolerance=value * percent / 100.0),
                             f"printed {value:g} {unit}; ±{within[percent]}", evaluated(model, field_name),
                             source=CRANK_SLIDER_PAPER)
            for name, reference, model, field_name, description, unit, value, percent in rows]
