"""The averaged passive-switching model (3.7)–(3.16), (3.24) against its identities and the
dissertation's statements about Fig 3.4."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.pwm.averaged import (
    Regime,
    SwitchingCircuit,
    damping,
    max_speed_rad_s,
    operating_points,
    regime_boundary_duty,
    bridge_short_circuit_damping_nms_rad,
)
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

PRESETS = list(PWM_DRIVE_PRESETS.values())
IDS = list(PWM_DRIVE_PRESETS)


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_max_speed_is_clamp_voltage_over_k(params: PwmDriveParams) -> None:
    expected = (params.supply_voltage_v + 2 * params.diode_forward_voltage_v) / params.torque_constant_nm_per_a
    assert max_speed_rad_s(params) == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_open_leads_give_no_damping_below_max_speed_and_some_above(params: PwmDriveParams) -> None:
    limit = max_speed_rad_s(params)
    below = np.linspace(0.0, 0.999 * limit, 200)
    points = operating_points(0.0, below, params)
    assert np.all(points.damping_nms_rad == 0.0)
    assert np.all(points.regime == Regime.OPEN)
    above = np.linspace(1.01 * limit, 2 * limit, 50)
    # above ω_MAX the diodes conduct with the leads open: j = (kω − v_E − 2v_D)/(R_W + 2R_D + R_E)
    c = SwitchingCircuit.from_params(params)
    current = (c.torque_constant_nm_per_a * above - c.clamp_voltage_v) / c.regenerating_resistance_ohm
    np.testing.assert_allclose(damping(0.0, above, params), c.torque_constant_nm_per_a * current / above, rtol=1e-9)


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_full_duty_is_the_short_circuit_damping_at_every_speed(params: PwmDriveParams) -> None:
    speeds = np.geomspace(1.0, 3 * max_speed_rad_s(params), 100)
    expected = params.torque_constant_nm_per_a**2 / (params.winding_resistance_ohm + 2 * params.switch_on_resistance_ohm)
    np.testing.assert_allclose(damping(1.0, speeds, params), expected, rtol=1e-12)
    assert bridge_short_circuit_damping_nms_rad(params) == pytest.approx(expected, rel=1e-15)


def test_table_4_1_output_short_circuit_damping_is_the_dissertations_1_93() -> None:
    params = PWM_DRIVE_PRESETS["table4.1"]
    b_max = (params.torque_constant_nm_per_a * params.gear_ratio) ** 2 / params.winding_resistance_ohm
    assert params.output_winding_short_circuit_damping_nms_rad == pytest.approx(b_max, rel=1e-15)
    assert round(b_max, 2) == 1.93


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_damping_rises_monotonically_with_duty(params: PwmDriveParams) -> None:
    duty = np.linspace(0.0, 1.0, 2001)[:, None]
    speeds = np.linspace(5.0, 1.5 * max_speed_rad_s(params), 40)[None, :]
    z = damping(duty, speeds, params)
    assert np.all(np.diff(z, axis=0) >= -1e-15 * z.max())
    assert np.all(z[-1] > z[0])


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_damping_is_continuous_across_the_regime_boundary(params: PwmDriveParams) -> None:
    speeds = np.linspace(50.0, 0.95 * max_speed_rad_s(params), 25)
    boundary = regime_boundary_duty(speeds, params)
    assert np.all((boundary > 0) & (boundary < 1))
    before = operating_points(boundary - 1e-7, speeds, params)
    after = operating_points(np.minimum(boundary + 1e-7, 1.0), speeds, params)
    assert np.all(before.regime == Regime.DISCONTINUOUS)
    assert np.all(after.regime == Regime.CONTINUOUS)
    np.testing.assert_allclose(after.damping_nms_rad, before.damping_nms_rad, rtol=1e-4)


def test_boundary_duty_falls_with_speed_and_vanishes_at_max_speed() -> None:
    params = PWM_DRIVE_PRESETS["table3.2"]
    speeds = np.linspace(10.0, max_speed_rad_s(params) * 0.999, 60)
    boundary = regime_boundary_duty(speeds, params)
    assert np.all(np.diff(boundary) < 0)
    assert regime_boundary_duty(max_speed_rad_s(params) * 1.01, params) == 0.0


def test_low_speed_damping_is_concentrated_in_the_last_tenth_of_duty() -> None:
    """Fig 3.4: "more than 90% of the EMD range is limited to around 10% of the duty cycle
    range" at low velocities (Table 3.2, 45 kHz, 24 V); "around 10 %" read as the last 12 %."""
    params = PWM_DRIVE_PRESETS["table3.2"]
    for speed in (25.0, 50.0, 100.0):
        assert damping(0.88, speed, params) < 0.1 * damping(1.0, speed, params)


def test_dissertations_fig_3_4_test_points_fall_in_the_stated_regimes() -> None:
    """Fig 3.4 (b): points 1 (1000 rad/s, 70 %) and 2 (1700 rad/s, 50 %) build up current;
    points 3 (500 rad/s, 50 %) and 4 (1000 rad/s, 30 %) return to zero each period."""
    params = PWM_DRIVE_PRESETS["table3.2"]
    points = operating_points([0.7, 0.5, 0.5, 0.3], [1000.0, 1700.0, 500.0, 1000.0], params)
    assert list(points.regime) == [Regime.CONTINUOUS, Regime.CONTINUOUS, Regime.DISCONTINUOUS, Regime.DISCONTINUOUS]


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_magnitudes_do_not_depend_on_direction(params: PwmDriveParams) -> None:
    duty = np.linspace(0, 1, 11)
    forward = operating_points(duty, 800.0, params)
    backward = operating_points(duty, -800.0, params)
    np.testing.assert_array_equal(forward.damping_nms_rad, backward.damping_nms_rad)
    np.testing.assert_array_equal(forward.regenerated_power_w, backward.regenerated_power_w)


def _period_by_period(u: float, omega: float, params: PwmDriveParams, periods: int) -> tuple[float, float, float]:
    """Integrate the circuit through PWM periods with fine sub-steps of the exact solution (3.8),
    clipping at zero for behaviour N; returns the last period's average current, the supply's
    charge, and the resistive + diode energy balance residual [J]."""
    c = SwitchingCircuit.from_params(params)
    steps = 200  # every tested u is a multiple of 1/steps, so the switching instants are exact
    period = c.pwm_period_s
    current = 0.0
    for _ in range(periods):
        charge = charge_r = heat = 0.0
        start_energy = 0.5 * c.inductance_h * current**2
        for step in range(steps):
            dt = period / steps
            shorted = (step + 0.5) / steps < u
            resistance = c.shorted_resistance_ohm if shorted else c.regenerating_resistance_ohm
            drive = c.torque_constant_nm_per_a * omega - (0.0 if shorted else c.clamp_voltage_v)
            lam = c.inductance_h / resistance
            target = drive / resistance
            if not shorted and current <= 0.0 and drive <= 0.0:
                continue  # behaviour N
            end = (current - target) * math.exp(-dt / lam) + target
            if not shorted and end < 0.0:
                dt = lam * math.log((current - target) / -target)  # reaches zero within the sub-step
                end = 0.0
            q = target * dt + lam * (current - target) * -math.expm1(-dt / lam)
            # ∫ i² dt of the exponential segment, for the energy balance
            a, b = current - target, target
            q2 = b * b * dt + 2 * a * b * lam * -math.expm1(-dt / lam) + a * a * lam / 2 * -math.expm1(-2 * dt / lam)
            charge += q
            heat += resistance * q2
            if not shorted:
                charge_r += q
                heat += c.clamp_voltage_v * q
            current = end
        end_energy = 0.5 * c.inductance_h * current**2
        mechanical = c.torque_constant_nm_per_a * omega * charge
    residual = mechanical - heat - (end_energy - start_energy)
    return charge / period, c.supply_voltage_v * charge_r / period, residual / mechanical


@pytest.mark.parametrize(("u", "omega"), [(0.3, 1000.0), (0.7, 1000.0), (0.5, 500.0), (0.5, 1700.0), (0.95, 300.0)])
def test_closed_form_average_equals_the_circuit_integrated_period_by_period(u: float, omega: float) -> None:
    params = PWM_DRIVE_PRESETS["table3.2"]
    current, power, energy_residual = _period_by_period(u, omega, params, periods=60)
    point = operating_points(u, omega, params)
    assert float(point.avg_current_a) == pytest.approx(current, rel=2e-4)
    assert float(point.regenerated_power_w) == pytest.approx(power, rel=2e-4)
    assert abs(energy_residual) < 1e-9


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_regenerated_power_never_exceeds_absorbed_mechanical_power(params: PwmDriveParams) -> None:
    duty = np.linspace(0, 1, 101)[:, None]
    speeds = np.linspace(1.0, 2 * max_speed_rad_s(params), 80)[None, :]
    points = operating_points(duty, speeds, params)
    mechanical_w = points.damping_nms_rad * points.omega_rad_s**2
    assert np.all(points.regenerated_power_w >= 0)
    assert np.all(points.regenerated_power_w <= mechanical_w * (1 + 1e-12))


@pytest.mark.parametrize(("u", "omega", "parameter"), [(1.2, 100.0, "u"), (-0.1, 100.0, "u"),
                                                       (math.nan, 100.0, "u"), (0.5, math.inf, "omega_rad_s")])
def test_out_of_range_inputs_name_the_parameter(u: float, omega: float, parameter: str) -> None:
    with pytest.raises(ParameterError) as error:
        operating_points(u, omega, PWM_DRIVE_PRESETS["table3.2"])
    assert error.value.parameter == parameter
