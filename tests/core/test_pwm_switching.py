"""The switch-level simulation of Fig 3.3 against the averaged closed form (3.11)–(3.14), (3.24),
the diode logic of the P/R/N behaviours (Table 3.1, (3.10), (3.16)) and the energy balance."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.pwm.averaged import Regime, max_speed_rad_s, operating_points, regime_boundary_duty
from regenlab_core.pwm.switching import PHASE_LABELS, Phase, simulate_periods, simulate_steady_state
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

TABLE_3_2 = PWM_DRIVE_PRESETS["table3.2"]
FIG_3_4_POINTS = [(0.7, 1000.0), (0.5, 1700.0), (0.5, 500.0), (0.3, 1000.0)]  # test points 1, 2, 3, 4


def _resistances(params: PwmDriveParams) -> tuple[float, float, float]:
    """R_W + 2R_ON, R_W + 2R_D + R_E and v_E + 2v_D of Table 3.1."""
    shorted = params.winding_resistance_ohm + 2 * params.switch_on_resistance_ohm
    regenerating = params.winding_resistance_ohm + 2 * params.diode_resistance_ohm + params.supply_resistance_ohm
    return shorted, regenerating, params.supply_voltage_v + 2 * params.diode_forward_voltage_v


def _points_per_regime(params: PwmDriveParams) -> list[tuple[float, float]]:
    """For speeds at 20 %, 50 % and 80 % of ω_MAX: the duty 0.02 below and above the regime
    boundary, and well inside each regime (a quarter of the way from the boundary to 0 and 1);
    at 50 % also 0.002 either side of the boundary."""
    points = []
    for fraction in (0.2, 0.5, 0.8):
        speed = fraction * max_speed_rad_s(params)
        boundary = float(regime_boundary_duty(speed, params))
        points += [(boundary - 0.02, speed), (boundary + 0.02, speed), (0.75 * boundary, speed),
                   (boundary + 0.25 * (1 - boundary), speed)]
        if fraction == 0.5:
            points += [(boundary - 0.002, speed), (boundary + 0.002, speed)]
    return points


CASES = [("table3.2", u, w) for u, w in FIG_3_4_POINTS] + [
    (name, round(u, 6), w) for name, params in PWM_DRIVE_PRESETS.items() for u, w in _points_per_regime(params)
]


@pytest.mark.parametrize(("preset", "u", "omega"), CASES)
def test_switch_level_steady_state_matches_the_averaged_model(preset: str, u: float, omega: float) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    steady = simulate_steady_state(u, omega, params).steady_state
    assert steady is not None
    averaged = operating_points(u, omega, params)
    # the current opposes the velocity; the averaged model gives its magnitude (3.11)/(3.12)
    assert steady.avg_current_a < 0
    assert -steady.avg_current_a == pytest.approx(float(averaged.avg_current_a), rel=0.02)
    # power into the supply's source v_E, (3.24)
    assert steady.supply_power_w == pytest.approx(float(averaged.regenerated_power_w), rel=0.02)


def test_cases_cover_both_regimes_for_both_presets() -> None:
    regimes = {(preset, int(operating_points(u, w, PWM_DRIVE_PRESETS[preset]).regime)) for preset, u, w in CASES}
    assert regimes == {(name, code) for name in PWM_DRIVE_PRESETS for code in (Regime.DISCONTINUOUS, Regime.CONTINUOUS)}
    fig = [int(operating_points(u, w, TABLE_3_2).regime) for u, w in FIG_3_4_POINTS]
    assert fig == [Regime.CONTINUOUS, Regime.CONTINUOUS, Regime.DISCONTINUOUS, Regime.DISCONTINUOUS]


def _steady_slice(run, first_period: int) -> np.ndarray:
    return run.time_s >= first_period * run.pwm_period_s


def _discontinuous_points() -> list[tuple[str, float, float]]:
    """Fig 3.4's points 3 and 4, and for both presets 60 % of the boundary duty at 20 % and 70 %
    of ω_MAX."""
    points = [("table3.2", 0.5, 500.0), ("table3.2", 0.3, 1000.0)]
    for name, params in PWM_DRIVE_PRESETS.items():
        for fraction in (0.2, 0.7):
            speed = fraction * max_speed_rad_s(params)
            points.append((name, round(0.6 * float(regime_boundary_duty(speed, params)), 6), speed))
    return points


@pytest.mark.parametrize(("preset", "u", "omega"), _discontinuous_points())
def test_discontinuous_current_returns_to_zero_each_period_without_changing_sign(preset: str, u: float,
                                                                                 omega: float) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    assert operating_points(u, omega, params).regime == Regime.DISCONTINUOUS
    run = simulate_steady_state(u, omega, params)
    first = run.steady_state.first_period
    window = _steady_slice(run, first)
    assert np.all(run.current_a[window] <= 0.0) and run.current_a[window].min() < 0.0
    periods = run.periods
    assert np.all(periods.end_current_a[first:] == 0.0)
    # each period passes through behaviour N after the current has reached zero in R
    period_index = np.floor(run.time_s / run.pwm_period_s + 1e-9).astype(int)
    for index in range(first, periods.start_s.size):
        assert np.any(run.phase[(period_index == index) & window] == Phase.OPEN)
    # the zero crossing comes t_N after the switches open, t_N from (3.10)
    shorted, regenerating, clamp = _resistances(params)
    k, inductance, period = params.torque_constant_nm_per_a, params.inductance_h, params.pwm_period_s
    lam_p, lam_r = inductance / shorted, inductance / regenerating
    # Table 3.1 with sgn(i) = −1 (ω > 0): f_P = −kω/L, f_R = (v_E + 2v_D)/L − kω/L
    f_p, f_r = -k * omega / inductance, clamp / inductance - k * omega / inductance
    t_p = u * period
    peak = lam_p * f_p * (1 - math.exp(-t_p / lam_p))  # i_P(t_P, 0) by (3.8)
    # i_R(t_N, peak) = 0 in (3.8); the dissertation's printed (3.10) reads "log 1 − …" where solving (3.8)
    # gives 1 + λ_P f_P (e^(−t_P/λ_P) − 1)/(λ_R f_R) = 1 − peak/(λ_R f_R)
    t_n = lam_r * math.log(1 - peak / (lam_r * f_r))
    np.testing.assert_allclose(periods.zero_time_s[first:], t_p + t_n, rtol=1e-7)


@pytest.mark.parametrize("preset", list(PWM_DRIVE_PRESETS))
def test_continuous_current_never_reaches_zero_in_steady_state(preset: str) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    u, omega = 0.7, 1000.0
    assert operating_points(u, omega, params).regime == Regime.CONTINUOUS
    run = simulate_steady_state(u, omega, params)
    window = _steady_slice(run, run.steady_state.first_period)
    assert np.all(run.current_a[window] < 0.0)
    assert not np.any(run.phase[window] == Phase.OPEN)
    assert np.all(np.isnan(run.periods.zero_time_s[run.steady_state.first_period:]))


@pytest.mark.parametrize(("u", "omega"), [(0.5, 500.0), (0.7, 1000.0), (0.0, 3000.0)])
def test_negative_speed_mirrors_the_current(u: float, omega: float) -> None:
    forward = simulate_steady_state(u, omega, TABLE_3_2)
    backward = simulate_steady_state(u, -omega, TABLE_3_2)
    np.testing.assert_array_equal(backward.time_s, forward.time_s)
    np.testing.assert_array_equal(backward.phase, forward.phase)
    np.testing.assert_allclose(backward.current_a, -forward.current_a, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(backward.supply_current_a, forward.supply_current_a, rtol=1e-12, atol=1e-12)
    assert backward.current_a.max() > 0.0 and np.all(backward.current_a >= 0.0)
    assert backward.steady_state.supply_power_w == pytest.approx(forward.steady_state.supply_power_w, rel=1e-12)


@pytest.mark.parametrize("preset", list(PWM_DRIVE_PRESETS))
def test_open_leads_conduct_only_above_max_speed(preset: str) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    limit = max_speed_rad_s(params)  # (3.16)
    below = simulate_steady_state(0.0, 0.95 * limit, params)
    assert np.all(below.current_a == 0.0)
    assert np.all(below.phase == Phase.OPEN)
    for sign in (1.0, -1.0):
        speed = sign * 1.2 * limit
        above = simulate_steady_state(0.0, speed, params).steady_state
        _, regenerating, clamp = _resistances(params)
        # DC through the diodes: L di/dt = 0 = −R_R·i − clamp·sgn(i) − kω
        expected = -sign * (params.torque_constant_nm_per_a * abs(speed) - clamp) / regenerating
        assert above.avg_current_a == pytest.approx(expected, rel=1e-6)
        assert above.supply_power_w == pytest.approx(params.supply_voltage_v * abs(expected), rel=1e-6)


@pytest.mark.parametrize("preset", list(PWM_DRIVE_PRESETS))
@pytest.mark.parametrize(("u", "omega"), [(0.3, 1000.0), (0.7, 1000.0), (1.0, 400.0), (0.0, 3000.0)])
def test_energy_balance_over_whole_steady_periods(preset: str, u: float, omega: float) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    run = simulate_steady_state(u, omega, params)
    steady = run.steady_state
    first = steady.first_period
    periods = run.periods
    losses = steady.resistive_loss_w + steady.diode_forward_loss_w + steady.supply_power_w
    assert steady.mechanical_power_w > 0
    assert steady.mechanical_power_w == pytest.approx(losses, rel=1e-8)
    # over whole steady periods the inductor returns to its energy
    stored = periods.inductor_energy_change_j[first:].sum() / (periods.start_s.size - first) / params.pwm_period_s
    assert abs(stored) < 1e-8 * steady.mechanical_power_w
    assert abs(steady.energy_residual_w) < 1e-8 * steady.mechanical_power_w
    # diode forward losses are 2v_D per v_E of supply power
    assert steady.diode_forward_loss_w == pytest.approx(
        2 * params.diode_forward_voltage_v / params.supply_voltage_v * steady.supply_power_w, rel=1e-12)


def test_slowly_varying_speed_is_tracked_quasi_statically_with_energy_balance_per_period() -> None:
    """ω(t) = 1500 sin(2π·20 t) rad/s at 5 kHz PWM (T_PWM = 200 µs, a few λ): each period's
    average follows the averaged model at that period's speed, the current opposes ω through
    the reversal, and every period balances energy including ½L·Δi²."""
    params = PwmDriveParams(**{**TABLE_3_2.model_dump(), "pwm_frequency_hz": 5e3})
    amplitude, frequency = 1500.0, 20.0

    def speed(t_s: float) -> float:
        return amplitude * math.sin(2 * math.pi * frequency * t_s)

    run = simulate_periods(0.6, speed, params, periods=250, samples_per_phase=3)
    periods = run.periods
    middle = np.array([speed(t + params.pwm_period_s / 2) for t in periods.start_s])
    moving = np.abs(middle) > 0.3 * amplitude
    expected = operating_points(0.6, middle[moving], params).avg_current_a
    relative = np.abs(-np.sign(middle[moving]) * periods.avg_current_a[moving] - expected) / expected
    assert relative.max() < 0.05 and np.median(relative) < 0.01
    np.testing.assert_array_equal(np.sign(periods.avg_current_a[moving]), -np.sign(middle[moving]))
    balance = (periods.mechanical_power_w - periods.resistive_loss_w - periods.diode_forward_loss_w
               - periods.supply_power_w - periods.inductor_energy_change_j / params.pwm_period_s)
    assert np.abs(balance).max() < 1e-8 * np.abs(periods.mechanical_power_w).max()
    assert set(run.phase_labels) == set(PHASE_LABELS)
    np.testing.assert_allclose(run.omega_rad_s, [speed(t) for t in run.time_s])
    assert run.steady_state is None


def test_runs_are_deterministic() -> None:
    first = simulate_steady_state(0.5, 1700.0, TABLE_3_2)
    second = simulate_steady_state(0.5, 1700.0, TABLE_3_2)
    np.testing.assert_array_equal(first.current_a, second.current_a)
    np.testing.assert_array_equal(first.time_s, second.time_s)
    assert first.steady_state == second.steady_state


def test_to_dict_is_decimated_json() -> None:
    run = simulate_steady_state(0.7, 1000.0, TABLE_3_2)
    data = run.to_dict(max_samples=300)
    assert len(data["time_s"]) <= 300 and data["time_s"][0] == 0.0 and data["time_s"][-1] == run.time_s[-1]
    assert set(data["phase"]) <= set(PHASE_LABELS)
    assert len(data["periods"]["avg_current_a"]) == run.periods.start_s.size
    json.dumps(data, allow_nan=False)


def test_samples_are_labelled_with_their_phase() -> None:
    u = 0.5
    run = simulate_steady_state(u, 500.0, TABLE_3_2)
    period = run.pwm_period_s
    offset = run.time_s - np.floor(run.time_s / period + 1e-9) * period  # time into the period
    switch = u * period
    shorted = run.phase == Phase.SHORTED
    assert np.all(offset[shorted] <= switch * (1 + 1e-9))
    # off-phase samples lie after the switching instant (or at the next period's start)
    off = ~shorted
    assert np.all((offset[off] >= switch * (1 - 1e-9)) | (offset[off] <= 1e-9 * period))
    assert np.all(run.supply_current_a[run.phase != Phase.REGENERATING] == 0.0)
    regenerating = run.phase == Phase.REGENERATING
    np.testing.assert_array_equal(run.supply_current_a[regenerating], np.abs(run.current_a[regenerating]))


@pytest.mark.parametrize(("call", "parameter"), [
    (lambda: simulate_steady_state(1.1, 100.0, TABLE_3_2), "u"),
    (lambda: simulate_steady_state(math.nan, 100.0, TABLE_3_2), "u"),
    (lambda: simulate_steady_state(0.5, math.inf, TABLE_3_2), "omega_rad_s"),
    (lambda: simulate_periods(0.5, 100.0, TABLE_3_2, periods=0), "periods"),
    (lambda: simulate_steady_state(0.5, lambda t: 100.0, TABLE_3_2), "omega_rad_s"),
    (lambda: simulate_steady_state(0.5, 100.0, TABLE_3_2, averaging_periods=0), "averaging_periods"),
    (lambda: simulate_steady_state(0.7, 1000.0, TABLE_3_2, max_periods=3), "max_periods"),
    (lambda: simulate_steady_state(0.7, 1000.0, TABLE_3_2).to_dict(max_samples=1), "max_samples"),
])
def test_bad_arguments_name_the_parameter(call, parameter: str) -> None:
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.parameter == parameter
