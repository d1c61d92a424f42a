"""`POST /api/comparisons` on SQLite and PostgreSQL with real uploaded, analysed trials: the
group means are the means of `GET /strides` with the discard rule applied here, the optimised
configurations regenerate more than baseline with p < 0.05, groups come only from the
caller's clinic, and every bad request is a 4xx naming its field."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy import stats as scipy_stats

from regenlab_api.services import Services
from regenlab_core.average_stride import CHANNELS
from regenlab_core.comparison import compared_fields
from regenlab_core.logio import write_mcap
from regenlab_core.summary import speed_bin
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema.comparison import ComparisonRecord
from service_support import Account, TrialLog, analyze_into_db, make_account, upload

THREE_CONTROLLERS = TrialSpec(speeds_m_s=(0.8, 1.0, 1.2), strides_per_speed=45, switch_every=15, seed=5)
OPTIMISED = ("optimized_swing", "optimized_stance_swing")
DIFFERENCE_KEYS = {"speed_bin_m_s", "field", "mean_a", "mean_b", "mean_diff", "ci95", "welch_p", "n_a", "n_b"}


@pytest.fixture(scope="module")
def three_controller_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """135 strides at 0.8, 1.0, 1.2 m/s, the controller switched every 15 strides (section 5.4.1)."""
    path = tmp_path_factory.mktemp("logs") / "three_controllers.mcap"
    write_mcap(path, generate_trial(THREE_CONTROLLERS).samples)
    return path


def _analysed(client: TestClient, services: Services, account: Account, content: bytes, filename: str,
              **fields: str) -> str:
    accepted = upload(client, account, content, filename=filename, **fields)
    assert accepted.status_code == 202, accepted.text
    trial_id = accepted.json()["trial_id"]
    analyze_into_db(services, trial_id)
    return trial_id


@pytest.fixture
def three_controller_trial(client: TestClient, services: Services, alice: Account, three_controller_log: Path) -> str:
    return _analysed(client, services, alice, three_controller_log.read_bytes(), "three_controllers.mcap")


def _compare(client: TestClient, account: Account, body: dict[str, Any]) -> Any:
    return client.post("/api/comparisons", json=body, headers=account.headers)


def _groups_by_hand(strides: list[dict[str, Any]], discard: int) -> dict[str, list[dict[str, Any]]]:
    """The dissertation's rule, written out once more: skip the first `discard` strides after each
    change of controller label, skip flagged strides, group the rest by label."""
    groups: dict[str, list[dict[str, Any]]] = {}
    since_switch = discard
    for k, stride in enumerate(strides):
        if k and stride["controller"] != strides[k - 1]["controller"]:
            since_switch = 0
        if since_switch >= discard and not stride["flags"]:
            groups.setdefault(stride["controller"], []).append(stride)
        since_switch += 1
    return groups


def _value(stride: dict[str, Any], field: str) -> float:
    phase, _, name = field.rpartition(".")
    value = stride["phases"][phase][name] if phase else stride[name]
    return math.nan if value is None else value


def _mean(strides: list[dict[str, Any]], field: str) -> float:
    values = np.array([_value(stride, field) for stride in strides])
    return float(np.mean(values[np.isfinite(values)]))


def test_group_means_are_the_means_of_the_strides_with_the_discard_rule(client: TestClient, alice: Account,
                                                                        three_controller_trial: str) -> None:
    strides = client.get(f"/api/trials/{three_controller_trial}/strides", headers=alice.headers).json()["strides"]
    assert len(strides) == 135 and [stride["index"] for stride in strides] == list(range(135))
    by_hand = _groups_by_hand(strides, discard=3)
    assert {label: len(group) for label, group in by_hand.items()} == {
        "baseline": 15 + 12 + 12, "optimized_swing": 36, "optimized_stance_swing": 36}
    for label in OPTIMISED:
        response = _compare(client, alice, {"a": {"trial_ids": [three_controller_trial], "controller": "baseline"},
                                            "b": {"trial_ids": [three_controller_trial], "controller": label}})
        assert response.status_code == 200, response.text
        result = response.json()
        assert ComparisonRecord.model_validate(result, strict=True).model_dump() == result
        for name, controller in (("a", "baseline"), ("b", label)):
            group, expected = result["groups"][name], by_hand[controller]
            assert group["n"] == len(expected) and group["n_discarded_after_switch"] == 45 - len(expected)
            assert group["definition"]["trials"][0]["included"] == [stride["index"] for stride in expected]
            for field in compared_fields():
                assert group["overall"]["fields"][field]["mean"] == pytest.approx(
                    _mean(expected, field), rel=1e-12, abs=1e-15), (name, field)
        overall = {row["field"]: row for row in result["differences"] if row["speed_bin_m_s"] is None}
        electrical = overall["electrical_j"]
        theirs = scipy_stats.ttest_ind([s["electrical_j"] for s in by_hand[label]],
                                       [s["electrical_j"] for s in by_hand["baseline"]], equal_var=False)
        assert set(electrical) == DIFFERENCE_KEYS
        assert electrical["welch_p"] == pytest.approx(theirs.pvalue, rel=1e-9)
        # more regeneration: more negative electrical energy, and a higher efficiency E_E/E_K
        assert electrical["mean_diff"] < 0 and electrical["ci95"][1] < 0 and electrical["welch_p"] < 0.05
        assert overall["regen_efficiency"]["mean_diff"] > 0 and overall["regen_efficiency"]["welch_p"] < 0.05
        print(f"\n{label} vs baseline: E_E {electrical['mean_a']:.3f} -> {electrical['mean_b']:.3f} J, "
              f"p = {electrical['welch_p']:.2e}; eta_R {overall['regen_efficiency']['mean_a']:.3f} -> "
              f"{overall['regen_efficiency']['mean_b']:.3f}, p = {overall['regen_efficiency']['welch_p']:.2e}")
        for row in result["differences"]:
            if row["field"] == "electrical_j" and row["speed_bin_m_s"] is not None and min(row["n_a"], row["n_b"]) > 5:
                assert row["mean_diff"] < 0 and row["welch_p"] < 0.05, row


def test_speed_bins_and_average_strides_come_from_the_stored_trial(client: TestClient, alice: Account,
                                                                   three_controller_trial: str) -> None:
    strides = client.get(f"/api/trials/{three_controller_trial}/strides", headers=alice.headers).json()["strides"]
    baseline = _groups_by_hand(strides, discard=3)["baseline"]
    result = _compare(client, alice, {"a": {"trial_ids": [three_controller_trial], "controller": "baseline"},
                                      "b": {"trial_ids": [three_controller_trial]}, "speed_bin_m_s": 0.2,
                                      "time_base": "toe_off"}).json()
    bins: dict[float, list[dict[str, Any]]] = {}
    for stride in baseline:
        bins.setdefault(float(speed_bin(stride["walking_speed_m_s"], 0.2)), []).append(stride)
    assert [(item["speed_bin_m_s"], item["n"]) for item in result["groups"]["a"]["speed_bins"]] == [
        (centre, len(group)) for centre, group in sorted(bins.items())]
    for item in result["groups"]["a"]["speed_bins"]:
        assert item["fields"]["peak_flexion_rad"]["mean"] == pytest.approx(
            _mean(bins[item["speed_bin_m_s"]], "peak_flexion_rad"), rel=1e-12)
    everything = result["groups"]["b"]
    assert everything["definition"]["controller"] is None and everything["n"] == 135 - 8 * 3
    averages = result["average_strides"]
    assert averages["time_base"] == "toe_off" and len(averages["stride_percent"]) == 101
    for name in ("a", "b"):
        overall = averages["groups"][name]["overall"]
        assert set(overall["channels"]) == set(CHANNELS) and overall["n"] == result["groups"][name]["n"]
        knee = overall["channels"]["knee_angle_rad"]
        assert len(knee["mean"]) == len(knee["sd"]) == 101 and max(knee["mean"]) > math.radians(45)
    assert result["settings"] == {"discard_after_switch": 3, "speed_bin_m_s": 0.2, "time_base": "toe_off"}


def test_several_trials_of_one_patient_form_one_group(client: TestClient, services: Services, alice: Account,
                                                      trial_log: TrialLog, other_trial_log: TrialLog) -> None:
    patient = client.post("/api/patients", json={"code": "P-7", "body_mass_kg": 82, "side": "right"},
                          headers=alice.headers).json()["id"]
    first = _analysed(client, services, alice, trial_log.content, "walk.mcap", patient_id=patient)
    second = _analysed(client, services, alice, other_trial_log.content, "walk-fast.mcap", patient_id=patient)
    result = _compare(client, alice, {"a": {"trial_ids": [first, second], "controller": "baseline"},
                                      "b": {"trial_ids": [first, second], "controller": "optimized_swing"},
                                      "discard_after_switch": 0}).json()
    a = result["groups"]["a"]
    # walk: 6 strides, baseline 0-2; walk-fast: 4 strides, baseline 0-1
    assert [(trial["name"], trial["included"]) for trial in a["definition"]["trials"]] == [
        ("walk.mcap", [0, 1, 2]), ("walk-fast.mcap", [0, 1])]
    assert a["n"] == 5 == sum(item["n"] for item in a["speed_bins"])
    other = make_account(services, clinic="North Clinic", email="carol@north.example")
    stranger = client.post("/api/patients", json={"code": "P-8", "body_mass_kg": 70, "side": "left"},
                           headers=other.headers).json()["id"]
    third = _analysed(client, services, alice, trial_log.content, "walk-again.mcap", patient_id=stranger)
    mixed = _compare(client, alice, {"a": {"trial_ids": [first, third]}, "b": {"trial_ids": [second]}})
    assert mixed.status_code == 422 and mixed.json()["field"] == "a.trial_ids", mixed.text
    assert "one patient" in mixed.json()["detail"]


def test_a_group_of_one_stride_has_n_1_and_null_intervals(client: TestClient, services: Services, alice: Account,
                                                          tmp_path: Path) -> None:
    path = tmp_path / "one_each.mcap"
    write_mcap(path, generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=3, switch_every=1, seed=9)).samples)
    trial_id = _analysed(client, services, alice, path.read_bytes(), "one_each.mcap")
    response = _compare(client, alice, {"a": {"trial_ids": [trial_id], "controller": "baseline"},
                                        "b": {"trial_ids": [trial_id], "controller": "optimized_swing"},
                                        "discard_after_switch": 0})
    assert response.status_code == 200, response.text
    result = response.json()
    for name in ("a", "b"):
        stats = result["groups"][name]["overall"]["fields"]["electrical_j"]
        assert stats["n"] == 1 and stats["sd"] is None and stats["ci95"] is None and stats["mean"] is not None
    row = next(row for row in result["differences"] if row["field"] == "electrical_j")
    assert (row["n_a"], row["n_b"], row["ci95"], row["welch_p"]) == (1, 1, None, None)
    assert row["mean_diff"] == pytest.approx(row["mean_b"] - row["mean_a"], rel=1e-12)
    three = _compare(client, alice, {"a": {"trial_ids": [trial_id], "controller": "baseline"},
                                     "b": {"trial_ids": [trial_id], "controller": "optimized_swing"}}).json()
    assert three["groups"]["b"]["n"] == 0 and three["groups"]["b"]["n_discarded_after_switch"] == 1
    assert three["groups"]["b"]["overall"]["fields"]["electrical_j"] == {"n": 0, "mean": None, "sd": None,
                                                                         "ci95": None}


def test_another_clinics_trial_looks_like_a_missing_one(client: TestClient, services: Services, alice: Account,
                                                        bob: Account, trial_log: TrialLog) -> None:
    mine = _analysed(client, services, alice, trial_log.content, "walk.mcap")
    theirs = _analysed(client, services, bob, trial_log.content, "walk.mcap")
    missing = "0" * 32
    answers = {}
    for trial_id in (theirs, missing):
        response = _compare(client, alice, {"a": {"trial_ids": [mine]}, "b": {"trial_ids": [mine, trial_id]}})
        assert response.status_code == 404, response.text
        body = response.json()
        answers[trial_id] = (body["code"], body["title"], body["detail"].replace(trial_id, "<id>"))
    assert answers[theirs] == answers[missing] == ("not_found", "Not found", "no trial with id '<id>'")
    assert _compare(client, bob, {"a": {"trial_ids": [theirs]}, "b": {"trial_ids": [theirs]}}).status_code == 200


def test_a_trial_not_analysed_yet_is_a_conflict_naming_the_field(client: TestClient, services: Services,
                                                                 alice: Account, trial_log: TrialLog) -> None:
    analysed = _analysed(client, services, alice, trial_log.content, "walk.mcap")
    queued = upload(client, alice, trial_log.content, filename="walk-queued.mcap").json()["trial_id"]
    response = _compare(client, alice, {"a": {"trial_ids": [analysed]}, "b": {"trial_ids": [analysed, queued]}})
    assert response.status_code == 409 and response.headers["content-type"].startswith("application/problem+json")
    assert response.json()["field"] == "b.trial_ids.1" and "queued" in response.json()["detail"]


@pytest.fixture
def analysed_trial(client: TestClient, services: Services, alice: Account, trial_log: TrialLog) -> str:
    return _analysed(client, services, alice, trial_log.content, "walk.mcap")


@pytest.mark.parametrize(("change", "field"), [
    ({"b": {"controller": "fast_swing"}}, "b.controller"),
    ({"speed_bin_m_s": 0.0}, "speed_bin_m_s"),
    ({"speed_bin_m_s": 5.0}, "speed_bin_m_s"),
    ({"discard_after_switch": -1}, "discard_after_switch"),
    ({"time_base": "heel_strike"}, "time_base"),
    ({"a": {"trial_ids": []}}, "a.trial_ids"),
    ({"a": {"trial_ids": ["{id}", "{id}"]}}, "a.trial_ids"),
    ({"b": {"controllers": "baseline"}}, "b.controllers"),
])
def test_bad_requests_are_422_naming_the_field(client: TestClient, alice: Account, analysed_trial: str,
                                               change: dict[str, Any], field: str) -> None:
    body: dict[str, Any] = {"a": {"trial_ids": [analysed_trial]}, "b": {"trial_ids": [analysed_trial]}}
    for key, value in change.items():
        if isinstance(value, dict):
            value = {name: [part.format(id=analysed_trial) for part in item] if isinstance(item, list) else item
                     for name, item in {**body[key], **value}.items()}
        body[key] = value
    response = _compare(client, alice, body)
    assert response.status_code == 422, response.text
    problem = response.json()
    named = problem.get("field") or problem["errors"][0]["field"]
    assert named.startswith(field), problem
    assert problem["detail"].startswith(field), problem
