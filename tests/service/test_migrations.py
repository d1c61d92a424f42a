"""Migrations build the same schema as the models, on SQLite and PostgreSQL, and rewrite the
rows stored before them."""

from __future__ import annotations

import datetime as dt
import json
from typing import Any

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import (JSON, Boolean, DateTime, Engine, Enum, Float, Integer, String, column, insert, inspect, select,
                        table, text)

from regenlab_api.config import Settings
from regenlab_api.db import make_engine
from regenlab_api.migrate import alembic_config, upgrade_to_head
from regenlab_api.models import Base
from regenlab_schema import ControllerParams, DeviceProfile, DriveParams, LegParams
from regenlab_schema.layouts import OLD_NMS_RAD


def test_upgrade_to_head_matches_the_models(settings: Settings) -> None:
    engine = make_engine(settings)
    upgrade_to_head(engine)
    assert set(Base.metadata.tables) <= set(inspect(engine).get_table_names())
    with engine.connect() as connection:
        differences = compare_metadata(MigrationContext.configure(connection, opts={"compare_type": True}), Base.metadata)
    assert differences == []
    upgrade_to_head(engine)  # idempotent: a second start-up changes nothing
    engine.dispose()


def test_sqlite_runs_in_wal_mode(tmp_path) -> None:
    engine = make_engine(Settings(regenlab_data_dir=tmp_path))
    with engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    engine.dispose()


# Tables as revision 0005 left them (the columns the test writes).
_DEVICES = table("devices", column("id", String), column("clinic_id", String), column("name", String),
                 column("profile", JSON), column("created_at", DateTime(timezone=True)))
_PARAMETER_SETS = table("parameter_sets", column("id", String), column("clinic_id", String), column("name", String),
                        column("revision", Integer), column("params", JSON),
                        column("created_at", DateTime(timezone=True)))
_JOB_STATE = Enum("queued", "running", "succeeded", "failed", "cancelled", name="job_state")
_JOBS = table("jobs", column("id", String), column("clinic_id", String), column("kind", String),
              column("state", _JOB_STATE), column("attempts", Integer), column("max_attempts", Integer),
              column("progress", Float), column("message", String), column("cancel_requested", Boolean),
              column("created_at", DateTime(timezone=True)), column("params", JSON), column("result", JSON))
OLD = OLD_NMS_RAD  # the old spelling of N·m·s/rad, built so that no text substitution rewrites it


def _rows(engine: Engine) -> dict[str, Any]:
    with engine.connect() as connection:
        return {
            "profiles": dict(connection.execute(select(_DEVICES.c.id, _DEVICES.c.profile)).all()),
            "params": dict(connection.execute(select(_PARAMETER_SETS.c.id, _PARAMETER_SETS.c.params)).all()),
            "jobs": {job_id: (params, result) for job_id, params, result in
                     connection.execute(select(_JOBS.c.id, _JOBS.c.params, _JOBS.c.result)).all()},
        }


def _migrate(engine: Engine, direction: str, revision: str) -> None:
    config = alembic_config()
    with engine.begin() as connection:
        config.attributes["connection"] = connection
        (command.upgrade if direction == "upgrade" else command.downgrade)(config, revision)


def _profile_layout_1(profile: DeviceProfile) -> dict[str, Any]:
    data = profile.model_dump(mode="json") | {"schema_version": 1}
    data["drive"] = {name.replace("_nms_rad", f"_{OLD}"): value for name, value in data["drive"].items()}
    return data


@pytest.mark.parametrize("database_url", ["sqlite", "postgresql"], indirect=True)
def test_stored_json_is_respelled_and_the_downgrade_restores_it(settings: Settings) -> None:
    """Rows written at revision 0005 in the old spelling: profiles become layout 2 with the same
    values, parameter sets and jobs lose the old names, and downgrading gives the rows back."""
    engine = make_engine(settings)
    _migrate(engine, "upgrade", "0005")
    refit = DeviceProfile(drive=DriveParams(viscous_friction_nms_rad=0.0047, winding_resistance_ohm=0.35))
    controller = ControllerParams(flexion_gamma0_nms_rad=-0.4, flexion_gamma1_nms_rad_per_m_s=1.1,
                                  extension_delta_m_nms_rad_per_m_s=0.8,
                                  baseline_extension_terminal_damping_nms_rad=1.3)
    old_controller = {name.replace("_nms_rad", f"_{OLD}"): value
                      for name, value in controller.model_dump(mode="json").items()}
    now = dt.datetime.now(dt.UTC)
    written = {
        "profiles": {"d1": _profile_layout_1(refit), "d2": {}, "d3": {"schema_version": 1}},
        "params": {"p1": {"controller": old_controller, "note": f"damping_{OLD} kept in text"}},
        "jobs": {"j1": ({"barrier_path": "/tmp/gate"}, {"n_strides": 3}),
                 "j2": ({"sweep": [{f"target_damping_{OLD}": 0.2}]}, {f"b_max_{OLD}": 1.9, "regime": "passive"}),
                 "j3": (None, None)},
    }
    with engine.begin() as connection:
        connection.execute(text("INSERT INTO clinics (id, name, created_at) VALUES ('c1', 'North', CURRENT_TIMESTAMP)"))
        for device_id, profile in written["profiles"].items():
            connection.execute(insert(_DEVICES).values(id=device_id, clinic_id="c1", name=device_id, profile=profile,
                                                       created_at=now))
        connection.execute(insert(_PARAMETER_SETS).values(id="p1", clinic_id="c1", name="tuned", revision=1,
                                                          params=written["params"]["p1"], created_at=now))
        for job_id, (params, result) in written["jobs"].items():
            connection.execute(insert(_JOBS).values(
                id=job_id, clinic_id="c1", kind="analyze_trial", state="succeeded", attempts=1, max_attempts=3,
                progress=100.0, message="", cancel_requested=False, created_at=now, params=params, result=result))
    assert _rows(engine) == written

    _migrate(engine, "upgrade", "0006")
    upgraded = _rows(engine)
    assert upgraded["profiles"]["d1"] == refit.model_dump(mode="json") | {"schema_version": 2}
    assert upgraded["profiles"]["d1"]["schema_version"] == 2 and upgraded["profiles"]["d2"] == {}
    assert upgraded["profiles"]["d3"] == {"schema_version": 2}
    assert DeviceProfile.model_validate(upgraded["profiles"]["d1"]).drive.viscous_friction_nms_rad == 0.0047
    assert ControllerParams.model_validate(upgraded["params"]["p1"]["controller"]) == controller
    assert upgraded["params"]["p1"]["note"] == f"damping_{OLD} kept in text"  # values are not names
    assert upgraded["jobs"] == {"j1": ({"barrier_path": "/tmp/gate"}, {"n_strides": 3}),
                                "j2": ({"sweep": [{"target_damping_nms_rad": 0.2}]},
                                       {"b_max_nms_rad": 1.9, "regime": "passive"}),
                                "j3": (None, None)}
    assert OLD not in json.dumps(upgraded).replace(f"damping_{OLD} kept", "")

    _migrate(engine, "downgrade", "0005")
    assert _rows(engine) == written
    _migrate(engine, "upgrade", "0006")
    assert _rows(engine) == upgraded
    engine.dispose()


def _insert_devices(engine: Engine, profiles: dict[str, Any]) -> None:
    now = dt.datetime.now(dt.UTC)
    with engine.begin() as connection:
        for device_id, profile in profiles.items():
            connection.execute(insert(_DEVICES).values(id=device_id, clinic_id="c1", name=device_id, profile=profile,
                                                       created_at=now))


@pytest.mark.parametrize("database_url", ["sqlite", "postgresql"], indirect=True)
def test_layout_2_profiles_keep_their_meaning_in_layout_3_and_the_downgrade_keeps_it_in_layout_2(
        settings: Settings) -> None:
    """Profiles stored at revision 0006: a complete one (as RegenLab wrote them) only changes its
    version; one omitting a field whose default changed gets the old default written; a
    version-less one is read as `DeviceProfile.read_stored` reads it.  Every row means the same
    profile before and after, and after a downgrade."""
    engine = make_engine(settings)
    _migrate(engine, "upgrade", "0006")
    fitted = DeviceProfile(drive=DriveParams(friction_frame="knee", coulomb_friction_nm=0.041),
                           leg=LegParams(shank_foot_mass_kg=3.4, inertia_about_knee_kg_m2=0.27, com_distance_m=0.26),
                           patient_body_mass_kg=78.0)
    complete = fitted.model_dump(mode="json") | {"schema_version": 2}
    written = {
        "complete": complete,
        "partial": {"schema_version": 2, "drive": {"coulomb_friction_nm": 0.05}, "leg": {"shank_foot_mass_kg": 3.4}},
        "empty": {},
        "names_its_frame": {"drive": {"friction_frame": "lead_screw"}},
        "layout_1": {"schema_version": 1},
    }
    with engine.begin() as connection:
        connection.execute(text("INSERT INTO clinics (id, name, created_at) VALUES ('c1', 'North', CURRENT_TIMESTAMP)"))
    _insert_devices(engine, written)
    meaning = {device_id: DeviceProfile.read_stored(profile) for device_id, profile in written.items()}
    assert meaning["complete"] == fitted
    assert meaning["partial"].drive.friction_frame == meaning["empty"].drive.friction_frame == "knee"
    assert meaning["partial"].leg.inertia_about_knee_kg_m2 == meaning["empty"].leg.com_distance_m == 0.25
    assert meaning["names_its_frame"] == DeviceProfile()

    upgrade_to_head(engine)
    upgraded = _rows(engine)["profiles"]
    assert upgraded["complete"] == fitted.model_dump(mode="json") and upgraded["complete"]["schema_version"] == 3
    assert upgraded["partial"] == {"schema_version": 3, "drive": {"coulomb_friction_nm": 0.05, "friction_frame": "knee"},
                                   "leg": {"shank_foot_mass_kg": 3.4, "inertia_about_knee_kg_m2": 0.25,
                                           "com_distance_m": 0.25}}
    old_defaults = {"drive": {"friction_frame": "knee"}, "leg": {"inertia_about_knee_kg_m2": 0.25, "com_distance_m": 0.25}}
    assert upgraded["empty"] == {**old_defaults, "schema_version": 3}
    assert upgraded["layout_1"] == {"schema_version": 1}  # 0006 left no layout-1 row; not this step's to read
    assert upgraded["names_its_frame"] == written["names_its_frame"]
    for device_id in ("complete", "partial", "empty", "names_its_frame"):
        assert DeviceProfile.model_validate(upgraded[device_id]) == meaning[device_id], device_id
    _insert_devices(engine, {"layout_3": {"schema_version": 3}})

    _migrate(engine, "downgrade", "0006")
    downgraded = _rows(engine)["profiles"]
    assert downgraded["complete"] == complete  # a row as RegenLab wrote it comes back exactly
    assert downgraded["layout_3"] == {"schema_version": 2, "drive": {"friction_frame": "lead_screw"},
                                      "leg": {"inertia_about_knee_kg_m2": 0.30, "com_distance_m": 0.30}}
    assert DeviceProfile.read_stored(downgraded["layout_3"]) == DeviceProfile()
    for device_id in ("complete", "partial", "empty", "names_its_frame"):
        assert DeviceProfile.read_stored(downgraded[device_id]) == meaning[device_id], device_id
    upgrade_to_head(engine)
    again = _rows(engine)["profiles"]
    assert {key: value for key, value in again.items() if key != "layout_3"} == upgraded
    assert DeviceProfile.model_validate(again["layout_3"]) == DeviceProfile()
    engine.dispose()


@pytest.mark.parametrize("database_url", ["sqlite", "postgresql"], indirect=True)
def test_parameter_sets_from_before_revisions_keep_their_values_as_drafts_without_a_patient(
        settings: Settings) -> None:
    """A row of revision 0007 (no route wrote one) keeps its values through 0008, named `label`,
    a draft of no patient; the downgrade gives it back and drops the revisions 0007 cannot hold."""
    engine = make_engine(settings)
    _migrate(engine, "upgrade", "0007")
    now = dt.datetime.now(dt.UTC)
    with engine.begin() as connection:
        connection.execute(text("INSERT INTO clinics (id, name, created_at) VALUES ('c1', 'North', CURRENT_TIMESTAMP)"))
        for row_id in ("p1", "p2"):  # two rows of one name: 0008's per-patient numbering must admit them
            connection.execute(insert(_PARAMETER_SETS).values(id=row_id, clinic_id="c1", name="tuned",
                                                              revision=int(row_id[1]), params={"a": 1},
                                                              created_at=now))
    upgrade_to_head(engine)
    with engine.connect() as connection:
        rows = connection.execute(text("SELECT id, label, revision, params, status, patient_id, comment "
                                       "FROM parameter_sets ORDER BY id")).all()
    assert [(r[0], r[1], r[2], json.loads(r[3]) if isinstance(r[3], str) else r[3], r[4], r[5], r[6]) for r in rows] \
        == [("p1", "tuned", 1, {"a": 1}, "draft", None, ""), ("p2", "tuned", 2, {"a": 1}, "draft", None, "")]
    with engine.begin() as connection:
        connection.execute(text("INSERT INTO patients (id, clinic_id, code, body_mass_kg, side, created_at) "
                                "VALUES ('pa', 'c1', 'P-1', 80, 'left', CURRENT_TIMESTAMP)"))
        connection.execute(text("INSERT INTO parameter_sets (id, clinic_id, patient_id, label, revision, params, "
                                "created_at) VALUES ('r1', 'c1', 'pa', 'tuned', 1, '{}', CURRENT_TIMESTAMP)"))
    _migrate(engine, "downgrade", "0007")
    with engine.connect() as connection:
        assert set(connection.execute(select(_PARAMETER_SETS.c.id, _PARAMETER_SETS.c.name)).all()) == \
            {("p1", "tuned"), ("p2", "tuned")}
    upgrade_to_head(engine)
    engine.dispose()
