"""`regenlab_core.comparison` on real analysed trials: the discard-after-switch rule, flagged
strides left out and counted, group statistics equal to numbers computed here from the stride
records, Welch's test and trend lines equal to scipy's, average strides equal to the logged
signals resampled here, and the result is the contract's record."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from scipy import stats as scipy_stats

from regenlab_core import ParameterError
from regenlab_core import drive as drive_model
from regenlab_core.analysis import analyze
from regenlab_core.average_stride import CHANNELS, StrideSignals
from regenlab_core.comparison import compare, compared_fields, trend_fields
from regenlab_core.stride_groups import GroupSpec, TrialStrides
from regenlab_core.summary import speed_bin
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema.comparison import ComparisonRecord
from signals import gait_trial

SPEC = TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=45, switch_every=15, seed=3)
REL = 1e-12


def _trial_strides(samples: Any, trial_id: str) -> TrialStrides:
    records = [stride.to_dict() for stride in analyze(samples).strides]
    numeric = {name: values for name, values in samples.signals.items() if values.dtype != object}
    return TrialStrides(trial_id=trial_id, name=f"{trial_id}.mcap", strides=records,
                        signals=StrideSignals({"t_s": samples.t_s, **numeric}, samples.device.drive))


@pytest.fixture(scope="module")
def generated() -> tuple[Any, TrialStrides]:
    trial = generate_trial(SPEC)
    return trial, _trial_strides(trial.samples, "three")


def _planned_members(controller: str, discard: int) -> tuple[list[int], list[int]]:
    """(included, discarded) stride indices from the generator's plan: the label of stride k at
    each speed is configurations[(k // switch_every) % 3]; a switch is a label change."""
    labels = [SPEC.configurations[(k // SPEC.switch_every) % len(SPEC.configurations)]
              for _speed in SPEC.speeds_m_s for k in range(SPEC.strides_per_speed)]
    switches = [j for j in range(1, len(labels)) if labels[j] != labels[j - 1]]
    discarded = {j for switch in switches for j in range(switch, switch + discard)}
    mine = [j for j, label in enumerate(labels) if label == controller]
    return [j for j in mine if j not in discarded], [j for j in mine if j in discarded]


def _records(trial: TrialStrides, indices: list[int]) -> list[dict[str, Any]]:
    by_index = {record["index"]: record for record in trial.strides}
    return [by_index[j] for j in indices]


def _value(record: dict[str, Any], name: str) -> float:
    phase, _, field = name.rpartition(".")
    value = record["phases"][phase][field] if phase else record[field]
    return math.nan if value is None else value


def test_the_discard_rule_keeps_the_planned_strides(generated: tuple[Any, TrialStrides]) -> None:
    trial, strides = generated
    assert len(strides.strides) == len(trial.truth) == 135
    assert [record["controller"] for record in strides.strides] == [truth.controller for truth in trial.truth]
    for discard in (3, 0, 5):
        result = compare(GroupSpec((strides,), "baseline"), GroupSpec((strides,), "optimized_swing"),
                         discard_after_switch=discard)
        for name, controller in (("a", "baseline"), ("b", "optimized_swing")):
            group = result["groups"][name]
            (members,) = group["definition"]["trials"]
            included, discarded = _planned_members(controller, discard)
            assert (members["included"], members["discarded_after_switch"], members["flagged"]) == (
                included, discarded, [])
            assert (group["n"], group["n_discarded_after_switch"], group["n_selected"]) == (
                len(included), len(discarded), 45)
    three = compare(GroupSpec((strides,), "baseline"), GroupSpec((strides,), "optimized_swing"))
    assert (three["groups"]["a"]["n"], three["groups"]["b"]["n"]) == (39, 36)  # 15 + 12 + 12, and 3 × 12


def test_group_statistics_are_the_means_and_sds_of_the_included_records(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    result = compare(GroupSpec((strides,), "baseline"), GroupSpec((strides,), "optimized_stance_swing"))
    for name, controller in (("a", "baseline"), ("b", "optimized_stance_swing")):
        records = _records(strides, _planned_members(controller, 3)[0])
        group = result["groups"][name]
        assert group["controllers"] == [controller]
        for field in compared_fields():
            values = np.array([_value(record, field) for record in records])
            values = values[np.isfinite(values)]
            stats = group["overall"]["fields"][field]
            assert stats["n"] == values.size
            assert stats["mean"] == pytest.approx(values.mean(), rel=REL, abs=1e-15), field
            assert stats["sd"] == pytest.approx(values.std(ddof=1), rel=1e-9, abs=1e-15), field
        bins: dict[float, list[dict[str, Any]]] = {}
        for record in records:
            bins.setdefault(float(speed_bin(record["walking_speed_m_s"], 0.1)), []).append(record)
        assert [item["speed_bin_m_s"] for item in group["speed_bins"]] == sorted(bins)
        assert {0.8, 1.0, 1.2} <= set(bins)
        for item in group["speed_bins"]:
            in_bin = bins[item["speed_bin_m_s"]]
            energies = np.array([record["electrical_j"] for record in in_bin])
            assert item["n"] == len(in_bin)
            assert item["fields"]["electrical_j"]["mean"] == pytest.approx(energies.mean(), rel=REL)
            if len(in_bin) == 1:  # a bin of one stride: its mean, and no SD or interval
                assert (item["fields"]["electrical_j"]["sd"], item["fields"]["electrical_j"]["ci95"]) == (None, None)
                continue
            interval = scipy_stats.ttest_1samp(energies, 0.0).confidence_interval(0.95)
            assert item["fields"]["electrical_j"]["ci95"] == pytest.approx([interval.low, interval.high], rel=1e-9)


def test_each_speed_bin_names_its_strides_trial_by_trial(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    # a second trial: strides 40–99 (at 0.8, 1.0 and 1.2 m/s), one of them without a speed
    records = [dict(record) for record in strides.strides[40:100]]
    records[12]["walking_speed_m_s"] = None
    part = TrialStrides(trial_id="part", name="part.mcap", strides=records, signals=strides.signals)
    result = compare(GroupSpec((strides, part), "baseline"), GroupSpec((part, strides), "optimized_swing"))
    by_trial = {trial.trial_id: {record["index"]: record for record in trial.strides} for trial in (strides, part)}
    for name in ("a", "b"):
        group = result["groups"][name]
        expected: dict[float, dict[str, list[int]]] = {}
        with_speed: dict[str, list[int]] = {}
        for members in group["definition"]["trials"]:
            for index in members["included"]:
                speed = by_trial[members["trial_id"]][index]["walking_speed_m_s"]
                if speed is None or not math.isfinite(speed):
                    continue
                with_speed.setdefault(members["trial_id"], []).append(index)
                centre = float(speed_bin(speed, 0.1))
                expected.setdefault(centre, {}).setdefault(members["trial_id"], []).append(index)
        order = [members["trial_id"] for members in group["definition"]["trials"]]
        assert order == (["three", "part"] if name == "a" else ["part", "three"])
        got = {item["speed_bin_m_s"]: item["trials"] for item in group["speed_bins"]}
        assert got == {centre: [{"trial_id": trial_id, "included": per_trial[trial_id]}
                                for trial_id in order if trial_id in per_trial]
                       for centre, per_trial in expected.items()}
        assert {0.8, 1.0, 1.2} <= set(got) and any(len(trials) == 2 for trials in got.values())
        for item in group["speed_bins"]:
            assert item["n"] == sum(len(trial["included"]) for trial in item["trials"])
        union: dict[str, list[int]] = {}
        for trials in got.values():
            for trial in trials:
                union.setdefault(trial["trial_id"], []).extend(trial["included"])
        assert {trial_id: sorted(indices) for trial_id, indices in union.items()} == with_speed
    # the stride without a speed is compared but in no bin
    a_part = next(m for m in result["groups"]["a"]["definition"]["trials"] if m["trial_id"] == "part")
    b_part = next(m for m in result["groups"]["b"]["definition"]["trials"] if m["trial_id"] == "part")
    assert records[12]["index"] in a_part["included"] + b_part["included"]
    ComparisonRecord.model_validate(json.loads(json.dumps(result)), strict=True)


def test_differences_are_welchs_test_of_b_against_a(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    result = compare(GroupSpec((strides,), "baseline"), GroupSpec((strides,), "optimized_swing"))
    names = compared_fields()
    a = _records(strides, _planned_members("baseline", 3)[0])
    b = _records(strides, _planned_members("optimized_swing", 3)[0])
    bins = sorted({float(speed_bin(record["walking_speed_m_s"], 0.1)) for record in a + b})
    assert len(result["differences"]) == len(names) * (1 + len(bins))  # all speeds, then each bin of either group
    assert [row["speed_bin_m_s"] for row in result["differences"][:: len(names)]] == [None, *bins]
    assert [row["field"] for row in result["differences"][: len(names)]] == list(names)
    for row in result["differences"][: len(names)]:
        values_a = np.array([_value(record, row["field"]) for record in a])
        values_b = np.array([_value(record, row["field"]) for record in b])
        values_a, values_b = values_a[np.isfinite(values_a)], values_b[np.isfinite(values_b)]
        theirs = scipy_stats.ttest_ind(values_b, values_a, equal_var=False)
        interval = theirs.confidence_interval(0.95)
        assert (row["n_a"], row["n_b"]) == (values_a.size, values_b.size)
        assert row["mean_diff"] == pytest.approx(values_b.mean() - values_a.mean(), rel=1e-9, abs=1e-15)
        if row["welch_p"] is not None:
            assert row["welch_p"] == pytest.approx(theirs.pvalue, rel=1e-9), row["field"]
            assert row["ci95"] == pytest.approx([interval.low, interval.high], rel=1e-9, abs=1e-15), row["field"]
    electrical = next(row for row in result["differences"] if row["field"] == "electrical_j")
    assert electrical["mean_diff"] < 0 and electrical["welch_p"] < 0.05  # optimised swing regenerates more


def test_trend_lines_are_scipys_linregress_of_each_energy_against_speed(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    result = compare(GroupSpec((strides,), "baseline"), GroupSpec((strides,), "optimized_swing"))
    records = _records(strides, _planned_members("baseline", 3)[0])
    speeds = np.array([record["walking_speed_m_s"] for record in records])
    trends = result["groups"]["a"]["trends"]
    assert list(trends) == list(trend_fields()) and len(trends) == 6 + 4 * 4
    for field, trend in trends.items():
        fit = scipy_stats.linregress(speeds, [_value(record, field) for record in records])
        half = scipy_stats.t.ppf(0.975, len(records) - 2) * fit.stderr
        assert trend["n"] == len(records)
        assert trend["slope"] == pytest.approx(fit.slope, rel=1e-9, abs=1e-12), field
        assert trend["slope_ci95"] == pytest.approx([fit.slope - half, fit.slope + half], rel=1e-9, abs=1e-12)
    assert trends["electrical_j"]["slope_ci95"][1] < 0  # faster walking regenerates more (Fig 5.10)


def test_average_strides_are_the_logged_signals_resampled(generated: tuple[Any, TrialStrides]) -> None:
    trial, strides = generated
    samples = trial.samples
    records = _records(strides, _planned_members("baseline", 3)[0])
    starts = np.array([record["t_start_s"] for record in records])[:, None]
    ends = np.array([record["t_end_s"] for record in records])[:, None]
    toe_offs = ends - np.array([record["swing_duration_s"] for record in records])[:, None]
    percent = np.linspace(0.0, 100.0, 101)
    electrical_w = drive_model.motor_electrical_power(samples["knee_angle_rad"], samples["knee_velocity_rad_s"],
                                                      samples["motor_current_a"], samples.device.drive)
    for time_base in ("stride", "toe_off"):
        result = compare(GroupSpec((strides,), "baseline"), GroupSpec((strides,), "optimized_swing"),
                         time_base=time_base)
        averages = result["average_strides"]
        assert averages["stride_percent"] == percent.tolist()
        overall = averages["groups"]["a"]["overall"]
        assert overall["n"] == len(records) and set(overall["channels"]) == set(CHANNELS)
        if time_base == "stride":
            instants = starts + percent / 100.0 * (ends - starts)
            expected_toe_off = np.mean(100.0 * (toe_offs - starts) / (ends - starts))
        else:
            every = [*records, *_records(strides, _planned_members("optimized_swing", 3)[0])]
            expected_toe_off = np.mean([100.0 * (r["duration_s"] - r["swing_duration_s"]) / r["duration_s"]
                                        for r in every])
            share = expected_toe_off / 100.0
            fraction = percent / 100.0
            instants = np.where(fraction <= share, starts + fraction / share * (toe_offs - starts),
                                toe_offs + (fraction - share) / (1 - share) * (ends - toe_offs))
            assert averages["groups"]["b"]["overall"]["toe_off_percent"] == overall["toe_off_percent"]
        assert overall["toe_off_percent"] == pytest.approx(expected_toe_off, rel=REL)
        for channel, values in (("knee_angle_rad", samples["knee_angle_rad"]), ("electrical_power_w", electrical_w),
                                ("commanded_damping_nms_rad", samples["commanded_damping_nms_rad"])):
            resampled = np.interp(instants.ravel(), samples.t_s, values).reshape(instants.shape)
            got = overall["channels"][channel]
            assert got["mean"] == pytest.approx(resampled.mean(axis=0).tolist(), rel=1e-9, abs=1e-12), channel
            assert got["sd"] == pytest.approx(resampled.std(axis=0, ddof=1).tolist(), rel=1e-7, abs=1e-12), channel
    assert max(overall["channels"]["knee_angle_rad"]["mean"]) == pytest.approx(
        np.mean([record["peak_flexion_rad"] for record in records]), rel=0.05)
    bins: dict[float, int] = {}
    for record in records:
        centre = float(speed_bin(record["walking_speed_m_s"], 0.1))
        bins[centre] = bins.get(centre, 0) + 1
    averaged = result["average_strides"]["groups"]["a"]["speed_bins"]
    assert [(item["speed_bin_m_s"], item["n"]) for item in averaged] == sorted(bins.items())


def test_flagged_strides_are_left_out_and_counted_after_the_discard_rule() -> None:
    durations = [1.1, 1.05, 2.8, 1.1, 1.0, 0.5, 1.1, 1.05, 1.1, 1.0]
    labels = ["baseline"] * 4 + ["optimized_swing"] * 6
    samples, _ = gait_trial(durations, controllers=labels)
    trial = _trial_strides(samples, "flagged")
    assert [bool(record["flags"]) for record in trial.strides] == [False, False, True, False, False, True] + [False] * 4
    result = compare(GroupSpec((trial,), "baseline"), GroupSpec((trial,), "optimized_swing"), discard_after_switch=1)
    a, b = result["groups"]["a"], result["groups"]["b"]
    assert a["definition"]["trials"][0] | {"trial_id": None} == {
        "trial_id": None, "name": "flagged.mcap", "included": [0, 1, 3], "discarded_after_switch": [],
        "flagged": [2]}
    assert (a["n_selected"], a["n_flagged"], a["n"], a["excluded_by_flag"]) == (4, 1, 3, {"long": 1})
    # stride 4 opens the switch (discarded); 5 is flagged short
    assert (b["definition"]["trials"][0]["discarded_after_switch"], b["definition"]["trials"][0]["flagged"]) == (
        [4], [5])
    assert (b["n_discarded_after_switch"], b["n_flagged"], b["n"], b["excluded_by_flag"]) == (1, 1, 4, {"short": 1})
    two = compare(GroupSpec((trial,), "baseline"), GroupSpec((trial,), "optimized_swing"), discard_after_switch=2)
    assert two["groups"]["b"]["definition"]["trials"][0]["discarded_after_switch"] == [4, 5]  # the rule comes first
    assert two["groups"]["b"]["n_flagged"] == 0


def test_a_group_of_one_stride_has_n_1_and_no_sd_interval_or_test(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    single = TrialStrides(trial_id="one", name="one.mcap", strides=strides.strides[20:21], signals=strides.signals)
    result = compare(GroupSpec((strides,), "baseline"), GroupSpec((single,)))
    group = result["groups"]["b"]
    assert group["n"] == 1 and group["controllers"] == ["optimized_swing"]
    electrical = group["overall"]["fields"]["electrical_j"]
    assert electrical == {"n": 1, "mean": strides.strides[20]["electrical_j"], "sd": None, "ci95": None}
    assert group["trends"]["electrical_j"] == {"n": 1, "slope": None, "intercept": None, "slope_ci95": None}
    row = next(row for row in result["differences"] if row["field"] == "electrical_j")
    assert (row["n_a"], row["n_b"], row["ci95"], row["welch_p"]) == (39, 1, None, None)
    assert row["mean_diff"] == pytest.approx(strides.strides[20]["electrical_j"] - row["mean_a"], rel=REL)
    average = result["average_strides"]["groups"]["b"]["overall"]
    assert average["n"] == 1 and average["channels"]["knee_angle_rad"]["sd"] is None
    ComparisonRecord.model_validate(json.loads(json.dumps(result)), strict=True)


def test_the_result_is_the_contracts_record(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    result = compare(GroupSpec((strides,), "optimized_swing"), GroupSpec((strides,)), speed_bin_m_s=0.25)
    record = ComparisonRecord.model_validate(json.loads(json.dumps(result)), strict=True)
    assert record.model_dump() == result
    assert list(result)[:3] == ["groups", "differences", "average_strides"]
    assert set(result["differences"][0]) == {"speed_bin_m_s", "field", "mean_a", "mean_b", "mean_diff", "ci95",
                                             "welch_p", "n_a", "n_b"}
    assert result["fields"]["swing_extension.electrical_j"] == {"label": "swing extension electrical energy",
                                                                "symbol": "E_E", "unit": "J"}
    assert result["fields"]["peak_flexion_rad"]["unit"] == "rad"
    assert result["groups"]["b"]["definition"]["controller"] is None and result["groups"]["b"]["n"] == 135 - 8 * 3
    assert [item["speed_bin_m_s"] for item in result["groups"]["b"]["speed_bins"]] == [0.75, 1.0, 1.25]


@pytest.mark.parametrize(("change", "parameter"), [
    ({"a": GroupSpec((), "baseline")}, "a.trials"),
    ({"b": "no_such_controller"}, "b.controller"),
    ({"discard_after_switch": -1}, "discard_after_switch"),
    ({"speed_bin_m_s": 0.0}, "speed_bin_m_s"),
    ({"speed_bin_m_s": math.nan}, "speed_bin_m_s"),
    ({"time_base": "heel_strike"}, "time_base"),
])
def test_bad_groups_and_settings_name_the_parameter(generated: tuple[Any, TrialStrides], change: dict[str, Any],
                                                    parameter: str) -> None:
    _trial, strides = generated
    a = change.pop("a", GroupSpec((strides,), "baseline"))
    b = GroupSpec((strides,), change.pop("b", "optimized_swing"))
    with pytest.raises(ParameterError) as raised:
        compare(a, b, **change)
    assert raised.value.parameter == parameter


def test_a_trial_listed_twice_in_a_group_is_refused(generated: tuple[Any, TrialStrides]) -> None:
    _trial, strides = generated
    with pytest.raises(ParameterError, match="listed twice: three") as raised:
        compare(GroupSpec((strides, strides)), GroupSpec((strides,)))
    assert raised.value.parameter == "a.trials"
