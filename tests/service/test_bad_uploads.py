"""Bad uploads get a 4xx problem naming the problem; nothing is left half-stored; the server goes on."""

from __future__ import annotations

import io
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from mcap.writer import Writer
from sqlalchemy import func, select

from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.db import session_scope
from regenlab_api.models import Blob, Job, Trial
from regenlab_api.services import Services

from service_support import Account, TrialLog, files_under, make_account, upload


def _mcap_with(topic: str, *, with_schema: bool) -> bytes:
    buffer = io.BytesIO()
    writer = Writer(buffer)
    writer.start()
    schema_id = writer.register_schema(name="regenlab.ProsthesisState", encoding="jsonschema", data=b"{}") \
        if with_schema else 0
    channel = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
    for i in range(300):
        writer.add_message(channel, log_time=i * 2_000_000, publish_time=i * 2_000_000, data=b'{"knee_angle_rad":0.1}')
    writer.finish()
    return buffer.getvalue()


def _corrupt(content: bytes) -> bytes:
    return content[:5000] + bytes(byte ^ 0xFF for byte in content[5000:5400]) + content[5400:]


BAD_LOGS: dict[str, tuple[Callable[[bytes], bytes], str, str]] = {
    # name: (make from a good log, expected code, words the detail must contain)
    "empty": (lambda good: b"", "empty_file", "empty"),
    "not_mcap": (lambda good: b"PK\x03\x04 this is a zip, not a log\n", "not_mcap", "neither an MCAP"),
    "truncated": (lambda good: good[: len(good) // 2], "truncated", "truncated at byte"),
    "truncated_footer": (lambda good: good[:-10], "truncated", "truncated at byte"),
    "corrupt": (_corrupt, "corrupt_chunk", "does not decompress"),
    "no_state_channel": (lambda good: _mcap_with("/diagnostics/temperature", with_schema=True), "no_state_channel",
                         "no /prosthesis/state"),
    "schema_less": (lambda good: _mcap_with("/prosthesis/state", with_schema=False), "missing_field",
                    "missing field knee_velocity_rad_s"),
}


def _nothing_stored(services: Services) -> None:
    assert files_under(services.settings.blob_dir) == []
    with session_scope(services.session_factory) as session:
        for model in (Blob, Trial, Job):
            assert session.scalar(select(func.count()).select_from(model)) == 0, model.__name__


def _still_serving(client: TestClient, account: Account, good: bytes) -> None:
    assert client.get("/api/health").status_code == 200
    assert upload(client, account, good).status_code == 202


@pytest.mark.parametrize("case", sorted(BAD_LOGS))
def test_bad_log_is_a_422_naming_the_problem(case: str, client: TestClient, services: Services, alice: Account,
                                            trial_log: TrialLog) -> None:
    make, code, words = BAD_LOGS[case]
    response = upload(client, alice, make(trial_log.content), filename=f"{case}.mcap")
    assert response.status_code == 422
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["code"] == code and words in problem["detail"]
    assert problem["where"]["file"] == f"{case}.mcap"  # the user's name for it, never a server path
    assert str(services.settings.regenlab_data_dir) not in response.text
    _nothing_stored(services)
    _still_serving(client, alice, trial_log.content)


def test_oversize_upload_is_a_413(settings: Settings, trial_log: TrialLog) -> None:
    small = Settings(regenlab_data_dir=settings.regenlab_data_dir, database_url=settings.database_url,
                     regenlab_max_upload_bytes=100_000)
    with TestClient(create_app(small, run_jobs=False)) as client:
        services = client.app.state.services
        alice = make_account(services, clinic="North Clinic", email="alice@north.example")
        response = upload(client, alice, trial_log.content)
        assert response.status_code == 413
        assert response.json()["code"] == "upload_too_large" and "100000 bytes" in response.json()["detail"]
        _nothing_stored(services)
        assert upload(client, alice, b"t_s,knee_angle_rad\n").status_code == 422  # small ones are still read
        assert client.get("/api/health").status_code == 200


def test_form_problems_name_the_field(client: TestClient, services: Services, alice: Account,
                                      trial_log: TrialLog) -> None:
    no_file = client.post("/api/trials", data={"patient_id": "x"}, files={"other": ("a", b"1")},
                          headers=alice.headers)
    assert no_file.status_code == 422 and no_file.json()["field"] == "other"
    only_fields = client.post("/api/trials", files={"patient_id": (None, "")}, headers=alice.headers)
    assert only_fields.status_code == 422 and only_fields.json()["code"] == "missing_file"
    not_multipart = client.post("/api/trials", content=trial_log.content, headers=alice.headers)
    assert not_multipart.status_code == 415 and "multipart/form-data" in not_multipart.json()["detail"]
    garbled = client.post("/api/trials", content=b"--xyz\r\nnot a header line\r\n\r\n",
                          headers={**alice.headers, "Content-Type": "multipart/form-data; boundary=xyz"})
    assert garbled.status_code in (400, 422)
    unknown_patient = upload(client, alice, trial_log.content, patient_id="0" * 32)
    assert unknown_patient.status_code == 404 and "patient" in unknown_patient.json()["detail"]
    _nothing_stored(services)
    _still_serving(client, alice, trial_log.content)
