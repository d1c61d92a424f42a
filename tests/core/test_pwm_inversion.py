"""Newton–Raphson feedforward inversion (3.17)–(3.19) against the averaged model (3.15) and
the dissertation's statements in section 3.3.2.1 (0.1 % tolerance, M = 5, warm start, saturation)."""

from __future__ import annotations

import numba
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
)
from regenlab_core.pwm.inversion import (
    FeedforwardInverter,
    damping_slope_kernel,
    invert_damping,
    invert_kernel,
    reference_inverse,
)
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

PRESETS = list(PWM_DRIVE_PRESETS.values())
IDS = list(PWM_DRIVE_PRESETS)
DISSERTATION_REL_TOL = 1e-3  # "The relative error threshold was chosen as 0.1 %"
DISSERTATION_M = 5  # "and M = 5"
OMEGA_D = 700.0  # ω_D of section 3.4.1 [rad/s]


def _achievable_grid(params: PwmDriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Targets spanning [z(0, ω), z(1, ω)] at speeds below and above ω_MAX, both ends included."""
    speeds = np.concatenate([[1.0], np.geomspace(2.0, 1.6 * max_speed_rad_s(params), 120)])
    fractions = np.concatenate([np.geomspace(1e-3, 0.05, 20), np.linspace(0.06, 1.0, 60)])
    low, high = damping(0.0, speeds, params), damping(1.0, speeds, params)
    targets = low[:, None] + fractions[None, :] * (high - low)[:, None]
    return targets, np.broadcast_to(speeds[:, None], targets.shape)


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_round_trip_meets_the_dissertation_tolerance_wherever_achievable(params: PwmDriveParams) -> None:
    targets, speeds = _achievable_grid(params)
    result = invert_damping(targets, speeds, params, max_iterations=30)
    achieved = damping(result.u, speeds, params)
    assert np.all(result.achievable)
    assert np.max(np.abs(achieved - targets) / targets) <= DISSERTATION_REL_TOL
    np.testing.assert_allclose(result.final_rel_error, np.abs(achieved - targets) / targets, rtol=1e-9, atol=1e-15)
    assert np.all((result.u >= 0.0) & (result.u <= 1.0))


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_targets_right_at_the_regime_threshold_converge(params: PwmDriveParams) -> None:
    # z is not differentiable where t_N = t_R (3.10); the derivative used there must still work
    speeds = np.linspace(5.0, 0.995 * max_speed_rad_s(params), 300)
    threshold = regime_boundary_duty(speeds, params)
    targets = damping(threshold, speeds, params)
    for start in (0.0, 0.5, 1.0):
        result = invert_damping(targets, speeds, params, u_start=start, max_iterations=30)
        assert np.all(result.achievable)
        assert np.max(result.final_rel_error) <= DISSERTATION_REL_TOL


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_slope_at_the_threshold_lies_between_the_one_sided_slopes(params: PwmDriveParams) -> None:
    circuit = SwitchingCircuit.from_params(params).as_tuple()
    k, inductance, r_p, r_r, clamp_v, _supply, period = circuit
    step = 1e-4
    for omega in np.linspace(50.0, 0.9 * max_speed_rad_s(params), 12):
        u_b = float(regime_boundary_duty(omega, params))
        if u_b >= 1.0 - 2 * step:
            continue
        z_left, z_mid, z_right = damping([u_b - step, u_b, u_b + step], omega, params)
        left, right = (z_mid - z_left) / step, (z_right - z_mid) / step
        slope = damping_slope_kernel(u_b, omega, k, inductance, r_p, r_r, clamp_v, period)
        assert slope > 0.0
        assert min(left, right) * 0.98 <= slope <= max(left, right) * 1.02


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_unachievable_targets_saturate_and_say_so(params: PwmDriveParams) -> None:
    limit = max_speed_rad_s(params)
    below = np.linspace(10.0, 0.99 * limit, 40)
    too_high = invert_damping(1.5 * damping(1.0, below, params), below, params, max_iterations=DISSERTATION_M)
    assert np.all(too_high.u == 1.0) and not np.any(too_high.achievable)
    assert np.all(too_high.iterations <= DISSERTATION_M)
    above = np.linspace(1.05 * limit, 2.0 * limit, 40)
    too_low = invert_damping(0.5 * damping(0.0, above, params), above, params, max_iterations=DISSERTATION_M)
    assert np.all(too_low.u == 0.0) and not np.any(too_low.achievable)
    assert np.all(too_low.iterations <= DISSERTATION_M)


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_zero_target_is_open_leads_below_max_speed_only(params: PwmDriveParams) -> None:
    limit = max_speed_rad_s(params)
    below = invert_damping(0.0, [0.0, 0.5 * limit], params)
    assert np.all(below.u == 0.0) and np.all(below.achievable)
    above = invert_damping(0.0, 1.2 * limit, params)
    assert above.u == 0.0 and not above.achievable


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_iteration_limit_m_is_respected_from_a_cold_start(params: PwmDriveParams) -> None:
    targets, speeds = _achievable_grid(params)
    for limit in (1, 2, DISSERTATION_M):
        result = invert_damping(targets, speeds, params, max_iterations=limit)
        assert np.max(result.iterations) <= limit
        # an unconverged call reports an error above the tolerance, a converged one below
        converged = result.final_rel_error <= DISSERTATION_REL_TOL
        assert np.all(result.iterations[~converged] == limit)


def _sinusoid(params: PwmDriveParams, t_s: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Fig 3.9 (a): EMD between 5 % and 85 % of the maximum, 0.5 Hz."""
    fraction = 0.45 + 0.40 * np.sin(2 * np.pi * 0.5 * t_s)
    return fraction * damping(1.0, omega, params)


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
@pytest.mark.parametrize("task", ["damping_sine", "speed_sine"])
def test_warm_start_along_a_slow_reference_needs_one_or_two_iterations(params: PwmDriveParams, task: str) -> None:
    t_s = np.arange(0.0, 4.0, 1 / 500.0)  # the dissertation's 500 Hz feedforward
    if task == "damping_sine":
        omega = np.full_like(t_s, OMEGA_D / 2)
        targets = _sinusoid(params, t_s, omega)
    else:  # Fig 3.9 (b): speed between 3ω_D/8 and 7ω_D/8, 50 % EMD
        omega = OMEGA_D * (5 / 8 + 2 / 8 * np.sin(2 * np.pi * 0.5 * t_s))
        targets = 0.5 * damping(1.0, omega, params)
    result = invert_damping(targets, omega, params, max_iterations=DISSERTATION_M, chained=True)
    assert np.max(result.iterations) <= DISSERTATION_M
    assert np.mean(result.iterations[1:] <= 2) >= 0.95
    assert np.all(result.achievable)
    assert np.max(result.final_rel_error[1:]) <= DISSERTATION_REL_TOL


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_inverter_object_is_the_chained_array_call(params: PwmDriveParams) -> None:
    t_s = np.arange(0.0, 1.0, 1 / 500.0)
    omega = np.full_like(t_s, 300.0)
    targets = _sinusoid(params, t_s, omega)
    inverter = FeedforwardInverter(params)
    assert inverter.u == 0.5  # the dissertation: "On startup, the initial guess is u0 = 0.5"
    duties = [inverter.update(float(z), float(w)) for z, w in zip(targets, omega)]
    chained = invert_damping(targets, omega, params, chained=True)
    np.testing.assert_array_equal(duties, chained.u)
    inverter.reset()
    assert inverter.u == 0.5


@pytest.mark.parametrize("params", PRESETS, ids=IDS)
def test_newton_agrees_with_the_bisection_reference(params: PwmDriveParams) -> None:
    targets, speeds = _achievable_grid(params)
    exact = reference_inverse(targets, speeds, params)
    np.testing.assert_allclose(damping(exact, speeds, params), targets, rtol=1e-8)
    newton = invert_damping(targets, speeds, params, max_iterations=30, rel_tol=1e-9)
    np.testing.assert_allclose(newton.u, exact, atol=1e-6)


def test_reference_inverse_saturates_unreachable_targets() -> None:
    params = PWM_DRIVE_PRESETS["table3.2"]
    limit = max_speed_rad_s(params)
    assert reference_inverse(2 * damping(1.0, 100.0, params), 100.0, params) == 1.0
    assert reference_inverse(0.5 * damping(0.0, 1.5 * limit, params), 1.5 * limit, params) == 0.0


def test_kernel_is_callable_from_numba_code() -> None:
    params = PWM_DRIVE_PRESETS["table4.1"]
    k, inductance, r_p, r_r, clamp_v, _supply, period = SwitchingCircuit.from_params(params).as_tuple()

    @numba.njit
    def track(targets, omega):
        u, out = 0.5, np.empty(targets.size)
        for index in range(targets.size):
            u, _iterations, _ok = invert_kernel(targets[index], omega, k, inductance, r_p, r_r, clamp_v, period,
                                                u, 1e-3, 5)
            out[index] = u
        return out

    omega = 400.0
    targets = np.linspace(0.1, 0.9, 50) * damping(1.0, omega, params)
    duties = track(targets, omega)
    assert np.max(np.abs(damping(duties, omega, params) - targets) / targets) <= DISSERTATION_REL_TOL


def test_negative_speeds_give_the_same_duty_as_positive() -> None:
    params = PWM_DRIVE_PRESETS["table3.2"]
    targets = np.linspace(0.05, 0.95, 10) * damping(1.0, 500.0, params)
    np.testing.assert_array_equal(invert_damping(targets, -500.0, params).u, invert_damping(targets, 500.0, params).u)


def test_low_speed_targets_in_the_discontinuous_regime_are_reached() -> None:
    # the dissertation: "more than 90 % of the EMD range is limited to around 10 % of the duty range"
    params = PWM_DRIVE_PRESETS["table3.2"]
    omega = 100.0
    targets = np.linspace(0.002, 0.05, 30) * damping(1.0, omega, params)
    result = invert_damping(targets, omega, params, max_iterations=30)
    regimes = operating_points(result.u, omega, params).regime
    assert np.all(regimes == Regime.DISCONTINUOUS)
    assert np.max(result.final_rel_error) <= DISSERTATION_REL_TOL


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"rel_tol": 0.0}, "rel_tol"), ({"max_iterations": 0}, "max_iterations"), ({"u_start": 1.5}, "u_start")],
)
def test_bad_settings_name_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ParameterError) as caught:
        invert_damping(1e-4, 100.0, PWM_DRIVE_PRESETS["table3.2"], **kwargs)
    assert caught.value.parameter == name


def test_negative_or_nan_targets_are_rejected() -> None:
    params = PWM_DRIVE_PRESETS["table3.2"]
    for bad in (-1e-4, float("nan")):
        with pytest.raises(ParameterError) as caught:
            invert_damping(bad, 100.0, params)
        assert caught.value.parameter == "target_damping_nms_rad"
    with pytest.raises(ParameterError) as caught:
        invert_damping(1e-4, float("inf"), params)
    assert caught.value.parameter == "omega_rad_s"
