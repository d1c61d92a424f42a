"""Suggested parameters (issue's item 4 of Appendix II's use): the laws fitted to the optimal
swing regenerate ≥ 10 % more than the baseline laws on the reference gait, with the peak flexion
within ±3° of the baseline's; the terminal velocity criterion against the dissertation's own goal."""

from __future__ import annotations

import math

import pytest

from regenlab_core.optimal.suggest import SPEEDS_M_S, suggest_parameters
from regenlab_core.optimal.swing import TERMINAL_EXTENSION_SPEED_RAD_S
from regenlab_schema import ControllerParams

FITTED = ("flexion_gamma0_nms_rad", "flexion_gamma1_nms_rad_per_m_s", "extension_delta_m_nms_rad_per_m_s",
          "extension_delta0_rad", "extension_delta1_rad_per_m_s")


@pytest.fixture(scope="module")
def suggestion() -> dict:
    return suggest_parameters()


def _row(suggestion: dict, speed: float) -> dict:
    return next(row for row in suggestion["per_speed"] if row["walking_speed_m_s"] == speed)


def test_the_suggestion_is_a_valid_parameter_set_that_changes_only_the_swing_laws(suggestion: dict) -> None:
    suggested = ControllerParams(**suggestion["parameters"])
    default = ControllerParams()
    changed = {name for name in ControllerParams.model_fields if getattr(suggested, name) != getattr(default, name)}
    assert changed and changed <= set(FITTED)


@pytest.mark.parametrize("speed", SPEEDS_M_S)
def test_the_suggestion_regenerates_at_least_10_percent_more_with_the_same_peak(suggestion: dict, speed: float) -> None:
    row = _row(suggestion, speed)
    baseline, suggested = row["baseline"], row["suggested"]
    assert -suggested["swing_electrical_j"] >= 1.10 * -baseline["swing_electrical_j"]
    assert abs(math.degrees(suggested["peak_flexion_rad"] - baseline["peak_flexion_rad"])) <= 3.0
    assert abs(math.degrees(suggested["terminal_knee_angle_rad"])) <= 5.0  # still reaches full extension
    # and no more than the optimum it was fitted to
    optimal_j = -sum(phase["electrical_j"] for phase in row["optimal"].values())
    assert -suggested["swing_electrical_j"] <= optimal_j + 0.05


@pytest.mark.parametrize("speed", SPEEDS_M_S)
def test_the_impact_is_within_20_deg_s_of_the_optimums_goal(suggestion: dict, speed: float) -> None:
    """Section 5.3.3's terminal velocity goal, 80 °/s, is what the optimum is asked for."""
    terminal = _row(suggestion, speed)["suggested"]["terminal_knee_velocity_rad_s"]
    assert abs(math.degrees(-terminal - TERMINAL_EXTENSION_SPEED_RAD_S)) <= 20.0


SOFTER_THAN_BASELINE = pytest.mark.xfail(strict=True, reason=(
    "the baseline laws impact at 120-132 °/s at 1.0-1.2 m/s, the optimum is asked for 80 °/s (section 5.3.3); "
    "a suggestion fitted to it lands at 71-73 °/s, 48-61 °/s softer than the baseline"))


@pytest.mark.parametrize("speed", [pytest.param(speed, marks=() if speed < 1.0 else SOFTER_THAN_BASELINE)
                                   for speed in SPEEDS_M_S])
def test_the_impact_is_within_20_deg_s_of_the_baselines(suggestion: dict, speed: float) -> None:
    row = _row(suggestion, speed)
    difference = row["suggested"]["terminal_knee_velocity_rad_s"] - row["baseline"]["terminal_knee_velocity_rad_s"]
    assert abs(math.degrees(difference)) <= 20.0


def test_a_suggestion_from_a_trials_own_strides_beats_the_baseline_on_them() -> None:
    from regenlab_core.analysis import analyze
    from regenlab_core.optimal.suggest import suggest_for_strides
    from regenlab_core.predict import prediction_basis
    from regenlab_core.synthetic import TrialSpec, generate_trial

    samples = generate_trial(TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=3, configurations=("baseline",),
                                       seed=3)).samples
    strides = [stride.to_dict() for stride in analyze(samples).strides]
    assert len(strides) == 9
    columns = {"t_s": samples.t_s, **{k: v for k, v in samples.signals.items() if v.dtype != object}}
    calls: list[tuple[int, int]] = []
    result = suggest_for_strides(prediction_basis(columns, strides, samples.device),
                                 progress=lambda done, total: calls.append((done, total)))
    assert result["strides_used"] == 9 and result["strides_failed"] == []
    assert calls == [(k, 9) for k in range(1, 10)]
    suggested, baseline = result["predicted"]["suggested"], result["predicted"]["baseline"]
    assert -suggested["mean_electrical_j"] >= 1.10 * -baseline["mean_electrical_j"]
    assert abs(math.degrees(suggested["mean_peak_flexion_rad"] - baseline["mean_peak_flexion_rad"])) <= 3.0
    assert suggested["n_saturated_strides"] == 0
