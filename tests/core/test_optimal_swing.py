"""The prosthesis problem of the dissertation's Appendix II: shooting converges on the reference
gait for both phases of swing, the current is (5.30)'s minimiser of the Hamiltonian, and the
optimum beats every constant knee damping and the Table 5.3 laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core import knee_physics as kp
from regenlab_core.optimal.servo import ShootingError
from regenlab_core.optimal.swing import (
    OPTIMAL,
    PHASES,
    SHOOTING_TOLERANCE,
    TABLE_5_4_WEIGHTS,
    _constants,
    _run,
    constant_damping_phase,
    reference_phase,
    solve_swing_phase,
    transcribe_swing_phase,
)
from regenlab_core.simulate import simulate_swing_reference
from regenlab_schema import DeviceProfile

SPEEDS = (0.8, 1.0, 1.2)
DEVICE = DeviceProfile()


@pytest.fixture(scope="module")
def optima() -> dict:
    return {(speed, phase): solve_swing_phase(reference_phase(speed, phase), DEVICE)
            for speed in SPEEDS for phase in PHASES}


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("phase", PHASES)
def test_shooting_converges_and_meets_the_goals(optima: dict, speed: float, phase: str) -> None:
    solution = optima[(speed, phase)]
    problem = solution.problem
    assert solution.boundary_error <= SHOOTING_TOLERANCE
    assert (problem.position_weight_j_per_rad2, problem.velocity_weight_j_s2_per_rad2) == TABLE_5_4_WEIGHTS[phase]
    assert solution.energy_j < 0  # it regenerates
    if phase == "swing_flexion":  # the biomimetic peak "within 1 degree", nearly at rest
        assert abs(math.degrees(solution.knee_angle_rad[-1] - problem.knee_angle_goal_rad)) < 1.0
        assert abs(math.degrees(solution.knee_velocity_rad_s[-1])) < 20.0
    else:  # fully extended, the impact near the 80 °/s goal
        assert abs(math.degrees(solution.knee_angle_rad[-1])) < 2.0
        assert -120.0 < math.degrees(solution.knee_velocity_rad_s[-1]) < -40.0


@pytest.mark.parametrize("phase", PHASES)
def test_the_optimum_costs_less_than_every_constant_damping(optima: dict, phase: str) -> None:
    solution = optima[(1.0, phase)]
    sweep = [constant_damping_phase(solution.problem, DEVICE, damping) for damping in np.linspace(0.0, 3.0, 31)]
    assert all(solution.cost_j <= constant.cost_j + 1e-9 for constant in sweep)
    # and regenerates more than the constant dampings that meet the goals as well as it does
    as_good = [c for c in sweep if abs(c.knee_angle_rad[-1] - solution.problem.knee_angle_goal_rad)
               <= abs(solution.knee_angle_rad[-1] - solution.problem.knee_angle_goal_rad)]
    assert all(solution.energy_j <= constant.energy_j for constant in as_good)


@pytest.mark.parametrize("speed", SPEEDS)
def test_the_optimum_regenerates_more_than_the_table_5_3_laws(optima: dict, speed: float) -> None:
    optimal_j = -(optima[(speed, "swing_flexion")].energy_j + optima[(speed, "swing_extension")].energy_j)
    for configuration in ("baseline", "optimized_swing"):
        law = simulate_swing_reference(speed, configuration, DEVICE)
        assert optimal_j > -float(np.asarray(law.swing.electrical_j)[0]), configuration


def test_the_current_minimises_the_hamiltonian(optima: dict) -> None:
    """At samples of an optimal trajectory, H(i*) ≤ H(i) over a grid of currents of either sign
    (the β·|i| kink included), H = P_E + p1·θ̇_S + p2·θ̈_S of (5.24)."""
    solution = optima[(1.0, "swing_extension")]
    problem = solution.problem
    drive, leg = _constants(DEVICE)
    states = _run(problem, DEVICE, np.array(solution.costates0), OPTIMAL)[0]
    grid = np.linspace(-20.0, 20.0, 4001)
    for j in range(0, problem.t_s.shape[0], 25):
        args = (problem.thigh_angle_rad[j], problem.thigh_velocity_rad_s[j], problem.knee_accel_x_m_s2[j],
                problem.knee_accel_y_m_s2[j], drive, leg)

        def hamiltonian(current: float) -> float:
            part = kp.swing_partials(states[j, 0], states[j, 1], current, *args)
            return part.electrical_power_w + states[j, 2] * states[j, 1] + states[j, 3] * part.shank_accel_rad_s2

        best = hamiltonian(solution.current_a[j])
        assert best <= min(hamiltonian(i) for i in grid) + 1e-9 * max(1.0, abs(best))


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("phase", PHASES)
def test_direct_transcription_agrees_with_the_shooting(optima: dict, speed: float, phase: str) -> None:
    """The independent method (a piecewise-constant current on 20 segments, L-BFGS-B, no co-states):
    within 2 % in regenerated energy and 1° in terminal angle, and never a lower cost."""
    shot = optima[(speed, phase)]
    transcribed = transcribe_swing_phase(shot.problem, DEVICE, segments=20)
    assert transcribed.energy_j == pytest.approx(shot.energy_j, rel=0.02)
    assert abs(math.degrees(transcribed.knee_angle_rad[-1] - shot.knee_angle_rad[-1])) < 1.0
    assert transcribed.cost_j >= shot.cost_j - 1e-9


def test_a_shooting_that_does_not_converge_says_so_with_its_residual() -> None:
    with pytest.raises(ShootingError) as failed:
        solve_swing_phase(reference_phase(1.0, "swing_flexion"), DEVICE, tolerance=0.0)
    assert failed.value.residual >= 0.0 and "sum of squared errors" in str(failed.value)
