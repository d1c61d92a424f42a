"""PI current feedback (3.20)–(3.21) with back-calculation anti-windup, and the three
controller configurations of section 3.3.2 on the Fig 3.10 square wave (1 %→75 % of the
maximum damping at 3ω_D/8)."""

from __future__ import annotations

import numpy as np
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.pwm.averaged import Regime, damping, operating_points
from regenlab_core.pwm.feedback import (
    FEEDBACK_RATE_HZ,
    FEEDFORWARD_RATE_HZ,
    EdgeMetrics,
    PiCurrentController,
    PiGains,
    TrackingTrace,
    default_pi_gains,
    desired_current_a,
    edge_metrics,
    simulate_tracking,
    square_wave_damping,
)
from regenlab_core.pwm.inversion import reference_inverse
from regenlab_schema import PWM_DRIVE_PRESETS, PwmDriveParams

IDS = list(PWM_DRIVE_PRESETS)
OMEGA_RAD_S = 3 * 700.0 / 8  # 3ω_D/8, Fig 3.10
DISSERTATION_REL_TOL = 1e-3  # the Newton tolerance of section 3.3.2.1
PERIOD_S = 2.0  # 1 s plateaus: long enough for the PI to settle in the discontinuous regime
DURATION_S = 4.0
T_S = 1.0 / FEEDBACK_RATE_HZ


def _reference(params: PwmDriveParams) -> np.ndarray:
    t_s = np.arange(int(round(DURATION_S * FEEDBACK_RATE_HZ))) * T_S
    return square_wave_damping(t_s, OMEGA_RAD_S, params, period_s=PERIOD_S)


def _run(params: PwmDriveParams, mode: str, **kwargs: object) -> TrackingTrace:
    return simulate_tracking(params, mode, duration_s=DURATION_S, omega_rad_s=OMEGA_RAD_S,
                             reference=_reference(params), **kwargs)


@pytest.fixture(scope="module", params=IDS)
def runs(request: pytest.FixtureRequest) -> dict[str, list[EdgeMetrics]]:
    params = PWM_DRIVE_PRESETS[request.param]
    return {mode: edge_metrics(_run(params, mode)) for mode in ("feedforward", "feedback", "combined")}


def _by_direction(metrics: list[EdgeMetrics], rising: bool) -> list[EdgeMetrics]:
    return [edge for edge in metrics if edge.rising == rising]


def test_desired_current_is_equation_3_20() -> None:
    k = 0.0105
    z = np.array([1e-4, -2e-4, 3e-5])
    omega = np.array([300.0, -150.0, -20.0])
    np.testing.assert_allclose(desired_current_a(z, omega, k), np.abs(z * omega / k), rtol=1e-15)
    assert np.all(desired_current_a(z, omega, k) >= 0.0)


@pytest.mark.parametrize("name", IDS)
def test_square_wave_levels_sit_in_the_two_regimes(name: str) -> None:
    # the premise of Fig 3.10: 1 % of the maximum is discontinuous, 75 % continuous at 3ω_D/8
    params = PWM_DRIVE_PRESETS[name]
    z_max = damping(1.0, OMEGA_RAD_S, params)
    duties = reference_inverse(np.array([0.01, 0.75]) * z_max, OMEGA_RAD_S, params)
    regimes = operating_points(duties, OMEGA_RAD_S, params).regime
    assert list(regimes) == [Regime.DISCONTINUOUS, Regime.CONTINUOUS]
    levels = np.unique(_reference(params))
    np.testing.assert_allclose(levels, np.array([0.01, 0.75]) * z_max, rtol=1e-15)


def test_feedforward_alone_has_no_steady_error_on_the_nominal_model(runs: dict[str, list[EdgeMetrics]]) -> None:
    for edge in runs["feedforward"]:
        assert edge.steady_state_rel_error <= DISSERTATION_REL_TOL
        # the response needs one feedforward period and a few plant lags λ_P ≪ T_s at most
        assert edge.rise_time_s <= 1.0 / FEEDFORWARD_RATE_HZ + 3 * T_S


def test_feedback_alone_reaches_the_setpoint_but_slowly_in_the_discontinuous_regime(
    runs: dict[str, list[EdgeMetrics]],
) -> None:
    feedback, feedforward = runs["feedback"], runs["feedforward"]
    for edge in feedback:
        assert edge.steady_state_rel_error <= DISSERTATION_REL_TOL
    into_discontinuous = _by_direction(feedback, rising=False)
    into_continuous = _by_direction(feedback, rising=True)
    slowest_continuous = max(edge.settle_time_s for edge in into_continuous)
    assert all(edge.settle_time_s > 10 * slowest_continuous for edge in into_discontinuous)
    slowest_feedforward = max(edge.settle_time_s for edge in feedforward)
    assert all(edge.settle_time_s > 10 * slowest_feedforward for edge in into_discontinuous)


def test_combined_is_as_fast_as_feedforward_and_as_accurate_as_feedback(runs: dict[str, list[EdgeMetrics]]) -> None:
    for combined, feedforward, feedback in zip(runs["combined"], runs["feedforward"], runs["feedback"]):
        assert combined.rise_time_s <= feedforward.rise_time_s
        assert combined.rise_time_s < feedback.rise_time_s
        assert combined.steady_state_rel_error <= max(feedback.steady_state_rel_error, DISSERTATION_REL_TOL)
        assert combined.settle_time_s <= feedback.settle_time_s


@pytest.mark.parametrize("name", IDS)
def test_feedback_removes_the_feedforward_error_under_model_error(name: str) -> None:
    # section 3.3.2: parameter errors leave the feedforward with a steady error; PI removes it
    params = PWM_DRIVE_PRESETS[name]
    plant = params.model_copy(update={"winding_resistance_ohm": 1.2 * params.winding_resistance_ohm})
    feedforward = edge_metrics(_run(params, "feedforward", plant_params=plant))
    combined = edge_metrics(_run(params, "combined", plant_params=plant))
    assert max(edge.steady_state_rel_error for edge in _by_direction(feedforward, rising=True)) > 0.05
    assert max(edge.steady_state_rel_error for edge in combined) <= DISSERTATION_REL_TOL


@pytest.mark.parametrize("name", IDS)
def test_shaped_setpoint_makes_combined_settle_like_feedforward(name: str) -> None:
    params = PWM_DRIVE_PRESETS[name]
    feedforward = edge_metrics(_run(params, "feedforward"))
    shaped = edge_metrics(_run(params, "combined", shaped_setpoint=True))
    for fast, both in zip(feedforward, shaped):
        assert both.settle_time_s <= fast.settle_time_s + T_S
        assert both.steady_state_rel_error <= DISSERTATION_REL_TOL


@pytest.mark.parametrize("name", IDS)
def test_table_feedforward_with_feedback_tracks(name: str) -> None:
    params = PWM_DRIVE_PRESETS[name]
    trace = _run(params, "combined", feedforward="table")
    assert max(edge.steady_state_rel_error for edge in edge_metrics(trace)) <= DISSERTATION_REL_TOL


@pytest.mark.parametrize("name", IDS)
def test_duty_stays_saturated_within_bounds(name: str) -> None:
    trace = simulate_tracking(PWM_DRIVE_PRESETS[name], "combined", duration_s=0.2)
    assert np.all((trace.u >= 0.0) & (trace.u <= 1.0))
    assert trace.t_s.size == round(0.2 * FEEDBACK_RATE_HZ)
    # default reference: the Fig 3.10 square wave, starting at its 1 % level
    assert trace.reference_damping_nms_rad[0] == pytest.approx(0.01 * damping(1.0, OMEGA_RAD_S, PWM_DRIVE_PRESETS[name]))


def _saturate_then_reverse(controller: PiCurrentController, u_feedforward: float) -> tuple[list[float], float]:
    """Long saturation with a positive error (unreachable setpoint), then the error flips sign."""
    held = [controller.step(50.0, 1.0, u_feedforward) for _ in range(2000)]
    return held, controller.step(5.0, 6.0, u_feedforward)


@pytest.mark.parametrize("u_feedforward", [0.0, 0.4])
def test_back_calculation_leaves_saturation_in_one_step(u_feedforward: float) -> None:
    gains = default_pi_gains(PWM_DRIVE_PRESETS["table3.2"])
    controller = PiCurrentController(gains)
    held, after = _saturate_then_reverse(controller, u_feedforward)
    assert all(duty == 1.0 for duty in held[100:])
    assert after < 1.0
    # back-calculation: after the reset, u_FF + k_p·e + k_i·e_INT sits exactly on the limit
    error = 50.0 - 1.0
    again = PiCurrentController(gains)
    for _ in range(2000):
        again.step(50.0, 1.0, u_feedforward)
    total = u_feedforward + gains.kp_per_a * error + gains.ki_per_a_s * again.integral_a_s
    assert total == pytest.approx(1.0, abs=1e-12)


def test_without_anti_windup_the_output_stays_saturated() -> None:
    gains = default_pi_gains(PWM_DRIVE_PRESETS["table3.2"])
    controller = PiCurrentController(gains, anti_windup=False)
    _saturate_then_reverse(controller, 0.0)
    stuck = [controller.step(5.0, 6.0) for _ in range(100)]  # windup: a long way back
    assert all(duty == 1.0 for duty in stuck)


def test_saturation_at_zero_also_unwinds_in_one_step() -> None:
    gains = default_pi_gains(PWM_DRIVE_PRESETS["table4.1"])
    controller = PiCurrentController(gains)
    held = [controller.step(0.0, 3.0, 0.2) for _ in range(2000)]
    assert all(duty == 0.0 for duty in held[100:])
    assert controller.step(1.0, 0.5, 0.2) > 0.0


def test_pi_law_is_equation_3_21_when_unsaturated() -> None:
    gains = PiGains(kp_per_a=0.01, ki_per_a_s=5.0, sample_period_s=T_S)
    controller = PiCurrentController(gains)
    errors = [0.3, 0.2, -0.1, 0.05]
    integral = 0.0
    for error in errors:
        integral += T_S * error
        duty = controller.step(2.0, 2.0 - error, 0.1)
        assert duty == pytest.approx(0.1 + gains.kp_per_a * error + gains.ki_per_a_s * integral, rel=1e-12)


def test_bad_settings_name_the_parameter() -> None:
    params = PWM_DRIVE_PRESETS["table3.2"]
    with pytest.raises(ParameterError) as caught:
        simulate_tracking(params, "sideways")
    assert caught.value.parameter == "mode"
    with pytest.raises(ParameterError) as caught:
        simulate_tracking(params, "combined", feedforward_rate_hz=1e5)
    assert caught.value.parameter == "feedforward_rate_hz"
    with pytest.raises(ParameterError) as caught:
        PiGains(kp_per_a=-1.0, ki_per_a_s=1.0, sample_period_s=T_S)
    assert caught.value.parameter == "kp_per_a"
    with pytest.raises(ParameterError) as caught:
        simulate_tracking(params, "feedback", reference=np.zeros(3))
    assert caught.value.parameter == "reference"
