"""Conventional vs passive damping emulation (dissertation sections 4.2–4.3, Figs 4.3–4.5)
checked against closed forms, energy identities and the dissertation's statements."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from regenlab_core.errors import ParameterError
from regenlab_core.pwm.damping_emulation import (
    EMULATION_CONTROLLER_PRESETS,
    DampingRig,
    EmulationController,
    EmulationRun,
    EmulationScenario,
    ideal_damper_velocity_amplitude,
    output_torque_constant_nm_per_a,
)
from regenlab_core.pwm.emulation_linear import (
    conventional_eigenvalues,
    conventional_input_matrix,
    conventional_state_matrix,
    passive_linear_eigenvalues,
    root_locus,
    stability_limit,
)
from regenlab_core.pwm.emulation_sim import simulate_conventional, simulate_passive
from regenlab_core.pwm.emulation_summary import summarize_run
from regenlab_schema import PWM_DRIVE_PRESETS

DRIVE = PWM_DRIVE_PRESETS["table4.1"]
RIG = DampingRig()
HIGH = EMULATION_CONTROLLER_PRESETS["high"]
MODERATE = EMULATION_CONTROLLER_PRESETS["moderate"]
NO_DELAY = replace(HIGH, reference_delay_s=0.0, duty_delay_s=0.0)
K = DRIVE.torque_constant_nm_per_a * DRIVE.gear_ratio
B_MAX = K**2 / DRIVE.winding_resistance_ohm
FIG_4_5 = EmulationScenario()  # 5 Hz, B 0.1 -> 1.5 at t = 1 s
FIG_4_4 = EmulationScenario(damping_nms_rad=1.4, step_time_s=None, duration_s=1.0)


@pytest.fixture(scope="module")
def fig45_conventional() -> EmulationRun:
    return simulate_conventional(DRIVE, RIG, HIGH, FIG_4_5)


@pytest.fixture(scope="module")
def fig45_passive() -> EmulationRun:
    return simulate_passive(DRIVE, RIG, HIGH, FIG_4_5)


@pytest.fixture(scope="module")
def fig44_conventional() -> EmulationRun:
    return simulate_conventional(DRIVE, RIG, MODERATE, FIG_4_4)


@pytest.fixture(scope="module")
def fig44_passive() -> EmulationRun:
    return simulate_passive(DRIVE, RIG, MODERATE, FIG_4_4)


# --- parameters -------------------------------------------------------------------------


def test_short_circuit_limit_is_kn_squared_over_r_and_the_dissertations_1_93() -> None:
    assert output_torque_constant_nm_per_a(DRIVE) == pytest.approx(0.014 * 72.1, rel=1e-15)
    b_max = DRIVE.output_winding_short_circuit_damping_nms_rad
    assert b_max == pytest.approx(B_MAX, rel=1e-12)
    assert b_max == pytest.approx(output_torque_constant_nm_per_a(DRIVE) ** 2 / DRIVE.winding_resistance_ohm, rel=1e-12)
    assert round(b_max, 2) == 1.93  # section 4.6


def test_rig_defaults_are_table_4_1() -> None:
    assert (RIG.inertia_kg_m2, RIG.damping_nms_rad, RIG.coulomb_friction_nm, RIG.lever_arm_m) == (
        0.002,
        0.013,
        0.0173,
        0.1,
    )


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: DampingRig(inertia_kg_m2=0.0), "inertia_kg_m2"),
        (lambda: DampingRig(damping_nms_rad=-1.0), "damping_nms_rad"),
        (lambda: EmulationController(velocity_filter_time_constant_s=0.0), "velocity_filter_time_constant_s"),
        (lambda: EmulationController(integral_gain_per_a_s=-1.0), "integral_gain_per_a_s"),
        (lambda: EmulationController(reference_delay_s=math.nan), "reference_delay_s"),
        (lambda: EmulationScenario(step_time_s=5.0, duration_s=2.0), "step_time_s"),
        (lambda: EmulationScenario(frequency_hz=0.0), "frequency_hz"),
        (lambda: conventional_state_matrix(-0.1, DRIVE, RIG, HIGH), "damping_nms_rad"),
        (lambda: stability_limit(DRIVE, RIG, HIGH, [1.0, 0.5]), "damping_grid_nms_rad"),
    ],
)
def test_bad_parameters_raise_parameter_error_naming_them(build, name: str) -> None:
    with pytest.raises(ParameterError, match=name) as caught:
        build()
    assert caught.value.parameter == name


# --- linear model (4.10), (4.13) ----------------------------------------------------------


def _dissertation_matrix_4_10(damping: float, controller: EmulationController) -> np.ndarray:
    """(4.10) transcribed from the dissertation with k -> k·n."""
    i0, b0 = RIG.inertia_kg_m2, RIG.damping_nms_rad
    r, ind, v_e = DRIVE.winding_resistance_ohm, DRIVE.inductance_h, DRIVE.supply_voltage_v
    kp, ki = controller.proportional_gain_per_a, controller.integral_gain_per_a_s
    tf = controller.velocity_filter_time_constant_s
    return np.array(
        [
            [-b0 / i0, 0, 0, K / i0],
            [1 / tf, -1 / tf, 0, 0],
            [0, -damping / K, 0, -1],
            [-K / ind, -kp * v_e * damping / (K * ind), ki * v_e / ind, -(r + kp * v_e) / ind],
        ]
    )


@pytest.mark.parametrize("damping", [0.0, 0.1, 1.5, 7.0])
def test_state_matrix_without_delays_is_4_10(damping: float) -> None:
    matrix = conventional_state_matrix(damping, DRIVE, RIG, NO_DELAY)
    np.testing.assert_allclose(matrix, _dissertation_matrix_4_10(damping, NO_DELAY), rtol=1e-14, atol=1e-9)
    np.testing.assert_array_equal(conventional_input_matrix(RIG, NO_DELAY)[:, 0], [1 / RIG.inertia_kg_m2, 0, 0, 0])


def test_state_matrix_is_vectorised_and_affine_in_damping() -> None:
    grid = np.array([0.0, 0.3, 1.1, 2.5])
    stacked = conventional_state_matrix(grid, DRIVE, RIG, HIGH)
    assert stacked.shape == (4, 6, 6)  # (4.10) plus the two Padé delay states
    for damping, matrix in zip(grid, stacked):
        np.testing.assert_array_equal(matrix, conventional_state_matrix(damping, DRIVE, RIG, HIGH))
    midpoint = 0.5 * (stacked[0] + stacked[3])
    np.testing.assert_allclose(conventional_state_matrix(1.25, DRIVE, RIG, HIGH), midpoint, rtol=1e-12, atol=1e-6)


def test_root_locus_is_stable_at_small_damping_and_unstable_above_the_limit() -> None:
    limit = stability_limit(DRIVE, RIG, HIGH)
    assert math.isfinite(limit) and 0.1 < limit < B_MAX  # Fig 4.3: a finite limit, below B_MAX
    locus = root_locus([0.1, 0.95 * limit, 1.05 * limit, 1.5, B_MAX], DRIVE, RIG, HIGH)
    assert np.all(locus.poles[0].real < 0) and np.all(locus.poles[1].real < 0)
    assert np.all(locus.max_real_part_per_s[2:] > 0)
    crossing = conventional_eigenvalues(limit, DRIVE, RIG, HIGH)[-1]
    assert abs(crossing.real) < 1e-6 * abs(crossing)  # the limit is where a pole meets the imaginary axis
    assert abs(crossing.imag) > 0  # through a complex pair: an oscillatory instability


def test_root_locus_to_dict_has_one_row_per_damping() -> None:
    plain = root_locus(np.linspace(0.0, 2.0, 7), DRIVE, RIG, HIGH).to_dict()
    assert len(plain["damping_nms_rad"]) == 7 and len(plain["pole_real_per_s"]) == 7
    assert all(isinstance(value, float) for value in plain["pole_imag_rad_s"][3])


def test_lower_gains_raise_the_limit_as_in_section_4_5_2() -> None:
    moderate = stability_limit(DRIVE, RIG, MODERATE)
    assert moderate > stability_limit(DRIVE, RIG, HIGH)
    assert moderate > FIG_4_4.damping_nms_rad  # Fig 4.4's B = 1.4 is stable for conventional control


def test_continuous_model_alone_stays_stable_up_to_b_max() -> None:
    # Without the digital-loop delays (4.10) cannot reproduce a limit below B_MAX.
    assert np.all(root_locus(np.linspace(0.0, B_MAX, 50), DRIVE, RIG, NO_DELAY).max_real_part_per_s < 0)


@pytest.mark.parametrize("controller", [HIGH, MODERATE, NO_DELAY])
def test_passive_linear_part_is_stable_with_closed_form_poles(controller: EmulationController) -> None:
    poles = passive_linear_eigenvalues(DRIVE, RIG, controller)
    expected = sorted(
        [
            -DRIVE.winding_resistance_ohm / DRIVE.inductance_h,
            -1 / controller.velocity_filter_time_constant_s,
            -RIG.damping_nms_rad / RIG.inertia_kg_m2,
        ]
    )
    np.testing.assert_allclose(poles.real, expected, rtol=1e-12)
    np.testing.assert_array_equal(poles.imag, 0.0)
    assert np.all(poles.real < 0)  # (4.13) has no B in it: stability holds for every B


# --- simulations (Figs 4.4, 4.5) --------------------------------------------------------


def test_fig45_conventional_grows_far_beyond_the_ideal_damper(fig45_conventional: EmulationRun) -> None:
    summary = summarize_run(fig45_conventional, RIG)
    ideal_low = ideal_damper_velocity_amplitude(0.1, RIG, FIG_4_5.torque_amplitude_nm, FIG_4_5.frequency_hz)
    ideal_high = ideal_damper_velocity_amplitude(1.5, RIG, FIG_4_5.torque_amplitude_nm, FIG_4_5.frequency_hz)
    assert summary.ideal_peak_velocity_final_rad_s == pytest.approx(ideal_high, rel=1e-12)
    assert summary.peak_velocity_before_step_rad_s == pytest.approx(ideal_low, rel=0.25)  # stable before the step
    assert summary.peak_velocity_final_rad_s >= 10 * ideal_high  # sustained oscillation after it
    assert summary.saturated and summary.net_motor_energy_j > 0  # the motor pumps energy in
    assert np.all(np.abs(fig45_conventional.duty) <= 1.0)


def test_fig45_passive_stays_bounded_with_the_same_gains(fig45_passive: EmulationRun) -> None:
    summary = summarize_run(fig45_passive, RIG)
    assert not summary.diverged
    assert summary.peak_velocity_final_rad_s <= 2 * summary.ideal_peak_velocity_final_rad_s
    assert summary.net_motor_energy_j < 0
    assert np.all((fig45_passive.duty >= 0.0) & (fig45_passive.duty <= 1.0))


def test_unsaturated_conventional_diverges_at_the_rate_of_the_unstable_pole() -> None:
    scenario = replace(FIG_4_5, divergence_factor=1e4)
    run = simulate_conventional(DRIVE, RIG, HIGH, scenario, saturate=False)
    assert run.diverged and run.scheme == "conventional_linear"
    pole = conventional_eigenvalues(1.5, DRIVE, RIG, HIGH)[-1]
    period = 2 * math.pi / abs(pole.imag)

    def peak(start: float) -> float:
        window = (run.time_s >= start) & (run.time_s < start + period)
        return float(np.abs(run.velocity_rad_s[window]).max())

    growth_per_s = math.log(peak(1.3) / peak(1.2)) / 0.1
    assert growth_per_s == pytest.approx(pole.real, rel=0.1)


def _rig_alone_response(time_s: np.ndarray) -> np.ndarray:
    """I_0·q̈ + B_0·q̇ = a·sin ωt from rest, closed form."""
    a, omega = FIG_4_5.torque_amplitude_nm, 2 * math.pi * FIG_4_5.frequency_hz
    i0, b0 = RIG.inertia_kg_m2, RIG.damping_nms_rad
    denominator = b0**2 + (i0 * omega) ** 2
    steady = a * (b0 * np.sin(omega * time_s) - i0 * omega * np.cos(omega * time_s)) / denominator
    return steady + a * i0 * omega / denominator * np.exp(-b0 / i0 * time_s)


def test_passive_is_bounded_by_the_motorless_response_for_every_damping_up_to_b_max() -> None:
    constant = replace(FIG_4_5, step_time_s=None, duration_s=1.0)
    free = simulate_passive(DRIVE, RIG, HIGH, replace(constant, damping_nms_rad=0.0))
    np.testing.assert_array_equal(free.motor_current_a, 0.0)  # B = 0: the leads never close
    free_peak = np.abs(free.velocity_rad_s).max()
    np.testing.assert_allclose(free.velocity_rad_s, _rig_alone_response(free.time_s), rtol=1e-4, atol=1e-5 * free_peak)
    for damping in np.linspace(0.25 * B_MAX, B_MAX, 4):
        run = simulate_passive(DRIVE, RIG, HIGH, replace(constant, damping_nms_rad=float(damping)))
        assert not run.diverged
        assert np.abs(run.velocity_rad_s).max() <= free_peak
        late_peak = np.abs(run.velocity_rad_s[run.time_s > 0.6]).max()
        strongest = ideal_damper_velocity_amplitude(B_MAX, RIG, constant.torque_amplitude_nm, constant.frequency_hz)
        free_steady = ideal_damper_velocity_amplitude(0.0, RIG, constant.torque_amplitude_nm, constant.frequency_hz)
        assert strongest * 0.99 <= late_peak < free_steady  # brakes, but no harder than short-circuit damping


def test_coulomb_friction_matches_its_describing_function() -> None:
    # τ_0·sgn q̇ acts on the fundamental like a viscous 4τ_0/(πX) at velocity amplitude X.
    scenario = EmulationScenario(
        torque_amplitude_nm=0.05,
        damping_nms_rad=0.0,
        step_time_s=None,
        duration_s=1.0,
        include_coulomb_friction=True,
    )
    run = simulate_passive(DRIVE, RIG, MODERATE, scenario)
    omega = 2 * math.pi * scenario.frequency_hz

    def balance(amplitude: float) -> float:
        damping = RIG.damping_nms_rad + 4 * RIG.coulomb_friction_nm / (math.pi * amplitude)
        return amplitude - scenario.torque_amplitude_nm / math.hypot(damping, RIG.inertia_kg_m2 * omega)

    expected = brentq(balance, 1e-3, 10.0)
    late_peak = np.abs(run.velocity_rad_s[run.time_s > 0.8]).max()
    assert late_peak == pytest.approx(expected, rel=0.05)
    assert late_peak < ideal_damper_velocity_amplitude(0.0, RIG, scenario.torque_amplitude_nm, scenario.frequency_hz)


# --- energy -------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["fig45_conventional", "fig45_passive", "fig44_conventional", "fig44_passive"])
def test_energy_balance_of_4_1_closes(which: str, request: pytest.FixtureRequest) -> None:
    run: EmulationRun = request.getfixturevalue(which)
    residual = run.supply_energy_j - run.magnetic_energy_j - run.resistive_energy_j - run.motor_energy_j
    scale = max(np.abs(run.resistive_energy_j).max(), 1e-6)
    assert np.abs(residual).max() <= 1e-5 * scale


@pytest.mark.parametrize("which", ["fig45_passive", "fig44_passive"])
def test_passive_motor_never_delivers_more_than_its_stored_magnetic_energy(
    which: str, request: pytest.FixtureRequest
) -> None:
    run: EmulationRun = request.getfixturevalue(which)
    tolerance = 1e-9
    assert np.all(-run.motor_energy_j >= -tolerance)  # absorbed energy is never negative
    assert np.all(run.active_energy_j <= np.maximum.accumulate(run.magnetic_energy_j) + tolerance)


def test_fig44_conventional_leaks_energy_in_the_active_quadrants(
    fig44_conventional: EmulationRun, fig44_passive: EmulationRun
) -> None:
    conventional = summarize_run(fig44_conventional, RIG)
    passive = summarize_run(fig44_passive, RIG)
    assert not conventional.diverged and not conventional.saturated
    ideal = conventional.ideal_peak_velocity_final_rad_s
    assert conventional.peak_velocity_final_rad_s == pytest.approx(ideal, rel=0.2)
    # more energy flows into the mechanism than the inductor ever held: it comes from the supply
    assert conventional.active_energy_j > 2 * conventional.max_magnetic_energy_j
    assert conventional.active_energy_j > 1e3 * passive.active_energy_j
    assert conventional.active_time_fraction > 10 * passive.active_time_fraction


# --- steady state (4.16) ----------------------------------------------------------------


@pytest.mark.parametrize("damping", [0.3, 1.0, 1.8])
def test_passive_steady_state_current_is_4_16(damping: float) -> None:
    velocity = 2.0
    scenario = EmulationScenario(
        damping_nms_rad=damping, step_time_s=None, duration_s=0.3, imposed_velocity_rad_s=velocity
    )
    run = simulate_passive(DRIVE, RIG, MODERATE, scenario)
    duty, current = run.duty[-1], run.motor_current_a[-1]
    assert current == pytest.approx(-(K / DRIVE.winding_resistance_ohm) * duty * velocity, rel=1e-6)  # (4.16)
    assert duty == pytest.approx(damping / B_MAX, rel=1e-5)  # the PI finds u = B/B_MAX
    assert run.motor_torque_nm[-1] == pytest.approx(-damping * velocity, rel=1e-5)


def test_conventional_steady_state_duty_balances_4_1() -> None:
    velocity, damping = 2.0, 1.0
    scenario = EmulationScenario(
        damping_nms_rad=damping, step_time_s=None, duration_s=0.3, imposed_velocity_rad_s=velocity
    )
    run = simulate_conventional(DRIVE, RIG, MODERATE, scenario)
    current = run.motor_current_a[-1]
    assert current == pytest.approx(-damping * velocity / K, rel=1e-6)  # integral action: i = i_REF
    expected_duty = (DRIVE.winding_resistance_ohm * current + K * velocity) / DRIVE.supply_voltage_v
    assert run.duty[-1] == pytest.approx(expected_duty, rel=1e-5)


# --- determinism and plotting -------------------------------------------------------------


def test_runs_are_deterministic_and_plain_for_plotting(fig44_passive: EmulationRun) -> None:
    again = simulate_passive(DRIVE, RIG, MODERATE, FIG_4_4)
    for name in ("time_s", "velocity_rad_s", "motor_current_a", "duty", "motor_energy_j"):
        np.testing.assert_array_equal(getattr(again, name), getattr(fig44_passive, name))
    plain = fig44_passive.to_dict(every=10)
    assert len(plain["time_s"]) == len(fig44_passive.time_s[::10]) == len(plain["duty"])
    assert all(type(value) is float for value in plain["velocity_rad_s"])
    assert plain["scheme"] == "passive" and plain["diverged"] is False
    with pytest.raises(ParameterError, match="every"):
        fig44_passive.to_dict(every=0)


def test_a_run_stops_with_a_clear_error_when_it_exceeds_its_solver_budget() -> None:
    from regenlab_core.errors import RegenLabError
    from regenlab_core.pwm.emulation_sim import SolverBudgetExceeded

    tight = replace(FIG_4_5, max_solver_evaluations=1_000)
    with pytest.raises(SolverBudgetExceeded, match="after 1,000 solver evaluations") as error:
        simulate_conventional(DRIVE, RIG, HIGH, tight)
    assert isinstance(error.value, RegenLabError)
    with pytest.raises(ParameterError) as bad:
        replace(FIG_4_5, max_solver_evaluations=0)
    assert bad.value.parameter == "max_solver_evaluations"
