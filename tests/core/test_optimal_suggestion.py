"""A suggestion as the service and `regenlab suggest` run it (`optimal.suggestion`): the fit within
the clinical ranges changes only the swing laws and, on the reference gait and on a trial's own
strides, regenerates ≥ 10 % more than the baseline laws (no more than the optimum it was fitted
to) with the peak flexion within ±3° of the baseline's and the knee still reaching full extension,
and no less than clamping the unconstrained fit would; every suggested value is inside its
clinical range; the terminal velocity against the optimum's goal and against the baseline's; a
case whose shooting does not converge is named with its residual and left out of the fit;
progress names every phase solved, in order."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from regenlab_core.errors import ParameterError
from regenlab_core.optimal.suggest import fit_laws, reference_swing_figures
from regenlab_core.optimal.suggest import FITTED_FIELDS, clamped_to_clinical
from regenlab_core.optimal.suggestion import SOLVING_SHARE_PERCENT, recorded_cases, reference_cases, suggestion_record
from regenlab_core.optimal.swing import TERMINAL_EXTENSION_SPEED_RAD_S, solve_swing_phase
from regenlab_schema import ControllerParams, DeviceProfile
from regenlab_schema.control import clinical_range

SPEEDS_M_S = (0.8, 1.0, 1.2)


@pytest.fixture(scope="module")
def reported() -> list[tuple[float, str]]:
    return []


@pytest.fixture(scope="module")
def record(reported: list[tuple[float, str]]) -> dict:
    return suggestion_record(reference_cases(SPEEDS_M_S), DeviceProfile(), ControllerParams(),
                             progress=lambda percent, message: reported.append((percent, message)))


def test_every_suggested_value_is_inside_its_clinical_range_and_the_fit_outside_is_named(record: dict) -> None:
    suggested = ControllerParams(**record["parameters"]["suggested"])
    for name in ControllerParams.model_fields:
        assert getattr(suggested, name) in clinical_range(name), name
    named = {item["name"] for item in record["constrained"]}
    fitted = ControllerParams(**record["parameters"]["fitted"])
    assert named == {name for name in ControllerParams.model_fields if getattr(fitted, name) not in clinical_range(name)}
    assert named == {"extension_delta0_rad", "extension_delta1_rad_per_m_s"}  # (5.9)'s onset, as on the reference gait


@pytest.mark.parametrize("speed", SPEEDS_M_S)
def test_the_suggestion_regenerates_10_percent_more_than_the_baseline_with_its_peak(record: dict, speed: float) -> None:
    row = next(row for row in record["figures"] if row["walking_speed_m_s"] == speed)
    baseline, suggested = row["baseline"], row["suggested"]
    assert -suggested["swing_electrical_j"] >= 1.10 * -baseline["swing_electrical_j"]
    assert abs(math.degrees(suggested["peak_flexion_rad"] - baseline["peak_flexion_rad"])) <= 3.0
    assert suggested["swing_electrical_j"] == pytest.approx(
        suggested["swing_flexion_electrical_j"] + suggested["swing_extension_electrical_j"], rel=1e-12)


def test_the_suggestion_changes_only_the_swing_laws(record: dict) -> None:
    suggested, current = ControllerParams(**record["parameters"]["suggested"]), ControllerParams()
    changed = {name for name in ControllerParams.model_fields if getattr(suggested, name) != getattr(current, name)}
    assert changed and changed <= set(FITTED_FIELDS)


@pytest.mark.parametrize("speed", SPEEDS_M_S)
def test_the_suggestion_reaches_full_extension_and_regenerates_no_more_than_its_optimum(record: dict,
                                                                                        speed: float) -> None:
    suggested = ControllerParams(**record["parameters"]["suggested"])
    figures = reference_swing_figures(speed, "optimized_swing", DeviceProfile(), suggested)
    assert abs(math.degrees(figures["terminal_knee_angle_rad"])) <= 5.0
    optimum = next(case for case in record["optima"] if case["case"] == f"{speed:g} m/s")
    optimal_j = -sum(phase["energy_j"] for phase in optimum["phases"])
    assert -figures["swing_electrical_j"] <= optimal_j + 0.05


def _terminal_deg_s(record: dict, speed: float, laws: str) -> float:
    row = next(row for row in record["figures"] if row["walking_speed_m_s"] == speed)
    return -math.degrees(row[laws]["terminal_knee_velocity_rad_s"])


TERMINAL_VELOCITY = ("the fit within the clinical ranges lands at 134 / 84 / 71 °/s at 0.8 / 1.0 / 1.2 m/s; the "
                     "baseline laws impact at 117 / 120 / 132 °/s and the optimum is asked for 80 °/s (section 5.3.3). "
                     "No set within the ranges meets ±20 °/s of either at every speed (README, Optimal regeneration)")


@pytest.mark.parametrize("speed", [pytest.param(0.8, marks=pytest.mark.xfail(strict=True, reason=TERMINAL_VELOCITY)),
                                   1.0, 1.2])
def test_the_impact_is_within_20_deg_s_of_the_optimums_goal(record: dict, speed: float) -> None:
    goal = math.degrees(TERMINAL_EXTENSION_SPEED_RAD_S)
    assert abs(_terminal_deg_s(record, speed, "suggested") - goal) <= 20.0


@pytest.mark.parametrize("speed", [0.8, *(pytest.param(speed, marks=pytest.mark.xfail(strict=True, reason=TERMINAL_VELOCITY))
                                          for speed in (1.0, 1.2))])
def test_the_impact_is_within_20_deg_s_of_the_baselines(record: dict, speed: float) -> None:
    assert abs(_terminal_deg_s(record, speed, "suggested") - _terminal_deg_s(record, speed, "baseline")) <= 20.0


def test_a_suggestion_from_a_trials_own_strides_beats_the_baseline_on_them() -> None:
    from regenlab_core.analysis import analyze
    from regenlab_core.predict import prediction_basis
    from regenlab_core.synthetic import TrialSpec, generate_trial

    samples = generate_trial(TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=3, configurations=("baseline",),
                                       seed=3)).samples
    strides = [stride.to_dict() for stride in analyze(samples).strides]
    assert len(strides) == 9
    columns = {"t_s": samples.t_s, **{k: v for k, v in samples.signals.items() if v.dtype != object}}
    basis = prediction_basis(columns, strides, samples.device)
    cases, refused = recorded_cases(basis, "walk")
    result = suggestion_record(cases, samples.device, ControllerParams(), basis=basis, refused=refused)
    assert result["source"] == "trials" and result["cases_solved"] == 9 and result["cases_failed"] == []
    (row,) = result["figures"]
    assert row["n_strides"] == 9
    suggested, baseline = row["suggested"], row["baseline"]
    assert -suggested["swing_electrical_j"] >= 1.10 * -baseline["swing_electrical_j"]
    assert abs(math.degrees(suggested["peak_flexion_rad"] - baseline["peak_flexion_rad"])) <= 3.0


def test_the_fit_within_the_ranges_beats_clamping_the_unconstrained_fit(record: dict) -> None:
    clamped = clamped_to_clinical(ControllerParams(**record["parameters"]["fitted"]))
    suggested = ControllerParams(**record["parameters"]["suggested"])
    for speed in SPEEDS_M_S:
        ours = reference_swing_figures(speed, "optimized_swing", DeviceProfile(), suggested)["swing_electrical_j"]
        theirs = reference_swing_figures(speed, "optimized_swing", DeviceProfile(), clamped)["swing_electrical_j"]
        assert ours < theirs  # more regenerated (negative energy)


def test_progress_names_each_phase_solved_in_order_with_its_residual(record: dict,
                                                                     reported: list[tuple[float, str]]) -> None:
    solving = [(percent, message) for percent, message in reported if "shooting residual" in message]
    assert [message.split(":")[0] for _, message in solving] == [
        f"swing {phase} of {speed:g} m/s ({k} of 6)"
        for k, (speed, phase) in enumerate(((s, p) for s in SPEEDS_M_S for p in ("flexion", "extension")), start=1)]
    assert [percent for percent, _ in solving] == pytest.approx([SOLVING_SHARE_PERCENT * k / 6 for k in range(1, 7)])
    residuals = [float(message.rsplit(" ", 1)[1]) for _, message in solving]
    traced = [phase["boundary_error"] for case in record["optima"] for phase in case["phases"]]
    assert residuals == pytest.approx(traced, rel=0.05) and max(residuals) <= 1e-4


def test_a_case_that_does_not_converge_is_named_and_left_out_of_the_fit() -> None:
    cases = reference_cases(SPEEDS_M_S)
    thigh = cases[1].extension.thigh_angle_rad.copy()
    thigh[len(thigh) // 2] = np.nan  # the integration cannot meet (5.29): its residual is not a number
    cases[1] = dataclasses.replace(cases[1], extension=dataclasses.replace(cases[1].extension, thigh_angle_rad=thigh))
    record = suggestion_record(cases, DeviceProfile(), ControllerParams())
    assert record["cases_solved"] == 2
    [failed] = record["cases_failed"]
    assert failed["case"] == "1 m/s" and failed["phase"] == "swing_extension"
    assert "sum of squared errors inf" in failed["error"] and failed["boundary_error"] is None
    kept = [(solve_swing_phase(case.flexion), solve_swing_phase(case.extension)) for case in (cases[0], cases[2])]
    assert record["parameters"]["fitted"] == fit_laws(kept, DeviceProfile(), ControllerParams()).model_dump()
    assert [row["case"] for row in record["figures"]] == ["0.8 m/s", "1.2 m/s"]


def test_nothing_to_solve_or_nothing_converged_is_an_error_naming_the_cases() -> None:
    with pytest.raises(ParameterError, match="nothing to solve") as empty:
        suggestion_record([], DeviceProfile(), ControllerParams())
    assert empty.value.parameter == "cases"
    [case] = reference_cases([1.0])
    thigh = case.flexion.thigh_angle_rad.copy()
    thigh[3] = np.nan
    broken = dataclasses.replace(case, flexion=dataclasses.replace(case.flexion, thigh_angle_rad=thigh))
    with pytest.raises(ParameterError, match="no case's optimal swing converged"):
        suggestion_record([broken], DeviceProfile(), ControllerParams())
