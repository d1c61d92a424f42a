"""Reading trials: summaries, the core's stride records (JSON and CSV), decimated time series."""

from __future__ import annotations

import csv
import io


import numpy as np
from fastapi.testclient import TestClient
from sqlalchemy import event

from regenlab_api.api.routes.timeseries import decimate_min_max
from regenlab_api.db import session_scope
from regenlab_api.models import Stride
from regenlab_api.services import Services
from regenlab_core.logio import read_trial

from service_support import Account, TrialLog, analyze_into_db, upload


def test_list_and_detail_before_analysis(client: TestClient, alice: Account, trial_log: TrialLog,
                                         other_trial_log: TrialLog) -> None:
    first = upload(client, alice, trial_log.content, filename="slow.mcap").json()
    second = upload(client, alice, other_trial_log.content, filename="fast.mcap").json()
    listed = client.get("/api/trials", headers=alice.headers).json()
    assert [(t["id"], t["filename"], t["status"], t["job_id"], t["n_strides"]) for t in listed] == [
        (second["trial_id"], "fast.mcap", "queued", second["job_id"], None),
        (first["trial_id"], "slow.mcap", "queued", first["job_id"], None)]
    detail = client.get(f"/api/trials/{first['trial_id']}", headers=alice.headers).json()
    assert detail["size_bytes"] == len(trial_log.content) and detail["blob_sha256"] == first["blob_sha256"]
    assert (detail["summary"], detail["warnings"], detail["error"]) == (None, None, None)
    assert client.get(f"/api/trials/{first['trial_id']}/strides", headers=alice.headers).json() == {"strides": []}


def test_strides_are_the_core_records_exactly(client: TestClient, services: Services, alice: Account,
                                              trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    analysis = analyze_into_db(services, trial_id)
    expected = analysis.to_dict()
    assert len(expected["strides"]) == trial_log.n_strides_truth == 6
    response = client.get(f"/api/trials/{trial_id}/strides", headers=alice.headers)
    assert response.headers["content-type"] == "application/json"
    assert response.json() == {"strides": expected["strides"]}
    detail = client.get(f"/api/trials/{trial_id}", headers=alice.headers).json()
    assert (detail["status"], detail["n_strides"]) == ("analyzed", 6)
    assert detail["summary"] == expected["summary"] and detail["warnings"] == expected["warnings"]


def test_strides_csv_flattens_phases(client: TestClient, services: Services, alice: Account,
                                     trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    records = analyze_into_db(services, trial_id).to_dict()["strides"]
    response = client.get(f"/api/trials/{trial_id}/strides?format=csv", headers=alice.headers)
    assert response.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(response.text)))
    assert len(rows) == 6
    assert list(rows[0])[:3] == ["index", "t_start_s", "t_end_s"] and "phases" not in rows[0]
    assert len([name for name in rows[0] if "." in name]) == 4 * 5  # 4 phases x (duration + 4 energies)
    assert len(records) == 6
    for row, record in zip(rows, records, strict=True):
        assert int(row["index"]) == record["index"] and float(row["electrical_j"]) == record["electrical_j"]
        assert float(row["swing_extension.electrical_j"]) == record["phases"]["swing_extension"]["electrical_j"]
        assert row["flags"] == ";".join(record["flags"])
    assert client.get(f"/api/trials/{trial_id}/strides?format=xml", headers=alice.headers).status_code == 422


def test_strides_for_1000_records_is_one_fast_query(client: TestClient, services: Services, alice: Account,
                                                    trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    record = analyze_into_db(services, trial_id).to_dict()["strides"][0]
    with session_scope(services.session_factory) as session:
        session.add_all(Stride(trial_id=trial_id, index=i, record={**record, "index": i}) for i in range(6, 1000))
    url = f"/api/trials/{trial_id}/strides"
    statements: list[str] = []

    def count(_conn, _cursor, statement, *_args) -> None:  # type: ignore[no-untyped-def]
        statements.append(statement)

    event.listen(services.engine, "before_cursor_execute", count)
    try:
        strides = client.get(url, headers=alice.headers).json()["strides"]
    finally:
        event.remove(services.engine, "before_cursor_execute", count)
    assert [stride["index"] for stride in strides] == list(range(1000))
    stride_queries = [sql for sql in statements if "strides" in sql.lower()]
    assert len(stride_queries) == 1, stride_queries  # speed itself is measured in benchmarks/bench_service.py


def test_timeseries_keeps_the_envelope_within_max_points(client: TestClient, alice: Account,
                                                         trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    samples = read_trial(trial_log.path)
    url = f"/api/trials/{trial_id}/timeseries"
    body = client.get(url, params={"max_points": 300, "fields": "knee_angle_rad,battery_current_a"},
                      headers=alice.headers).json()
    assert body["n_total"] == len(samples) == 4608 and body["decimation"] == 31
    assert len(body["t_s"]) <= 300 and set(body["signals"]) == {"knee_angle_rad", "battery_current_a"}
    for name, values in body["signals"].items():
        assert len(values) == len(body["t_s"])
        assert min(values) == samples[name].min() and max(values) == samples[name].max()
    assert np.all(np.diff(body["t_s"]) >= 0)
    assert (body["t0"], body["t1"]) == (samples.t_s[0], samples.t_s[-1])
    again = client.get(url, params={"max_points": 300, "fields": "knee_angle_rad,battery_current_a"},
                       headers=alice.headers).json()
    assert again == body  # second read from the decoded-column cache


def test_timeseries_window_returns_raw_samples(client: TestClient, alice: Account, trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    samples = read_trial(trial_log.path)
    body = client.get(f"/api/trials/{trial_id}/timeseries", params={"t0": 2.0, "t1": 2.5},
                      headers=alice.headers).json()
    inside = (samples.t_s >= 2.0) & (samples.t_s <= 2.5)
    assert body["decimation"] == 1 and body["n_total"] == int(inside.sum()) == 251
    assert body["t_s"] == samples.t_s[inside].tolist()
    assert body["signals"]["motor_current_a"] == samples["motor_current_a"][inside].tolist()
    assert "controller" not in body["signals"] and "knee_velocity_rad_s" in body["signals"]


def test_timeseries_bad_parameters_name_the_parameter(client: TestClient, alice: Account,
                                                      trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    url = f"/api/trials/{trial_id}/timeseries"
    cases = [({"t0": 3, "t1": 1}, "t1"), ({"t0": "nan"}, "t0"), ({"max_points": 1}, "max_points"),
             ({"fields": "knee_angle_rad,torque_nm"}, "fields"), ({"fields": "controller"}, "fields")]
    for params, field in cases:
        response = client.get(url, params=params, headers=alice.headers)
        assert response.status_code == 422, params
        assert response.json()["detail"].startswith(f"{field}:"), response.json()
    assert "torque_nm" in client.get(url, params={"fields": "torque_nm"}, headers=alice.headers).json()["detail"]


def test_decimate_min_max_keeps_each_bucket_extremes_in_order() -> None:
    t_s = np.arange(10, dtype=float)
    values = np.array([0, 5, -1, 2, 3, 9, 1, 1, -4, 7], dtype=float)
    t_out, signals, bucket = decimate_min_max(t_s, {"x": values}, max_points=6)
    assert bucket == 4  # ceil(10 / 3)
    assert t_out.tolist() == [0, 3, 4, 7, 8, 9]
    assert signals["x"].tolist() == [5, -1, 9, 1, -4, 7]


def test_strides_body_is_cached_per_results_version_with_an_etag(client: TestClient, services: Services,
                                                                 alice: Account, trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    analyze_into_db(services, trial_id)
    url = f"/api/trials/{trial_id}/strides"
    first = client.get(url, headers=alice.headers)
    etag = first.headers["ETag"]
    unchanged = client.get(url, headers={**alice.headers, "If-None-Match": etag})
    assert unchanged.status_code == 304 and unchanged.content == b""
    # a re-analysis rewrites the strides: the version, the ETag and the body all change
    with session_scope(services.session_factory) as session:
        session.query(Stride).filter_by(trial_id=trial_id, index=0).update(
            {"record": {**first.json()["strides"][0], "electrical_j": -123.0}})
    analyze_into_db(services, trial_id)
    again = client.get(url, headers={**alice.headers, "If-None-Match": etag})
    assert again.status_code == 200 and again.headers["ETag"] != etag
    assert again.json() == first.json()
