"""The servo problem of the dissertation's Appendix I: the exact two-point solution against the
closed forms (5.12), (5.13), (5.19), (5.20), against numerical shooting, and against every
constant behaviour it must beat."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import trapezoid

from regenlab_core.errors import ParameterError
from regenlab_core.optimal.servo import (
    ShootingError,
    behaviours,
    constant_damping,
    eigenvalues,
    homogeneous_damping,
    shoot_servo,
    solve_servo,
)
from regenlab_schema.optimal import ServoProblem

# A geared motor like the ECT's (k = 0.0105 N·m/A, R = 0.61 Ω) seen at a shaft with some inertia.
MOTOR = dict(inertia_kg_m2=2e-4, friction_nms_rad=1e-4, torque_constant_nm_per_a=0.0105, resistance_ohm=0.61)


def _problem(**changes: float) -> ServoProblem:
    return ServoProblem(**{**MOTOR, "horizon_s": 0.5, "velocity0_rad_s": 300.0, **changes})


def _random_problems(count: int, seed: int) -> list[ServoProblem]:
    rng = np.random.default_rng(seed)
    problems = []
    for _ in range(count):
        inertia, b = 10 ** rng.uniform(-4, -1), 10 ** rng.uniform(-4, -1)
        k, r = 10 ** rng.uniform(-2, 0), 10 ** rng.uniform(-1, 1)
        lam = np.sqrt(b * (k * k / r + b)) / inertia
        problems.append(ServoProblem(inertia_kg_m2=inertia, friction_nms_rad=b, torque_constant_nm_per_a=k,
                                     resistance_ohm=r, horizon_s=float(rng.uniform(0.5, 10.0) / lam),
                                     velocity0_rad_s=float(rng.uniform(-50, 50)), points=51))
    return problems


def _damping(solution: dict) -> np.ndarray:
    return np.array(solution["damping_nms_rad"], dtype=float)


def test_the_constant_behaviours_are_those_of_5_12_and_5_13() -> None:
    problem = _problem()
    k, r, b = MOTOR["torque_constant_nm_per_a"], MOTOR["resistance_ohm"], MOTOR["friction_nms_rad"]
    shown = behaviours(problem)
    assert shown.b_e == pytest.approx(k * k / r, rel=1e-15)
    assert shown.b_mpt == pytest.approx(k * k / (2 * r), rel=1e-15)
    assert shown.b_eff == pytest.approx(np.sqrt(b * b + k * k * b / r) - b, rel=1e-15)
    # (5.13) maximises P_E/P_M at steady state: its efficiency beats every other constant damping's
    dampings = np.linspace(shown.b_e / 400, shown.b_e * 0.99, 400)
    efficiency = (dampings * (1 - dampings / shown.b_e)) / (dampings + b)  # |P_E| / P_τ at steady q̇
    assert efficiency.max() <= (shown.b_eff * (1 - shown.b_eff / shown.b_e)) / (shown.b_eff + b) + 1e-15


@pytest.mark.parametrize("problem", _random_problems(6, seed=3), ids=lambda p: f"T={p.horizon_s:.3g}")
def test_the_eigenvalues_of_5_20_are_the_optimal_systems(problem: ServoProblem) -> None:
    shown = behaviours(problem)
    a = (shown.b_mpt + problem.friction_nms_rad) / problem.inertia_kg_m2
    block = np.array([[-a, -shown.b_mpt / problem.inertia_kg_m2**2], [shown.b_mpt, a]])  # (q̇, p2)
    assert np.sort(np.linalg.eigvals(block).real) == pytest.approx(np.array(eigenvalues(problem)), rel=1e-9)


@pytest.mark.parametrize("problem", _random_problems(6, seed=4), ids=lambda p: f"T={p.horizon_s:.3g}")
def test_the_exact_solution_is_the_closed_form_countdown(problem: ServoProblem) -> None:
    solution = solve_servo(problem)
    countdown = problem.horizon_s - np.array(solution["t_s"])
    assert _damping(solution) == pytest.approx(homogeneous_damping(problem, countdown), rel=1e-9)
    assert _damping(solution)[-1] == pytest.approx(behaviours(problem).b_mpt, rel=1e-9)  # B*(T) = B_MPT


def test_b_star_at_the_start_tends_to_b_eff_as_the_horizon_grows() -> None:
    lam = eigenvalues(_problem())[1]
    gaps = [abs(_damping(solve_servo(_problem(horizon_s=x / lam)))[0] - behaviours(_problem()).b_eff)
            for x in (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 20.0)]
    assert all(later < earlier for earlier, later in zip(gaps, gaps[1:]))
    assert gaps[-1] <= 1e-9 * behaviours(_problem()).b_eff


@pytest.mark.parametrize("changes", [
    {}, {"torque_nm": 0.02}, {"torque_nm": -0.01},
    {"position_weight_j_per_rad2": 5e-2, "position_goal_rad": 40.0}, {"velocity_weight_j_s2_per_rad2": 1e-5, "velocity_goal_rad_s": 50.0},
    {"torque_nm": 0.01, "position_weight_j_per_rad2": 1e-2, "position_goal_rad": 80.0, "velocity_weight_j_s2_per_rad2": 2e-5},
], ids=["homogeneous", "assisting", "resisting", "position-goal", "velocity-goal", "all"])
def test_shooting_finds_the_exact_optimum(changes: dict[str, float]) -> None:
    problem = _problem(**changes)
    exact, shot = solve_servo(problem), shoot_servo(problem)
    assert shot["energy_j"] == pytest.approx(exact["energy_j"], rel=1e-6)
    assert shot["cost_j"] == pytest.approx(exact["cost_j"], rel=1e-6)
    assert _damping(shot) == pytest.approx(_damping(exact), rel=1e-6)
    assert np.array(shot["velocity_rad_s"]) == pytest.approx(np.array(exact["velocity_rad_s"]), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("changes", [
    {}, {"torque_nm": 0.02}, {"position_weight_j_per_rad2": 5e-2, "position_goal_rad": 40.0},
    {"velocity_weight_j_s2_per_rad2": 1e-5, "velocity_goal_rad_s": 50.0}, {"horizon_s": 0.05},
], ids=["homogeneous", "assisting", "position-goal", "velocity-goal", "short"])
def test_the_optimum_beats_every_constant_damping(changes: dict[str, float]) -> None:
    problem = _problem(**changes)
    optimum = solve_servo(problem)
    shown = behaviours(problem)
    for damping in [shown.b_mpt, shown.b_eff, *np.linspace(0.0, 1.2 * shown.b_e, 121)]:
        constant = constant_damping(problem, float(damping))
        assert optimum["cost_j"] <= constant["cost_j"] + 1e-12 * abs(constant["cost_j"])
        if not changes or "torque_nm" in changes or "horizon_s" in changes:  # no goals: J = E
            assert optimum["energy_j"] <= constant["energy_j"] + 1e-12 * abs(constant["energy_j"])


def test_a_constant_damping_regenerates_only_below_the_short_circuit_damping() -> None:
    problem = _problem()
    b_e = behaviours(problem).b_e
    assert all(constant_damping(problem, d)["energy_j"] < 0 for d in np.linspace(0.01, 0.99, 30) * b_e)
    assert all(constant_damping(problem, d)["energy_j"] > 0 for d in np.linspace(1.01, 3.0, 30) * b_e)


def test_the_energy_is_the_integral_of_the_electrical_power_and_balances_the_mechanical() -> None:
    problem = _problem(torque_nm=0.01, points=10_001)
    solution = solve_servo(problem)
    t, i, v = (np.array(solution[name]) for name in ("t_s", "current_a", "velocity_rad_s"))
    k, r, b, inertia = (MOTOR[name] for name in ("torque_constant_nm_per_a", "resistance_ohm", "friction_nms_rad",
                                                  "inertia_kg_m2"))
    assert trapezoid(r * i**2 + k * v * i, t) == pytest.approx(solution["energy_j"], rel=1e-6)
    # (5.11): what τ and the kinetic energy give is spent in friction or taken by the motor
    given = 0.5 * inertia * (v[0] ** 2 - v[-1] ** 2) + trapezoid(0.01 * v, t)
    assert given == pytest.approx(trapezoid(b * v**2, t) - trapezoid(k * i * v, t), rel=1e-6)


def test_the_goals_move_b_star_where_fig_5_16_shows() -> None:
    base = solve_servo(_problem())
    further = solve_servo(_problem(position_weight_j_per_rad2=5e-2, position_goal_rad=200.0))
    faster = solve_servo(_problem(velocity_weight_j_s2_per_rad2=1e-5, velocity_goal_rad_s=250.0))
    b_mpt = behaviours(_problem()).b_mpt
    # a position goal beyond where the homogeneous optimum stops: start below it, still end at B_MPT
    assert further["position_rad"][-1] > base["position_rad"][-1]
    assert _damping(further)[0] < _damping(base)[0]
    assert _damping(further)[-1] == pytest.approx(b_mpt, rel=1e-9)
    # a terminal velocity goal: stay below B_MPT at the end; the start hardly moves
    assert faster["velocity_rad_s"][-1] > base["velocity_rad_s"][-1]
    assert _damping(faster)[-1] < b_mpt
    assert abs(_damping(faster)[0] - _damping(base)[0]) < abs(_damping(faster)[-1] - b_mpt)


def test_an_assisting_torque_starts_lower_and_still_ends_at_b_mpt() -> None:
    base = _damping(solve_servo(_problem()))
    starts = [_damping(solve_servo(_problem(torque_nm=torque)))[0] for torque in (0.005, 0.01, 0.02)]
    assert base[0] > starts[0] > starts[1] > starts[2]  # Fig 5.15: more help, lower start
    assert _damping(solve_servo(_problem(torque_nm=0.02)))[-1] == pytest.approx(behaviours(_problem()).b_mpt, rel=1e-9)


def test_too_long_a_horizon_and_a_failed_shooting_say_so() -> None:
    lam = eigenvalues(_problem())[1]
    long = _problem(horizon_s=40.0 / lam)
    assert _damping(solve_servo(long))[0] == pytest.approx(behaviours(long).b_eff, rel=1e-12)  # still solved
    with pytest.raises(ParameterError) as error:
        shoot_servo(long)
    assert error.value.parameter == "horizon_s" and "|λ|·T" in error.value.message
    with pytest.raises(ShootingError) as failed:
        shoot_servo(_problem(torque_nm=0.01), tolerance=0.0)
    assert failed.value.residual >= 0.0 and "sum of squared errors" in str(failed.value)


def test_the_stiffest_problem_the_schema_admits_is_refused_by_name_not_by_memory() -> None:
    stiffest = ServoProblem(inertia_kg_m2=1e-4, friction_nms_rad=10.0, torque_constant_nm_per_a=10.0,
                            resistance_ohm=1e-3, horizon_s=60.0, velocity0_rad_s=1.0)
    with pytest.raises(ParameterError) as error:
        solve_servo(stiffest)
    assert error.value.parameter == "horizon_s" and "more than the 2000" in error.value.message


def test_a_frictionless_low_inertia_problem_is_refused_by_name_not_by_overflow() -> None:
    """b = 0 makes the saddle (5.20) vanish, λ = 0, yet a = B_MPT/I = 3·10^7 /s: the exponential
    of the whole horizon at once overflowed (the fuzz test found it)."""
    frictionless = ServoProblem(inertia_kg_m2=1e-4, friction_nms_rad=0.0, torque_constant_nm_per_a=2.5,
                                resistance_ohm=1e-3, horizon_s=30.0, velocity0_rad_s=1.0, torque_nm=-700.0,
                                position_goal_rad=8000.0, position_weight_j_per_rad2=5e5)
    assert eigenvalues(frictionless) == (0.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError) as error:
            solve_servo(frictionless)
    assert error.value.parameter == "horizon_s" and "T ≤ 6.4e-05 s" in error.value.message
    short = frictionless.model_copy(update={"horizon_s": 6e-5})
    solution = solve_servo(short)
    assert all(math.isfinite(value) for value in solution["velocity_rad_s"] + solution["current_a"])
    assert solution["damping_nms_rad"][-1] == pytest.approx(behaviours(short).b_mpt, rel=1e-6)  # B*(T) = B_MPT (5.22)
    longest = _problem(horizon_s=59.0)  # |λ|·T ≈ 49: solved, at the end of the admitted range
    assert _damping(solve_servo(longest))[0] == pytest.approx(behaviours(longest).b_eff, rel=1e-9)
