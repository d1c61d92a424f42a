"""Documents written in an older layout keep their meaning: a device profile of layout version 1
or 2 (as a file, as the `regenlab.device` record of a log in the blob store), a feedforward table
of format version 1 and a PWM drive file load and give the same physics as their current layout.

The old names are built from `OLD_NMS_RAD` rather than written out, as the layouts module
explains; the documents are otherwise written out in full, as RegenLab wrote them."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from regenlab_core import drive
from regenlab_core.analysis import analyze
from regenlab_core.cli import main
from regenlab_core.errors import ParameterError
from regenlab_core.logio import read_trial, write_mcap
from regenlab_core.model_files import ModelFileError, load_model_file
from regenlab_core.pwm.lookup import TableAxes, build_table, lookup, table_from_dict, table_to_dict
from regenlab_core.synthetic import TrialSpec, generate_trial
from regenlab_schema import DEVICE_SCHEMA_VERSION, PWM_DRIVE_PRESETS, DeviceProfile, DriveParams, LegParams
from regenlab_schema import PwmDriveParams
from regenlab_schema.layouts import OLD_NMS_RAD
from regenlab_schema.pwm_drive import PWM_DRIVE_SCHEMA_VERSION

OLD_B = f"viscous_friction_{OLD_NMS_RAD}"

#: A device profile as RegenLab wrote it in layout version 1, with values of its own.
PROFILE_V1_JSON = json.dumps({
    "schema_version": 1,
    "drive": {
        "torque_constant_nm_per_a": 0.0112, "winding_resistance_ohm": 0.35, "transmission_alpha0": 60.5,
        "transmission_alpha1_per_rad": 24.0, "transmission_alpha2_per_rad2": -30.0, "coulomb_friction_nm": 0.041,
        OLD_B: 0.0047, "friction_current_sensitivity_nm_per_a": 0.05, "embedded_power_w": 1.4,
    },
    "leg": {"shank_foot_mass_kg": 3.4, "inertia_about_knee_kg_m2": 0.27, "com_distance_m": 0.26},
    "patient_body_mass_kg": 78.0,
    "walking_speed_scale_m_per_rad": 0.95,
})
#: The same profile in the current layout: layout 1 had no friction frame, its friction acted at the knee.
PROFILE = DeviceProfile(
    drive=DriveParams(torque_constant_nm_per_a=0.0112, winding_resistance_ohm=0.35, transmission_alpha0=60.5,
                      transmission_alpha1_per_rad=24.0, transmission_alpha2_per_rad2=-30.0, coulomb_friction_nm=0.041,
                      viscous_friction_nms_rad=0.0047, friction_current_sensitivity_nm_per_a=0.05,
                      friction_frame="knee", embedded_power_w=1.4),
    leg=LegParams(shank_foot_mass_kg=3.4, inertia_about_knee_kg_m2=0.27, com_distance_m=0.26),
    patient_body_mass_kg=78.0, walking_speed_scale_m_per_rad=0.95,
)


def test_the_current_layout_is_version_3_without_the_old_spelling() -> None:
    assert DEVICE_SCHEMA_VERSION == 3 and PROFILE.schema_version == 3
    assert OLD_NMS_RAD not in PROFILE.model_dump_json()
    assert json.loads(PROFILE.model_dump_json())["drive"]["viscous_friction_nms_rad"] == 0.0047


def test_a_version_1_profile_file_loads_as_the_same_profile(tmp_path: Path) -> None:
    path = tmp_path / "device.json"
    path.write_text(PROFILE_V1_JSON, encoding="utf-8")
    loaded = load_model_file(DeviceProfile, path, "device profile")
    assert loaded == PROFILE and loaded.drive.viscous_friction_nms_rad == 0.0047
    knee, velocity, current = np.linspace(0.0, 1.2, 25), np.linspace(-4.0, 4.0, 25), np.linspace(-2.0, 2.0, 25)
    np.testing.assert_array_equal(drive.joint_torque(knee, velocity, current, loaded.drive),
                                  drive.joint_torque(knee, velocity, current, PROFILE.drive))
    assert not np.array_equal(drive.joint_torque(knee, velocity, current, loaded.drive),
                              drive.joint_torque(knee, velocity, current, DriveParams()))


def test_a_version_1_profile_without_its_version_still_means_what_it_meant() -> None:
    unversioned = json.loads(PROFILE_V1_JSON)
    del unversioned["schema_version"]
    assert DeviceProfile.read_stored(unversioned) == PROFILE
    assert DeviceProfile.read_stored_json(json.dumps(unversioned)) == PROFILE
    assert DeviceProfile.model_validate_json(PROFILE.model_dump_json(exclude={"schema_version"})) == PROFILE


#: A layout-2 profile as a person or another program may write it, omitting fields: friction,
#: inertia and CoM distance it omits are the knee frame and 0.25, 0.25 of layout 2.
SPARSE_V2 = {"schema_version": 2, "drive": {"coulomb_friction_nm": 0.041}, "leg": {"shank_foot_mass_kg": 3.4},
             "patient_body_mass_kg": 78.0}
SPARSE_V2_MEANT = DeviceProfile(drive=DriveParams(coulomb_friction_nm=0.041, friction_frame="knee"),
                                leg=LegParams(shank_foot_mass_kg=3.4, inertia_about_knee_kg_m2=0.25,
                                              com_distance_m=0.25), patient_body_mass_kg=78.0)


def test_a_layout_2_profile_omitting_fields_whose_default_changed_keeps_the_old_defaults() -> None:
    assert DeviceProfile.model_validate(SPARSE_V2) == DeviceProfile.read_stored(SPARSE_V2) == SPARSE_V2_MEANT
    written = PROFILE.model_dump(mode="json") | {"schema_version": 2}
    lead_screw = {**written, "drive": {**written["drive"], "friction_frame": "lead_screw"}}
    assert DeviceProfile.model_validate(written) == PROFILE  # what a profile states is kept
    assert DeviceProfile.model_validate(lead_screw).drive.friction_frame == "lead_screw"
    no_leg = DeviceProfile.model_validate({"schema_version": 2, "drive": {}})
    assert (no_leg.leg.inertia_about_knee_kg_m2, no_leg.leg.com_distance_m) == (0.25, 0.25)
    assert DeviceProfile.model_validate({"schema_version": 3, "drive": {}}) == DeviceProfile()


def test_a_stored_profile_without_a_version_is_old_unless_it_names_its_friction_frame() -> None:
    old = DeviceProfile.read_stored({"leg": {"shank_foot_mass_kg": 3.4}})
    assert old.drive.friction_frame == "knee" and old.leg == LegParams(shank_foot_mass_kg=3.4,
                                                                       inertia_about_knee_kg_m2=0.25, com_distance_m=0.25)
    assert DeviceProfile.read_stored({"drive": {"friction_frame": "lead_screw"}}) == DeviceProfile()
    named = DeviceProfile.read_stored({"drive": {"friction_frame": "knee"}})
    assert named.drive.friction_frame == "knee" and named.leg == LegParams()
    # written now, in code or in a request, a profile without a version has today's defaults
    assert DeviceProfile.model_validate({}) == DeviceProfile() and DeviceProfile.read_stored({}) != DeviceProfile()


def test_filling_old_defaults_does_not_change_the_caller_s_document_and_skips_non_objects() -> None:
    document = json.loads(json.dumps(SPARSE_V2))
    DeviceProfile.model_validate(document)
    DeviceProfile.read_stored({k: v for k, v in document.items() if k != "schema_version"})
    assert document == SPARSE_V2
    with pytest.raises(ValueError, match="drive"):
        DeviceProfile.model_validate({"schema_version": 2, "drive": 7})


def test_the_caller_s_document_is_not_changed() -> None:
    document = json.loads(PROFILE_V1_JSON)
    DeviceProfile.model_validate(document)
    assert document == json.loads(PROFILE_V1_JSON)


@pytest.mark.parametrize(("document", "message"), [
    ({"schema_version": 4}, "unknown device profile schema_version 4; this RegenLab reads versions 1–3"),
    ({"schema_version": "next"}, "unknown device profile schema_version 'next'"),
    ({"schema_version": 1, "drive": {OLD_B: 0.004, "viscous_friction_nms_rad": 0.004}},
     f"has both drive.{OLD_B} .* and drive.viscous_friction_nms_rad"),
    ({"schema_version": 2, "drive": {OLD_B: 0.004}}, "Extra inputs are not permitted"),
    ({"schema_version": 3, "drive": {OLD_B: 0.004}}, "Extra inputs are not permitted"),
])
def test_unknown_versions_and_ambiguous_names_are_errors(document: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DeviceProfile.model_validate(document)


def test_an_unknown_version_in_a_file_is_named_with_the_file(tmp_path: Path) -> None:
    path = tmp_path / "future.json"
    path.write_text('{"schema_version": 9, "drive": {"gearbox": {}}}', encoding="utf-8")
    with pytest.raises(ModelFileError, match=r"future\.json: field \(top level\): .*schema_version 9.*versions 1–3"):
        load_model_file(DeviceProfile, path, "device profile")


def _with_device_record(log: bytes, profile_json: str) -> bytes:
    """`log` written again, message for message, with `profile_json` as its `regenlab.device` record."""
    out = io.BytesIO()
    writer = Writer(out, compression=CompressionType.ZSTD)
    writer.start(profile="", library="regenlab")
    writer.add_metadata("regenlab.device", {"profile": profile_json})
    channels: dict[int, int] = {}
    for schema, channel, message in make_reader(io.BytesIO(log)).iter_messages(log_time_order=False):
        if channel.id not in channels:
            schema_id = 0 if schema is None else writer.register_schema(schema.name, schema.encoding, schema.data)
            channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schema_id,
                                                           dict(channel.metadata))
        writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time,
                           message.sequence)
    writer.finish()
    return out.getvalue()


def test_a_log_with_a_version_1_device_record_is_analysed_as_before() -> None:
    trial = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=4, switch_every=2, seed=5), device=PROFILE)
    current = io.BytesIO()
    write_mcap(current, trial.samples)
    old = _with_device_record(current.getvalue(), PROFILE_V1_JSON)
    assert OLD_B.encode() in old and OLD_B.encode() not in current.getvalue()
    read_old, read_current = read_trial(io.BytesIO(old)), read_trial(io.BytesIO(current.getvalue()))
    assert read_old.device == read_current.device == PROFILE
    analysed_old, analysed_current = analyze(read_old).to_dict(), analyze(read_current).to_dict()
    assert len(analysed_old["strides"]) == len(analysed_current["strides"]) == 4
    assert analysed_old == analysed_current
    defaults = analyze(read_trial(io.BytesIO(current.getvalue()), device=DeviceProfile())).to_dict()
    assert defaults["strides"] != analysed_current["strides"]  # the profile's values do matter


def test_a_log_with_a_sparse_layout_2_or_version_less_device_record_keeps_the_old_defaults() -> None:
    trial = generate_trial(TrialSpec(speeds_m_s=(1.0,), strides_per_speed=2, switch_every=2, seed=5))
    current = io.BytesIO()
    write_mcap(current, trial.samples)
    assert read_trial(io.BytesIO(current.getvalue())).device == DeviceProfile()
    sparse = _with_device_record(current.getvalue(), json.dumps(SPARSE_V2))
    assert read_trial(io.BytesIO(sparse)).device == SPARSE_V2_MEANT
    unversioned = {key: value for key, value in SPARSE_V2.items() if key != "schema_version"}
    assert read_trial(io.BytesIO(_with_device_record(current.getvalue(), json.dumps(unversioned)))).device == \
        SPARSE_V2_MEANT


def test_the_cli_reads_a_sparse_layout_2_profile_with_the_old_defaults(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sparse, meant = tmp_path / "sparse.json", tmp_path / "meant.json"
    sparse.write_text(json.dumps(SPARSE_V2), encoding="utf-8")
    meant.write_text(SPARSE_V2_MEANT.model_dump_json(), encoding="utf-8")
    capsys.readouterr()
    reports = []
    for profile in (sparse, meant):
        assert main(["simulate", "--speeds", "1.0", "--device", str(profile), "--json"]) == 0
        reports.append(orjson.loads(capsys.readouterr().out))
    assert reports[0] == reports[1]
    assert main(["simulate", "--speeds", "1.0", "--json"]) == 0
    assert orjson.loads(capsys.readouterr().out) != reports[0]  # the defaults of today differ


def test_the_cli_analyses_a_csv_with_a_version_1_profile_as_with_the_current_one(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "walk.csv"
    assert main(["generate-trial", "--out", str(csv), "--speeds", "1.0", "--strides", "3", "--seed", "2"]) == 0
    old, new = tmp_path / "old.json", tmp_path / "new.json"
    old.write_text(PROFILE_V1_JSON, encoding="utf-8")
    new.write_text(PROFILE.model_dump_json(), encoding="utf-8")
    capsys.readouterr()
    reports = []
    for profile in (old, new):
        assert main(["analyze", str(csv), "--device", str(profile), "--json"]) == 0
        reports.append(orjson.loads(capsys.readouterr().out))
    assert len(reports[0]["strides"]) == 3
    assert reports[0] == reports[1]


def _as_format_1(data: dict[str, object]) -> dict[str, object]:
    """A feedforward table export as format version 1 wrote it: the report's damping errors
    spelled with the old unit name."""
    report = data["report"]
    assert isinstance(report, dict)
    old_report = {**report, **{branch: {key.replace("_nms_rad", f"_{OLD_NMS_RAD}"): value
                                        for key, value in report[branch].items()} for branch in ("table", "plane")}}
    return {**data, "format_version": 1, "report": old_report}


def test_a_format_1_feedforward_table_loads_with_the_same_lookup_and_report() -> None:
    table = build_table(PWM_DRIVE_PRESETS["table3.2"], TableAxes(n_current=60, n_velocity=30))
    current = orjson.loads(orjson.dumps(table_to_dict(table)))
    assert current["format_version"] == 2
    old = orjson.loads(orjson.dumps(_as_format_1(current)))
    assert f"max_abs_damping_error_{OLD_NMS_RAD}" in old["report"]["table"]
    loaded = table_from_dict(old)
    assert loaded.report == table_from_dict(current).report == table.report
    rng = np.random.default_rng(8)
    i, w = rng.uniform(0, 2.2, 300), rng.uniform(0, 1300, 300)
    np.testing.assert_array_equal(lookup(loaded, i, w), lookup(table_from_dict(current), i, w))
    with pytest.raises(ParameterError, match="version 1–2"):
        table_from_dict({**current, "format_version": 3})


def test_pwm_drive_files_keep_layout_version_1(tmp_path: Path) -> None:
    """No field of the PWM drive set was renamed, so its files keep version 1 and load as they were."""
    assert PWM_DRIVE_SCHEMA_VERSION == 1
    written_before = {
        "schema_version": 1, "name": "bench", "winding_resistance_ohm": 0.5, "torque_constant_nm_per_a": 0.0105,
        "inductance_h": 2.83e-05, "supply_voltage_v": 24.0, "supply_resistance_ohm": 0.1,
        "switch_on_resistance_ohm": 0.0081, "diode_forward_voltage_v": 0.65, "diode_resistance_ohm": 0.0182,
        "pwm_frequency_hz": 45000.0, "gear_ratio": 1.0,
    }
    assert set(written_before) == set(PwmDriveParams.model_fields)
    path = tmp_path / "motor.json"
    path.write_text(json.dumps(written_before), encoding="utf-8")
    loaded = load_model_file(PwmDriveParams, path, "motor parameter file")
    assert loaded.model_dump() == written_before
    assert loaded.winding_short_circuit_damping_nms_rad == pytest.approx(0.0105**2 / 0.5, rel=1e-15)


REPO = Path(__file__).resolve().parents[2]
SOURCES = ("README.md", "schema", "worker", "backend", "frontend/src", "tests", "benchmarks", "scripts", "tools", "deploy")
WRITTEN_MIGRATIONS = REPO / "backend" / "regenlab_api" / "migrations" / "versions"


def test_nothing_but_the_migrations_already_written_spells_the_old_unit() -> None:
    """One spelling per unit: the old one survives only in migrations already written (and as
    `OLD_NMS_RAD`, for reading old layouts)."""
    old = [OLD_NMS_RAD, "Nms" + "PerRad", "Nms Per" + " Rad"]
    files = [path for top in SOURCES for path in ([REPO / top] if (REPO / top).is_file() else
                                                  (REPO / top).rglob("*"))
             if path.is_file() and WRITTEN_MIGRATIONS not in path.parents and "__pycache__" not in path.parts]
    assert len(files) > 200
    spelled = [str(path.relative_to(REPO)) for path in files
               if any(word.encode() in path.read_bytes() for word in old)]
    assert spelled == []
