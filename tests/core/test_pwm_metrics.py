"""Controllability and generation metrics (3.22)–(3.25) and their Fig 3.5 sweeps against the
dissertation's section 3.4.2 statements, and the drive-designer plot data (Fig 3.4, Fig 4.12, (3.24))."""

from __future__ import annotations

import json

import numpy as np
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.pwm.averaged import damping, max_speed_rad_s, operating_points
from regenlab_core.pwm.metrics import (
    SWEEP_FREQUENCIES_HZ,
    best_supply_power,
    controllability_metrics,
    generation_score,
    linearity_score,
    pwm_frequency_sweep,
    range_score,
    supply_voltage_sweep,
)
from regenlab_core.pwm.surfaces import damping_surface, supply_power_map, torque_velocity_region
from regenlab_core.pwm.switching import simulate_steady_state
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

TABLE_3_2 = PWM_DRIVE_PRESETS["table3.2"]
OMEGA_D = 700.0  # section 3.4.1


def _with(params: PwmDriveParams, **changes: float) -> PwmDriveParams:
    return PwmDriveParams(**{**params.model_dump(), **changes})


def _shorted_ohm(params: PwmDriveParams) -> float:
    return params.winding_resistance_ohm + 2 * params.switch_on_resistance_ohm


def _regenerating_ohm(params: PwmDriveParams) -> float:
    return params.winding_resistance_ohm + 2 * params.diode_resistance_ohm + params.supply_resistance_ohm


@pytest.fixture(scope="module")
def voltage_sweep():
    return supply_voltage_sweep()


@pytest.fixture(scope="module")
def frequency_sweep():
    return pwm_frequency_sweep()


def test_range_saturates_at_the_voltage_where_max_speed_reaches_the_design_speed(voltage_sweep) -> None:
    """S_R = 1 exactly when ω_MAX = (v_E + 2v_D)/k ≥ ω_D (3.16), i.e. v_E ≥ k·ω_D − 2v_D."""
    k, v_d = TABLE_3_2.torque_constant_nm_per_a, TABLE_3_2.diode_forward_voltage_v
    threshold_v = k * OMEGA_D - 2 * v_d
    assert voltage_sweep.full_range_voltage_v == pytest.approx(threshold_v, rel=1e-12)
    above = voltage_sweep.values >= threshold_v
    assert np.all(voltage_sweep.range_score[above] == 1.0)
    assert np.all(voltage_sweep.range_score[~above] < 1.0)
    assert np.all(np.diff(voltage_sweep.range_score) >= 0.0)
    assert range_score(_with(TABLE_3_2, supply_voltage_v=threshold_v * (1 + 1e-9))) == 1.0
    assert range_score(_with(TABLE_3_2, supply_voltage_v=threshold_v * (1 - 1e-3))) < 1.0


@pytest.mark.parametrize("voltage", [1.0, 3.0, 5.5])
def test_range_below_saturation_is_the_diode_clamped_open_leads_damping(voltage: float) -> None:
    """Above ω_MAX with u = 0 the diodes carry j = (kω − v_E − 2v_D)/(R_W + 2R_D + R_E), so
    S_R = 1 − z(0)/z(1) with z(0) = k·j/ω_D and z(1) = k²/(R_W + 2R_ON) (3.22)."""
    params = _with(TABLE_3_2, supply_voltage_v=voltage)
    k = params.torque_constant_nm_per_a
    open_current = (k * OMEGA_D - voltage - 2 * params.diode_forward_voltage_v) / _regenerating_ohm(params)
    expected = 1 - (k * open_current / OMEGA_D) / (k**2 / _shorted_ohm(params))
    assert range_score(params) == pytest.approx(expected, rel=1e-10)


def test_linearity_falls_monotonically_with_supply_voltage(voltage_sweep) -> None:
    assert voltage_sweep.values[0] == 1.0 and voltage_sweep.values[-1] == 48.0
    assert np.all(np.diff(voltage_sweep.linearity_score) < 0.0)


def test_lower_pwm_frequency_raises_linearity_and_lowers_generation(frequency_sweep) -> None:
    """Section 3.4.2: "The tradeoff between linearity and generation occurs between 1 kHz and
    50 kHz: lower values of PWM frequency will favor controllability"."""
    between = (frequency_sweep.values >= 1e3) & (frequency_sweep.values <= 50e3)
    assert between.sum() >= 10
    assert np.all(np.diff(frequency_sweep.linearity_score[between]) < 0.0)
    assert np.all(np.diff(frequency_sweep.generation_score[between]) > 0.0)
    assert np.all(frequency_sweep.range_score == 1.0)
    np.testing.assert_allclose(frequency_sweep.values, SWEEP_FREQUENCIES_HZ)
    assert frequency_sweep.values[0] == pytest.approx(50.0) and frequency_sweep.values[-1] == pytest.approx(200e3)


@pytest.mark.parametrize("frequency", [50.0, 100.0])
def test_linearity_at_low_frequency_approaches_the_straight_line(frequency: float) -> None:
    """For T_PWM ≫ λ the P phase settles at j = kω/(R_W + 2R_ON) after losing λ_P·j of charge,
    so z(u) ≈ z(1)·(u − λ_P/T) and S_L ≈ 1 − 2λ_P/T (3.23); the R phase's drain to zero adds
    between 0 and λ_R/T of charge per unit j·T, i.e. up to 2λ_R/T to S_L."""
    params = _with(TABLE_3_2, pwm_frequency_hz=frequency)
    lam_p = params.inductance_h / _shorted_ohm(params)
    lam_r = params.inductance_h / _regenerating_ohm(params)
    score = linearity_score(params)
    assert 1 - 2 * lam_p * frequency <= score <= 1 - 2 * lam_p * frequency + 2 * lam_r * frequency


def test_time_constant_is_reported_for_reference(frequency_sweep) -> None:
    assert frequency_sweep.time_constant_s == pytest.approx(TABLE_3_2.inductance_h / _shorted_ohm(TABLE_3_2))


@pytest.mark.parametrize("preset", list(PWM_DRIVE_PRESETS))
def test_every_metric_lies_within_zero_and_one(preset: str) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    for sweep in (supply_voltage_sweep(params), pwm_frequency_sweep(params)):
        for scores in (sweep.range_score, sweep.linearity_score, sweep.generation_score):
            assert np.all((scores >= 0.0) & (scores <= 1.0))
        assert np.all(sweep.generation_score > 0.0) and np.all(sweep.linearity_score > 0.0)


def _trapezoid_linearity(params: PwmDriveParams, duty_points: int, speed_points: int) -> float:
    """(3.23) by trapezoids on a uniform grid: independent of the Gauss rule's panel splits."""
    duty = np.linspace(0.0, 1.0, duty_points)
    speeds = np.linspace(0.0, OMEGA_D, speed_points)
    z = damping(duty[None, :], speeds[:, None], params)
    inner = 2 * np.trapezoid(z - z[:, :1], duty, axis=1) / (z[:, -1] - z[:, 0])
    return float(np.trapezoid(inner, speeds) / OMEGA_D)


@pytest.mark.parametrize("changes", [{}, {"supply_voltage_v": 3.0}, {"pwm_frequency_hz": 5e3}],
                         ids=["nominal", "3V", "5kHz"])
def test_linearity_quadrature_matches_converging_uniform_grids(changes: dict[str, float]) -> None:
    """Trapezoids converge (O(h²), the regime kink included) onto the composite Gauss value."""
    params = _with(TABLE_3_2, **changes)
    metrics = controllability_metrics(params)
    coarse = abs(_trapezoid_linearity(params, 1001, 351) - metrics.linearity_score)
    fine = abs(_trapezoid_linearity(params, 2001, 701) - metrics.linearity_score)
    assert fine < 5e-6 and fine < coarse / 2
    assert metrics.linearity_error_estimate < 1e-8


def test_generation_is_the_best_supply_power_over_the_mpt_bound() -> None:
    """S_P (3.25): max over u of (3.24) at ω_D over b_E·ω_D²/4, b_E = k²/R_W."""
    for params in PWM_DRIVE_PRESETS.values():
        duty, power = best_supply_power(params, OMEGA_D)
        fine = operating_points(np.linspace(0.0, 1.0, 20001), OMEGA_D, params).regenerated_power_w
        assert power >= fine.max() * (1 - 1e-9)
        assert float(operating_points(duty, OMEGA_D, params).regenerated_power_w) == pytest.approx(power, rel=1e-12)
        ideal = params.torque_constant_nm_per_a**2 / params.winding_resistance_ohm * OMEGA_D**2 / 4
        assert generation_score(params) == pytest.approx(power / ideal, rel=1e-12)


def test_switch_level_supply_power_at_the_best_duty_respects_maximum_power_transfer() -> None:
    """The motor's terminal power kω⟨|i|⟩ − R_W⟨i²⟩ cannot exceed (kω)²/(4R_W) (MPT), and the
    supply receives less than the terminals give: so S_P ≤ 1 also on the switch-level circuit."""
    duty, _power = best_supply_power(TABLE_3_2, OMEGA_D)
    steady = simulate_steady_state(duty, OMEGA_D, TABLE_3_2).steady_state
    k, r_w = TABLE_3_2.torque_constant_nm_per_a, TABLE_3_2.winding_resistance_ohm
    assert steady.supply_power_w < (k * OMEGA_D) ** 2 / (4 * r_w)
    assert steady.supply_power_w < steady.mechanical_power_w - r_w * steady.avg_current_a**2


def test_sweeps_are_deterministic(voltage_sweep) -> None:
    again = supply_voltage_sweep()
    np.testing.assert_array_equal(again.linearity_score, voltage_sweep.linearity_score)
    np.testing.assert_array_equal(again.generation_score, voltage_sweep.generation_score)
    assert again.to_dict() == voltage_sweep.to_dict()
    json.dumps(voltage_sweep.to_dict(), allow_nan=False)


@pytest.mark.parametrize(("call", "parameter"), [
    (lambda: range_score(TABLE_3_2, 0.0), "omega_design_rad_s"),
    (lambda: linearity_score(TABLE_3_2, float("nan")), "omega_design_rad_s"),
    (lambda: linearity_score(TABLE_3_2, nodes=1), "nodes"),
    (lambda: controllability_metrics(TABLE_3_2, 5e-324), "omega_design_rad_s"),
    (lambda: generation_score(TABLE_3_2, 1e-200), "omega_design_rad_s"),
    (lambda: supply_voltage_sweep(voltages_v=[0.0, 12.0]), "voltages_v"),
    (lambda: supply_voltage_sweep(voltages_v=[]), "voltages_v"),
    (lambda: pwm_frequency_sweep(frequencies_hz=[0.5]), "frequencies_hz"),
    (lambda: pwm_frequency_sweep(supply_voltage_v=-1.0), "supply_voltage_v"),
    (lambda: damping_surface(TABLE_3_2, omega_points=1), "omega_points"),
    (lambda: torque_velocity_region(TABLE_3_2, duty_levels=[1.5]), "duty_levels"),
])
def test_bad_arguments_name_the_parameter(call, parameter: str) -> None:
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.parameter == parameter


@pytest.mark.parametrize("preset", list(PWM_DRIVE_PRESETS))
def test_damping_surface_has_the_fig_3_4_features(preset: str) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    surface = damping_surface(params)
    z = surface.damping_nms_rad
    assert z.shape == (surface.omega_rad_s.size, surface.duty.size)
    # u = 1: the short-circuit damping at every speed; u = 0: none below ω_MAX (3.16)
    np.testing.assert_allclose(z[:, -1], params.torque_constant_nm_per_a**2 / _shorted_ohm(params), rtol=1e-12)
    below = surface.omega_rad_s < max_speed_rad_s(params)
    assert np.all(z[below, 0] == 0.0) and np.all(z[~below, 0] > 0.0)
    # the boundary line falls from u = 1 towards 0 at ω_MAX and separates the regimes
    line = surface.boundary_duty
    assert surface.boundary_omega_rad_s[-1] == pytest.approx(max_speed_rad_s(params))
    assert np.all(np.diff(line) < 0) and line[-1] == 0.0
    boundary_at_grid = np.interp(surface.omega_rad_s[below], surface.boundary_omega_rad_s, line)
    continuous = surface.regime[below] == 2
    clear = np.abs(surface.duty[None, :] - boundary_at_grid[:, None]) > 0.02
    assert np.all(continuous[clear] == (surface.duty[None, :] > boundary_at_grid[:, None])[clear])
    json.dumps(surface.to_dict(), allow_nan=False)


@pytest.mark.parametrize("preset", list(PWM_DRIVE_PRESETS))
def test_torque_velocity_region_is_the_passive_band_of_fig_4_12(preset: str) -> None:
    params = PWM_DRIVE_PRESETS[preset]
    region = torque_velocity_region(params)
    n, k = params.gear_ratio, params.torque_constant_nm_per_a
    speed = region.output_speed_rad_s
    # shorted leads: τ = −(kn)²/(R_W + 2R_ON)·q̇ ((4.16) at u = 1); open leads: none below ω_MAX/n
    np.testing.assert_allclose(region.shorted_torque_nm, -(k * n) ** 2 / _shorted_ohm(params) * speed, atol=1e-12)
    slow = np.abs(speed) < max_speed_rad_s(params) / n
    assert np.all(region.open_torque_nm[slow] == 0.0)
    # passive: torque opposes speed; the duty contours lie inside the band, ordered by duty
    band = np.vstack([region.open_torque_nm, region.contour_torque_nm, region.shorted_torque_nm])
    assert np.all(band * speed[None, :] <= 0.0)
    assert np.all(np.diff(np.abs(band), axis=0) >= -1e-12)
    np.testing.assert_allclose(region.contour_current_a, region.contour_torque_nm / (n * k))
    np.testing.assert_allclose(region.shorted_current_a[::-1], -region.shorted_current_a, atol=1e-12)
    json.dumps(region.to_dict(), allow_nan=False)


def test_supply_power_map_stays_below_mechanical_power_and_the_mpt_bound() -> None:
    power_map = supply_power_map(TABLE_3_2)
    assert np.all(power_map.supply_power_w <= power_map.mechanical_power_w * (1 + 1e-12))
    assert np.all(power_map.supply_power_w <= power_map.ideal_power_w[:, None] * (1 + 1e-12))
    assert np.all(power_map.best_power_w >= power_map.supply_power_w.max(axis=1) * (1 - 1e-12))
    json.dumps(power_map.to_dict(), allow_nan=False)
