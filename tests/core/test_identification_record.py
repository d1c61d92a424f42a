"""The stored form of an identification (`identification_record`): the `regenlab identify --json`
record, the whole identified profile, and at most `max_points` evenly spaced torque points."""

from __future__ import annotations

import json

import numpy as np
import pytest

from regenlab_core.identify import identification_record, identify
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import DeviceProfile


@pytest.fixture(scope="module")
def identification():
    samples = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=5, switch_every=5, seed=21)).samples
    return identify(samples)


def test_the_record_is_the_clis_json_with_the_profile_and_torque(identification) -> None:
    record = identification_record(identification, DeviceProfile())
    cli = identification.to_dict()
    assert {name: record[name] for name in cli} == cli
    assert set(record) - set(cli) == {"torque", "device", "profile"}
    assert record["device"] == identification.device.model_dump(mode="json")
    assert record["profile"] == DeviceProfile().model_dump(mode="json")
    series = identification.to_dict(series=True)["torque"]
    assert record["torque"] == series | {"n_samples": identification.samples_used}
    json.dumps(record, allow_nan=False)  # storable as JSON in any database


def test_the_torque_points_are_evenly_spaced_and_keep_both_ends(identification) -> None:
    series = identification.to_dict(series=True)["torque"]
    n = len(series["t_s"])
    assert n > 150
    torque = identification_record(identification, DeviceProfile(), max_points=100)["torque"]
    assert len(torque["t_s"]) == 100 and torque["n_samples"] == n
    index = np.searchsorted(series["t_s"], torque["t_s"])
    assert index[0] == 0 and index[-1] == n - 1
    assert np.ptp(np.diff(index)) <= 1  # evenly spaced to within the rounding of one sample
    for name in ("implied_friction_torque_nm", "modelled_friction_torque_nm"):
        assert torque[name] == [series[name][k] for k in index]
