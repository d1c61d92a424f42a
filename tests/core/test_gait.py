"""Gait events, phases and stride flags on analytic trials (tests/core/signals.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.gait import GaitParams, detect_events, segment_strides
from regenlab_schema import ControllerParams
from regenlab_core.strides import controller_labels, walking_speeds
from regenlab_schema import DeviceProfile
from signals import (
    LEAD_S,
    PEAK_FRACTION,
    SHANK_STANCE_RAD_S,
    SHANK_SWING_RAD_S,
    TOE_OFF_FRACTION,
    gait_trial,
    replace_signal,
    standing_trial,
)

FS = 500.0
DT = 1.0 / FS
DURATIONS = [1.1, 1.0, 1.2, 0.95, 1.15, 1.05]


def _near(detected: np.ndarray, truth: np.ndarray, samples: float = 1.0) -> None:
    assert detected.shape == truth.shape
    np.testing.assert_array_less(np.abs(detected - truth), samples * DT + 1e-9)


def test_events_of_a_clean_trial_lie_within_one_sample_of_the_f0_crossings() -> None:
    samples, truth = gait_trial(DURATIONS)
    events = detect_events(samples.t_s, samples["axial_force_n"], GaitParams())
    _near(events.heel_strike_s, truth.heel_f0_s)
    _near(events.toe_off_s, truth.toe_off_f0_s)
    seg = segment_strides(samples)
    assert len(seg) == len(DURATIONS)
    assert all(flags == () for flags in seg.flags)


def test_phase_boundaries_follow_the_knee_trajectory() -> None:
    samples, truth = gait_trial(DURATIONS)
    seg = segment_strides(samples)
    t = samples.t_s
    _near(t[seg.onset_idx], truth.stance_flexion_3deg_s)
    _near(t[seg.peak_idx], truth.peak_s)
    _near(t[seg.end_idx], truth.heel_f0_s[1:])
    assert np.all(seg.start_idx <= seg.onset_idx)
    assert np.all(seg.onset_idx <= seg.toe_off_idx)
    assert np.all(seg.toe_off_idx <= seg.peak_idx)
    assert np.all(seg.peak_idx <= seg.end_idx)
    np.testing.assert_array_equal(seg.start_idx[1:], seg.end_idx[:-1])


def test_logged_gait_phase_sets_the_stance_flexion_onset() -> None:
    delay_s = 0.05
    samples, truth = gait_trial(DURATIONS, gait_phase_delay_s=delay_s)
    seg = segment_strides(samples)
    _near(samples.t_s[seg.onset_idx], truth.onset_s + delay_s)


def test_stance_flexion_falls_back_to_toe_off_without_a_threshold_crossing() -> None:
    samples, _ = gait_trial(DURATIONS)
    # the knee only starts flexing once the foot is off the ground
    theta = np.where(samples["axial_force_n"] > 0, 0.0, samples["knee_angle_rad"])
    samples = replace_signal(samples, "knee_angle_rad", theta)
    seg = segment_strides(samples)
    np.testing.assert_array_equal(seg.onset_idx, seg.toe_off_idx)


def test_gaussian_noise_and_spikes_in_the_load_create_no_extra_strides() -> None:
    samples, truth = gait_trial(DURATIONS)
    rng = np.random.default_rng(7)
    force = samples["axial_force_n"] + 8.0 * rng.standard_normal(len(samples))
    t = samples.t_s
    swing = np.flatnonzero(samples["axial_force_n"] == 0.0)
    stance = np.flatnonzero(samples["axial_force_n"] > 400.0)
    force[rng.choice(swing[swing > 10], 12, replace=False)] = 650.0  # single-sample spikes in swing
    force[rng.choice(stance, 12, replace=False)] = 0.0  # single-sample dropouts in stance
    burst = int(np.searchsorted(t, truth.toe_off_f0_s[2] + 0.2))
    force[burst : burst + 6] = 500.0  # a 12 ms contact: shorter than min_contact_s
    gap = int(np.searchsorted(t, truth.heel_f0_s[3] + 0.2))
    force[gap : gap + 8] = 0.0  # a 16 ms lift-off: shorter than min_liftoff_s
    noisy = replace_signal(samples, "axial_force_n", force)
    events = detect_events(t, force, GaitParams())
    _near(events.heel_strike_s, truth.heel_f0_s)
    _near(events.toe_off_s, truth.toe_off_f0_s)
    assert len(segment_strides(noisy)) == len(DURATIONS)


def test_standing_still_gives_no_strides_and_a_warning() -> None:
    seg = segment_strides(standing_trial())
    assert len(seg) == 0
    assert seg.events.heel_strike_idx.size == 0
    assert any("never dropped below" in w for w in seg.warnings)


def test_no_ground_contact_gives_no_strides_and_a_warning() -> None:
    samples = replace_signal(standing_trial(), "axial_force_n", np.zeros(2500))
    seg = segment_strides(samples)
    assert len(seg) == 0
    assert any("never reached" in w for w in seg.warnings)


def test_partial_strides_at_both_ends_are_dropped_and_reported() -> None:
    samples, truth = gait_trial(DURATIONS)
    seg = segment_strides(samples)
    t_first = samples.t_s[seg.start_idx[0]]
    assert abs(t_first - truth.heel_f0_s[0]) <= DT
    assert f"dropped partial stride at start: 0.00-{t_first:.2f} s" in seg.warnings
    t_last = samples.t_s[seg.end_idx[-1]]
    assert f"dropped partial stride at end: {t_last:.2f}-{samples.t_s[-1]:.2f} s" in seg.warnings
    assert t_first == pytest.approx(LEAD_S, abs=2 * DT)


def test_short_and_long_strides_are_flagged() -> None:
    samples, _ = gait_trial([1.1, 0.5, 1.1, 2.8, 1.1])
    seg = segment_strides(samples)
    assert [flags for flags in seg.flags] == [(), ("short",), (), ("long",), ()]


def _with_bump(samples, stride: int, fraction: float, height_rad: float, width_s: float):
    """Add a Gaussian re-flexion to the knee angle (and its exact derivative to the velocity)."""
    seg = segment_strides(samples)
    t = samples.t_s
    t0 = t[seg.start_idx[stride]] + fraction * (t[seg.end_idx[stride]] - t[seg.start_idx[stride]])
    bump = height_rad * np.exp(-(((t - t0) / width_s) ** 2))
    samples = replace_signal(samples, "knee_angle_rad", samples["knee_angle_rad"] + bump)
    return replace_signal(samples, "knee_velocity_rad_s", samples["knee_velocity_rad_s"] - 2 * (t - t0) / width_s**2 * bump)


def test_a_re_flexion_in_swing_extension_is_a_stumble() -> None:
    samples, truth = gait_trial(DURATIONS)
    samples = _with_bump(samples, 2, 0.9, math.radians(20.0), 0.02)  # re-flexes by about 11 deg
    seg = segment_strides(samples)
    assert len(seg) == len(DURATIONS)
    assert seg.flags[2] == ("stumble",)
    assert all(flags == () for j, flags in enumerate(seg.flags) if j != 2)
    _near(samples.t_s[seg.peak_idx], truth.peak_s)


def test_a_small_wobble_is_not_a_stumble() -> None:
    samples, _ = gait_trial(DURATIONS)
    samples = _with_bump(samples, 2, 0.9, math.radians(10.0), 0.02)  # re-flexes by about 3 deg
    seg = segment_strides(samples)
    velocity = samples["knee_velocity_rad_s"][seg.peak_idx[2] + 5 : seg.end_idx[2]]
    assert velocity.max() > 0  # the knee velocity does reverse
    assert seg.flags[2] == ()


def test_a_swing_without_a_velocity_zero_crossing_has_no_peak() -> None:
    samples, _ = gait_trial(DURATIONS)
    seg = segment_strides(samples)
    velocity = samples["knee_velocity_rad_s"].copy()
    velocity[seg.onset_idx[1] - 5 : seg.end_idx[1]] = -0.5
    seg = segment_strides(replace_signal(samples, "knee_velocity_rad_s", velocity))
    assert "no_peak" in seg.flags[1]
    t = samples.t_s
    # the fallback peak is the largest knee angle of the swing
    assert t[seg.peak_idx[1]] == pytest.approx(t[seg.start_idx[1]] + PEAK_FRACTION * DURATIONS[1], abs=DT)


def test_walking_speed_is_the_scaled_mean_stance_shank_velocity() -> None:
    device = DeviceProfile(walking_speed_scale_m_per_rad=0.9)
    samples, _ = gait_trial(DURATIONS, device=device)
    speeds = walking_speeds(samples, segment_strides(samples))
    np.testing.assert_allclose(speeds, 0.9 * SHANK_STANCE_RAD_S, rtol=1e-12)


def test_walking_speed_uses_the_whole_stance_when_stance_support_is_empty() -> None:
    # stance flexion logged from heel strike on: stance support has zero length
    samples, _ = gait_trial(DURATIONS, gait_phase_delay_s=-0.6)
    seg = segment_strides(samples)
    np.testing.assert_array_equal(seg.onset_idx, seg.start_idx)
    # the toe-off sample may already hold the swing velocity: at most one trapezoid is off
    stance_s = samples.t_s[seg.toe_off_idx] - samples.t_s[seg.start_idx]
    tolerance = 0.5 * DT * (SHANK_STANCE_RAD_S + SHANK_SWING_RAD_S) / stance_s
    np.testing.assert_array_less(np.abs(np.array(walking_speeds(samples, seg)) - SHANK_STANCE_RAD_S), tolerance + 1e-12)


def test_a_logged_walking_speed_is_averaged_over_the_stride() -> None:
    samples, _ = gait_trial(DURATIONS)
    speed = 1.0 + 0.1 * np.sin(2 * math.pi * samples.t_s / 0.37)
    samples = replace_signal(samples, "walking_speed_m_s", speed)
    seg = segment_strides(samples)
    t = samples.t_s
    a, b = t[seg.start_idx], t[seg.end_idx]
    closed_form = 1.0 + 0.1 * 0.37 / (2 * math.pi) * (np.cos(2 * math.pi * a / 0.37) - np.cos(2 * math.pi * b / 0.37)) / (b - a)
    np.testing.assert_allclose(walking_speeds(samples, seg), closed_form, rtol=1e-5)


def test_controller_label_is_the_most_common_value_of_the_stride() -> None:
    labels = ["baseline", "baseline", "optimized_swing", "optimized_swing", "baseline", "optimized_swing"]
    samples, _ = gait_trial(DURATIONS, controllers=labels)
    seg = segment_strides(samples)
    assert controller_labels(samples, seg) == labels
    column = samples["controller"].copy()
    column[seg.start_idx[0] : seg.start_idx[0] + 100] = None
    assert controller_labels(replace_signal(samples, "controller", column), seg)[0] == "baseline"
    bare, _ = gait_trial(DURATIONS)
    assert controller_labels(bare, segment_strides(bare)) == ["unknown"] * len(DURATIONS)


def test_swing_lasts_from_toe_off_to_heel_strike() -> None:
    samples, truth = gait_trial(DURATIONS)
    seg = segment_strides(samples)
    t = samples.t_s
    swing = t[seg.end_idx] - t[seg.toe_off_idx]
    np.testing.assert_allclose(swing, truth.heel_f0_s[1:] - truth.toe_off_f0_s, atol=2 * DT)
    assert np.all(swing < (1 - TOE_OFF_FRACTION) * np.array(DURATIONS) + 2 * DT)


@pytest.mark.parametrize("name", ["min_contact_s", "speed_bin_width_m_s"])
def test_gait_params_reject_non_positive_values(name: str) -> None:
    with pytest.raises(ParameterError) as error:
        GaitParams(**{name: 0.0})
    assert error.value.parameter == name


def test_the_contact_threshold_is_the_controllers_f0() -> None:
    assert GaitParams().contact_threshold_n == ControllerParams().axial_force_f0_n == 20.0
    assert GaitParams(controller=ControllerParams(axial_force_f0_n=35.0)).contact_threshold_n == 35.0
    with pytest.raises(ParameterError) as error:
        GaitParams(controller=ControllerParams(axial_force_f0_n=0.0))
    assert error.value.parameter == "axial_force_f0_n"
