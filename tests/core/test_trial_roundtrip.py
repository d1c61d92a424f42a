"""generate-trial -> write (every layout) -> read -> analyze recovers the generator's ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from regenlab_core.analysis import analyze
from regenlab_core.logio import McapLayout, read_trial, write_csv, write_mcap
from regenlab_core.synthetic import SyntheticTrial, TrialSpec, generate_trial

LAYOUTS = {
    "chunked-none-per_sample": McapLayout(chunked=True, compression="none", encoding="per_sample"),
    "chunked-lz4-per_sample": McapLayout(chunked=True, compression="lz4", encoding="per_sample"),
    "chunked-zstd-per_sample": McapLayout(chunked=True, compression="zstd", encoding="per_sample"),
    "unchunked-per_sample": McapLayout(chunked=False, compression="none", encoding="per_sample"),
    "chunked-zstd-block": McapLayout(chunked=True, compression="zstd", encoding="block"),
    "chunked-lz4-block": McapLayout(chunked=True, compression="lz4", encoding="block"),
    "chunked-none-both": McapLayout(chunked=True, compression="none", encoding="both"),
    "unchunked-block-no-index": McapLayout(chunked=False, compression="none", encoding="block", indexed=False,
                                           summary=False, statistics=False),
    "chunked-zstd-shuffled": McapLayout(chunked=True, compression="zstd", encoding="per_sample", shuffle_seed=3),
}
ENERGY_FIELDS = ("joint_mech_j", "motor_mech_j", "electrical_j", "battery_j", "clutch_j")


@pytest.fixture(scope="module")
def trial() -> SyntheticTrial:
    return generate_trial(TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=4, switch_every=2, seed=11))


def _assert_recovers_truth(trial: SyntheticTrial, path: Path) -> None:
    result = analyze(read_trial(path))
    assert len(result.strides) == len(trial.truth) == 12
    assert any("partial" in warning for warning in result.warnings)
    for measured, truth in zip(result.strides, trial.truth, strict=True):
        assert measured.t_start_s == pytest.approx(truth.t_start_s, abs=0.011)
        assert measured.controller == truth.controller
        assert measured.walking_speed_m_s == pytest.approx(truth.walking_speed_m_s, rel=0.02)
        assert not measured.flags
        for name in ENERGY_FIELDS:
            expected = getattr(truth, name)
            assert getattr(measured, name) == pytest.approx(expected, rel=0.01, abs=1e-3), name


@pytest.mark.parametrize("layout_name", sorted(LAYOUTS))
def test_mcap_layout_recovers_ground_truth(trial: SyntheticTrial, tmp_path: Path, layout_name: str) -> None:
    path = tmp_path / f"{layout_name}.mcap"
    write_mcap(path, trial.samples, LAYOUTS[layout_name])
    _assert_recovers_truth(trial, path)


def test_csv_recovers_ground_truth(trial: SyntheticTrial, tmp_path: Path) -> None:
    path = tmp_path / "trial.csv"
    write_csv(path, trial.samples)
    _assert_recovers_truth(trial, path)


def test_truth_is_consistent_with_its_own_power_balance(trial: SyntheticTrial) -> None:
    assert len(trial.truth) == 12
    for stride in trial.truth:
        # friction only dissipates, and the resistor only heats: E_K <= E_M <= E_E.
        assert stride.joint_mech_j <= stride.motor_mech_j <= stride.electrical_j
        assert stride.t_end_s > stride.toe_off_s > stride.t_start_s
        assert stride.peak_flexion_s > stride.toe_off_s


def test_generation_is_deterministic_for_a_seed() -> None:
    spec = TrialSpec(speeds_m_s=(1.0,), strides_per_speed=2, seed=5)
    first, second = generate_trial(spec), generate_trial(spec)
    np.testing.assert_array_equal(first.samples["motor_current_a"], second.samples["motor_current_a"])
    other = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=2, seed=6))
    assert not np.array_equal(first.samples["motor_current_a"], other.samples["motor_current_a"])


def test_controller_label_switches_every_n_strides(trial: SyntheticTrial) -> None:
    labels = [stride.controller for stride in trial.truth]
    assert labels[:4] == ["baseline", "baseline", "optimized_swing", "optimized_swing"]
