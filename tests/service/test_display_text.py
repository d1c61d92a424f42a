"""Names users see cannot carry bidirectional overrides or other invisible characters: file
names, device names and clinic names, at upload, through the API and in rows stored before."""

from __future__ import annotations

import unicodedata

import pytest
from alembic import command
from fastapi.testclient import TestClient
from sqlalchemy import text

from regenlab_api.config import Settings
from regenlab_api.db import make_engine
from regenlab_api.display_text import clean_display_text
from regenlab_api.migrate import alembic_config, upgrade_to_head
from service_support import Account, TrialLog, upload

RLO, LRI, PDI, ZWSP = "\u202e", "\u2066", "\u2069", "\u200b"
INVISIBLE = [chr(c) for c in range(0x110000) if unicodedata.category(chr(c)) in ("Cc", "Cf", "Zl", "Zp")]


def test_every_control_format_and_separator_character_is_removed() -> None:
    assert len(INVISIBLE) > 200
    assert clean_display_text("".join(INVISIBLE)) == ""
    assert clean_display_text(f"invoice{RLO}gpj.exe") == "invoicegpj.exe"
    assert clean_display_text(f" {LRI}walk{PDI}\u2028 2.mcap\n") == "walk 2.mcap"
    assert clean_display_text("Ge\u0301nova – knee ✓") == "Génova – knee ✓"  # NFC, visible text kept


def test_an_uploaded_file_name_loses_its_bidi_override(client: TestClient, alice: Account,
                                                       trial_log: TrialLog) -> None:
    response = upload(client, alice, trial_log.content, filename=f"walk{RLO}pacm.exe")
    assert response.status_code == 202, response.text
    trial = client.get(f"/api/trials/{response.json()['trial_id']}", headers=alice.headers).json()
    assert trial["filename"] == "walkpacm.exe"
    blank = upload(client, alice, trial_log.content, filename=f"{RLO}{ZWSP}{PDI}").json()
    assert client.get(f"/api/trials/{blank['trial_id']}", headers=alice.headers).json()["filename"] == "upload"


def test_device_names_are_cleaned_and_must_stay_visible(client: TestClient, alice: Account) -> None:
    created = client.post("/api/devices", json={"name": f"ECT{RLO} left"}, headers=alice.headers)
    assert created.status_code == 201 and created.json()["name"] == "ECT left"
    renamed = client.patch(f"/api/devices/{created.json()['id']}", json={"name": f"{LRI}ECT 2{PDI}"},
                           headers=alice.headers)
    assert renamed.json()["name"] == "ECT 2"
    invisible = client.post("/api/devices", json={"name": f"{RLO}{ZWSP}"}, headers=alice.headers)
    assert invisible.status_code == 422 and "visible" in invisible.json()["detail"]


@pytest.mark.parametrize("database_url", ["sqlite", "postgresql"], indirect=True)
def test_names_stored_before_are_cleaned_by_the_migration(settings: Settings) -> None:
    engine = make_engine(settings)
    config = alembic_config()
    with engine.begin() as connection:
        config.attributes["connection"] = connection
        command.upgrade(config, "0003")
    with engine.begin() as connection:
        connection.execute(text("INSERT INTO clinics (id, name, created_at) VALUES ('c1', :n, CURRENT_TIMESTAMP)"),
                           {"n": f"North{RLO}"})
        connection.execute(text("INSERT INTO blobs (sha256, size_bytes, created_at) VALUES (:s, 1, CURRENT_TIMESTAMP)"),
                           {"s": "0" * 64})
        connection.execute(text("INSERT INTO trials (id, clinic_id, blob_sha256, filename, uploaded_at, status, "
                                "results_version) VALUES ('t1', 'c1', :s, :f, CURRENT_TIMESTAMP, 'queued', 0)"),
                           {"s": "0" * 64, "f": f"walk{RLO}pacm.exe"})
        connection.execute(text("INSERT INTO devices (id, clinic_id, name, profile, created_at) "
                                "VALUES ('d1', 'c1', :n, '{}', CURRENT_TIMESTAMP)"), {"n": f"{RLO}{ZWSP}"})
    upgrade_to_head(engine)
    with engine.connect() as connection:
        assert connection.execute(text("SELECT filename FROM trials")).scalar_one() == "walkpacm.exe"
        assert connection.execute(text("SELECT name FROM devices")).scalar_one() == "device"
        assert connection.execute(text("SELECT name FROM clinics")).scalar_one() == "North"
    engine.dispose()
