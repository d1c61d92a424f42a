"""Trial summary groups and the whole analysis pipeline."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from regenlab_core.analysis import GaitParams, analyze
from regenlab_core.errors import LogFormatError, ParameterError
from regenlab_core.gait import PHASES
from regenlab_core.strides import PHASE_FIELDS, PhaseEnergy, StrideRecord
from regenlab_core.summary import speed_bin, summarize, summary_fields
from regenlab_core.samples import TrialSamples
from regenlab_schema.records import TrialAnalysisRecord
from signals import gait_trial, replace_signal, standing_trial


def _record(rng: np.random.Generator, index: int, controller: str, speed: float, flags=()) -> StrideRecord:
    values = {name: float(rng.normal(-2.0, 1.0)) for name in ("joint_mech_j", "motor_mech_j", "electrical_j")}
    phases = {phase: PhaseEnergy(**{name: float(rng.normal()) for name in PHASE_FIELDS}) for phase in PHASES}
    return StrideRecord(
        index=index,
        t_start_s=float(index),
        t_end_s=float(index) + 1.0,
        duration_s=float(rng.uniform(0.9, 1.3)),
        swing_duration_s=float(rng.uniform(0.3, 0.5)),
        walking_speed_m_s=speed,
        peak_flexion_rad=float(rng.uniform(0.9, 1.1)),
        terminal_swing_velocity_rad_s=float(rng.uniform(-2.0, -1.0)),
        controller=controller,
        battery_j=float(rng.normal(4.0, 1.0)),
        clutch_j=float(rng.normal(5.0, 0.5)),
        embedded_j=float(rng.uniform(1.0, 1.5)),
        regen_efficiency=None if index % 5 == 0 else float(rng.uniform(0.1, 0.2)),
        reverse_drive_efficiency=float(rng.uniform(0.3, 0.4)),
        motor_efficiency=float(rng.uniform(0.4, 0.6)),
        flags=tuple(flags),
        phases=phases,
        **values,
    )


def _value(record: StrideRecord, name: str):
    phase, _, field = name.partition(".")
    return getattr(record.phases[phase], field) if field else getattr(record, name)


@pytest.mark.parametrize(
    ("speed", "label"), [(0.95, "1.0"), (0.97, "1.0"), (1.0, "1.0"), (1.0499, "1.0"), (1.05, "1.1"), (0.8, "0.8"), (0.04, "0.0")]
)
def test_speed_bins_are_centred_on_multiples_of_the_width(speed: float, label: str) -> None:
    assert speed_bin(speed) == label


def test_speed_bins_of_another_width() -> None:
    assert speed_bin(1.13, 0.25) == "1.25"
    assert speed_bin(0.87, 0.25) == "0.75"


def test_summary_groups_match_numpy_on_the_same_numbers() -> None:
    rng = np.random.default_rng(11)
    speeds = rng.uniform(0.75, 1.25, 60)
    records = [
        _record(rng, j, "baseline" if j % 3 else "optimized_swing", float(speeds[j]), ("short",) if j % 13 == 7 else ())
        for j in range(60)
    ]
    records.append(_record(rng, 60, "baseline", math.nan))  # no speed estimate: only in "overall"
    summary = summarize(records)
    included = [r for r in records if not r.flags]
    assert summary["n_strides"] == 61
    assert summary["n_included"] == len(included)
    assert summary["excluded_by_flag"] == {"short": sum(1 for r in records if r.flags)}
    for controller in ("baseline", "optimized_swing"):
        mine = [r for r in included if r.controller == controller]
        groups = {"overall": mine}
        for r in mine:
            if math.isfinite(r.walking_speed_m_s):
                key = f"{math.floor(r.walking_speed_m_s * 10 + 0.5) / 10:.1f}"
                groups.setdefault(key, []).append(r)
        reported = summary["controllers"][controller]
        assert set(reported["speed_bins"]) == set(groups) - {"overall"}
        for key, members in groups.items():
            group = reported["overall"] if key == "overall" else reported["speed_bins"][key]
            assert group["n"] == len(members)
            for name in summary_fields():
                values = np.array([_value(r, name) for r in members if _value(r, name) is not None])
                values = values[np.isfinite(values)]
                if values.size == 0:
                    assert group["mean"][name] is None and group["sd"][name] is None
                    continue
                assert group["mean"][name] == pytest.approx(np.mean(values), rel=1e-12)
                if values.size > 1:
                    assert group["sd"][name] == pytest.approx(np.std(values, ddof=1), rel=1e-12)
                else:
                    assert group["sd"][name] is None


def test_summary_of_no_strides_is_empty() -> None:
    summary = summarize([])
    assert summary["n_strides"] == 0 and summary["controllers"] == {}
    with pytest.raises(ParameterError):
        summarize([], bin_width_m_s=0.0)


def test_analysis_counts_flagged_strides_but_leaves_them_out_of_the_summary() -> None:
    labels = ["baseline", "baseline", "baseline", "optimized_swing", "optimized_swing", "optimized_swing"]
    samples, _ = gait_trial([1.1, 0.5, 1.05, 1.1, 2.8, 1.0], controllers=labels, with_clutch=True)
    result = analyze(samples)
    assert [r.flags for r in result.strides] == [(), ("short",), (), (), ("long",), ()]
    assert [r.controller for r in result.strides] == labels
    groups = result.summary["controllers"]
    assert groups["baseline"]["overall"]["n"] == 2
    assert groups["optimized_swing"]["overall"]["n"] == 2
    kept = [r for r in result.strides if r.controller == "baseline" and not r.flags]
    assert groups["baseline"]["overall"]["mean"]["electrical_j"] == pytest.approx(np.mean([r.electrical_j for r in kept]))
    assert any("2 of 6 strides flagged" in w for w in result.warnings)
    assert any(w.startswith("dropped partial stride at start") for w in result.warnings)
    np.testing.assert_array_equal(result.events.heel_strike_idx[:-1], [np.searchsorted(samples.t_s, r.t_start_s) for r in result.strides])


def test_analysis_result_is_plain_json_of_the_record_schema() -> None:
    samples, _ = gait_trial([1.1, 1.0, 1.2])
    result = analyze(samples)
    text = json.dumps(result.to_dict(), allow_nan=False)
    assert len(TrialAnalysisRecord.model_validate_json(text).strides) == 3
    back = json.loads(text)
    assert set(back) == {"strides", "summary", "warnings"}
    stride = back["strides"][0]
    assert set(stride["phases"]) == set(PHASES)
    assert set(stride["phases"]["swing_extension"]) == set(PHASE_FIELDS)
    assert stride["flags"] == []
    assert stride["electrical_j"] == result.strides[0].electrical_j
    assert any("clutch currents not logged" in w for w in result.warnings)


def test_standing_still_analyses_to_no_strides() -> None:
    result = analyze(standing_trial())
    assert result.strides == ()
    assert result.summary["n_strides"] == 0
    assert any("standing still" in w for w in result.warnings)


def test_speed_bins_follow_the_params() -> None:
    samples, _ = gait_trial([1.1, 1.0, 1.2])
    result = analyze(samples, params=GaitParams(speed_bin_width_m_s=0.5))
    (controller,) = result.summary["controllers"].values()
    assert list(controller["speed_bins"]) == ["1.0"]
    assert result.summary["bin_width_m_s"] == 0.5


def test_missing_required_field_is_a_log_format_error() -> None:
    samples, _ = gait_trial([1.1, 1.0])
    signals = dict(samples.signals)
    del signals["battery_current_a"]
    with pytest.raises(LogFormatError) as error:
        analyze(TrialSamples(t_s=samples.t_s, signals=signals))
    assert error.value.code == "missing_field"
    assert error.value.where == {"field": "battery_current_a"}


def test_wrong_length_and_unordered_time_are_log_format_errors() -> None:
    samples, _ = gait_trial([1.1, 1.0])
    with pytest.raises(LogFormatError) as error:
        analyze(replace_signal(samples, "motor_current_a", samples["motor_current_a"][:-1]))
    assert error.value.code == "length_mismatch"
    t = samples.t_s.copy()
    t[100] = t[99]
    with pytest.raises(LogFormatError) as error:
        analyze(TrialSamples(t_s=t, signals=samples.signals))
    assert error.value.code == "time_not_increasing"
    assert error.value.where["t_s"] == t[100]
