"""The log contract's JSON Schemas agree with the pydantic models, the TypeScript output and
the messages RegenLab writes."""

from __future__ import annotations

import io
from typing import Any

import jsonschema
import numpy as np
import orjson
import pydantic
import pytest
from mcap.reader import make_reader
from referencing import Registry, Resource

from regenlab_core.logio import McapLayout, write_mcap
from regenlab_core.samples import OPTIONAL_NUMERIC_FIELDS, OPTIONAL_TEXT_FIELDS, REQUIRED_FIELDS, TrialSamples
from regenlab_schema import (
    ControllerParams,
    DeviceProfile,
    DriveParams,
    LegParams,
    PhaseEnergyRecord,
    ProsthesisState,
    PwmDriveParams,
    ProsthesisStateBlock,
    StridePhases,
    StrideRecord,
    TrialAnalysisRecord,
    load_schema,
)
from regenlab_schema import typescript
from regenlab_schema.log_models import SCHEMA_FILES, schema_bytes
from regenlab_schema.metadata import UNIT

Schema = dict[str, Any]

# (pydantic model, schema title, path of the object schema inside that file)
PAIRS = [
    (ProsthesisState, "ProsthesisState", ()),
    (ProsthesisStateBlock, "ProsthesisStateBlock", ()),
    (DeviceProfile, "DeviceProfile", ()),
    (DriveParams, "DeviceProfile", ("$defs", "DriveParams")),
    (LegParams, "DeviceProfile", ("$defs", "LegParams")),
    (StrideRecord, "StrideRecord", ()),
    (PhaseEnergyRecord, "StrideRecord", ("$defs", "PhaseEnergyRecord")),
    (StridePhases, "StrideRecord", ("$defs", "StridePhases")),
    (TrialAnalysisRecord, "StrideRecord", ("$defs", "TrialAnalysisRecord")),
    (PwmDriveParams, "PwmDriveParams", ()),
]


def _types(node: Schema, root_title: str) -> frozenset[str]:
    """A property's type as a set of names: primitives, array<...>, or referenced schema titles."""
    if "$ref" in node:
        ref = node["$ref"]
        return frozenset({root_title if ref == "#" else ref.rsplit("/", 1)[-1]})
    if "anyOf" in node:
        return frozenset().union(*(_types(option, root_title) for option in node["anyOf"]))
    kind = node.get("type", "any")
    if kind == "array":
        return frozenset(f"array<{t}>" for t in _types(node.get("items", {}), root_title))
    return frozenset(kind if isinstance(kind, list) else [kind])


def _shape(node: Schema, root_title: str, optional_means_absent: bool) -> dict[str, tuple[frozenset[str], bool]]:
    required = set(node.get("required", []))
    shape = {}
    for name, prop in node["properties"].items():
        types = _types(prop, root_title)
        if optional_means_absent and name not in required and prop.get("default", 0) is None:
            types = types - {"null"}  # a pydantic None default stands for "field absent"
        shape[name] = (types, name in required)
    return shape


def _object_schema(title: str, path: tuple[str, ...]) -> Schema:
    node = load_schema(title)
    for key in path:
        node = node[key]
    return node


@pytest.mark.parametrize(("model", "title", "path"), PAIRS, ids=[m.__name__ for m, _, _ in PAIRS])
def test_pydantic_models_match_json_schemas(model: type[pydantic.BaseModel], title: str, path: tuple[str, ...]) -> None:
    root_title = load_schema(title)["title"]
    expected = _shape(_object_schema(title, path), root_title, optional_means_absent=False)
    generated = model.model_json_schema(ref_template="#/$defs/{model}")
    got = _shape(generated, model.__name__ if model is StrideRecord else root_title, optional_means_absent=True)
    if model is TrialAnalysisRecord:  # the file's root is StrideRecord, referenced as "#"
        got = {k: (frozenset(t.replace("StrideRecord", root_title) for t in v), r) for k, (v, r) in got.items()}
    assert got == expected


_BOUND_KEYS = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")


def _bounds(node: Schema) -> dict[str, dict[str, float]]:
    """Each property's numeric bounds, by property name."""
    return {name: {key: float(prop[key]) for key in _BOUND_KEYS if key in prop}
            for name, prop in node["properties"].items()}


@pytest.mark.parametrize(("model", "title", "path"), PAIRS, ids=[m.__name__ for m, _, _ in PAIRS])
def test_json_schema_bounds_are_the_models(model: type[pydantic.BaseModel], title: str, path: tuple[str, ...]) -> None:
    assert _bounds(_object_schema(title, path)) == _bounds(model.model_json_schema())


@pytest.mark.parametrize("model", [DriveParams, LegParams, DeviceProfile, PwmDriveParams, ControllerParams])
def test_every_number_of_a_parameter_set_is_bounded(model: type[pydantic.BaseModel]) -> None:
    for name, prop in model.model_json_schema()["properties"].items():
        if prop.get("type") == "number":
            assert {"minimum", "exclusiveMinimum"} & set(prop) and "maximum" in prop, name


@pytest.mark.parametrize(("model", "changes", "field"), [
    (LegParams, {"com_distance_m": 1e200}, "com_distance_m"),
    (DriveParams, {"torque_constant_nm_per_a": 5e-324}, "torque_constant_nm_per_a"),
    (DriveParams, {"winding_resistance_ohm": float("nan")}, "winding_resistance_ohm"),
    (PwmDriveParams, {"inductance_h": float("inf")}, "inductance_h"),
    (ControllerParams, {"baseline_extension_time_constant_s": 1e-300}, "baseline_extension_time_constant_s"),
])
def test_a_value_outside_its_bounds_is_a_validation_error_naming_value_and_range(
        model: type[pydantic.BaseModel], changes: dict[str, float], field: str) -> None:
    with pytest.raises(pydantic.ValidationError) as raised:
        model.model_validate(changes)
    (error,) = raised.value.errors()
    assert error["loc"] == (field,)
    assert error["msg"].startswith(f"{changes[field]!r} is outside the allowed range ")


def test_a_transmission_parabola_dipping_below_a_gear_ratio_is_refused() -> None:
    # at least 0.01 at 0°, 45° and 90° (the points once checked), 0.0065 at its vertex θ = 0.75 rad
    dipping = {"transmission_alpha0": 5.0, "transmission_alpha1_per_rad": -13.315,
               "transmission_alpha2_per_rad2": 8.876}
    with pytest.raises(pydantic.ValidationError, match=r"must stay within \[0.01, 10000\] over 0–90°"):
        DriveParams(**dipping)


def test_state_schema_fields_are_the_sample_field_lists() -> None:
    state = load_schema("ProsthesisState")
    assert list(state["properties"]) == [*REQUIRED_FIELDS, *OPTIONAL_NUMERIC_FIELDS[:5], *OPTIONAL_TEXT_FIELDS,
                                         *OPTIONAL_NUMERIC_FIELDS[5:]]
    assert state["required"] == list(REQUIRED_FIELDS)
    block = load_schema("ProsthesisStateBlock")
    assert set(block["properties"]) == {"t_s", *state["properties"]}
    assert block["required"] == ["t_s", *REQUIRED_FIELDS]


def _walk(node: Any, path: str = "") -> list[tuple[str, Schema]]:
    """Every named property schema, anywhere in a schema document."""
    found: list[tuple[str, Schema]] = []
    if isinstance(node, dict):
        for name, prop in node.get("properties", {}).items():
            found.append((f"{path}.{name}", prop))
            found += _walk(prop, f"{path}.{name}")
        for name, sub in node.get("$defs", {}).items():
            found += _walk(sub, f"{path}.$defs.{name}")
    return found


@pytest.mark.parametrize("title", list(SCHEMA_FILES))
def test_every_field_has_a_description_and_numbers_a_unit(title: str) -> None:
    schema = load_schema(title)
    jsonschema.Draft202012Validator.check_schema(schema)
    props = _walk(schema)
    assert props
    for path, prop in props:
        assert prop.get("description"), path
        leaf = _types(prop, schema["title"]) - {"null"}
        if leaf & {"number", "integer", "array<number>", "array<integer>"}:
            assert prop.get(UNIT), f"{path} is numeric and has no unit"


def test_typescript_output_is_current_and_complete() -> None:
    text = typescript.generate()
    assert typescript.TS_PATH.read_bytes() == text.encode("utf-8")
    assert text.startswith("// Generated") and "do not edit" in text.splitlines()[0]
    for title in SCHEMA_FILES:
        schema = load_schema(title)
        for name in [schema["title"], *schema.get("$defs", {})]:
            assert f"export interface {name} {{" in text
    assert "  knee_angle_rad: number;" in text and "  thigh_angle_rad?: number;" in text
    assert "  regen_efficiency: number | null;" in text
    assert "  strides: StrideRecord[];" in text and "  gait_phase?: string[];" in text


def _trial(n: int = 400) -> TrialSamples:
    rng = np.random.default_rng(3)
    t_s = (10_000_000_000 + np.arange(n) * 2_000_000) / 1e9
    signals: dict[str, np.ndarray] = {name: rng.normal(size=n) for name in REQUIRED_FIELDS}
    signals["thigh_angle_rad"] = rng.normal(size=n)
    signals["gait_phase"] = np.array(["stance_support", "swing_flexion"] * (n // 2), dtype=object)
    return TrialSamples(t_s=t_s, signals=signals)


def test_written_messages_validate_against_the_schema_stored_in_the_log() -> None:
    buffer = io.BytesIO()
    write_mcap(buffer, _trial(), McapLayout(encoding="both", block_samples=50))
    buffer.seek(0)
    counts = {"regenlab.ProsthesisState": 0, "regenlab.ProsthesisStateBlock": 0}
    validators: dict[str, jsonschema.Draft202012Validator] = {}
    for schema, channel, message in make_reader(buffer).iter_messages():
        assert schema is not None and schema.encoding == "jsonschema"
        title = schema.name.removeprefix("regenlab.")
        assert schema.data == schema_bytes(title)
        assert channel.message_encoding == "json" and channel.metadata == {"schema_version": "1"}
        validator = validators.setdefault(title, jsonschema.Draft202012Validator(orjson.loads(schema.data)))
        payload = orjson.loads(message.data)
        validator.validate(payload)
        (ProsthesisState if title == "ProsthesisState" else ProsthesisStateBlock).model_validate(payload)
        counts[schema.name] += 1
    assert counts == {"regenlab.ProsthesisState": 200, "regenlab.ProsthesisStateBlock": 4}


def _sample() -> dict[str, Any]:
    return {name: 0.1 * i for i, name in enumerate(REQUIRED_FIELDS)} | {"gait_phase": "swing_flexion"}


@pytest.mark.parametrize("name", REQUIRED_FIELDS)
def test_schema_and_model_agree_on_a_missing_required_field(name: str) -> None:
    validator = jsonschema.Draft202012Validator(load_schema("ProsthesisState"))
    payload = _sample()
    assert validator.is_valid(payload)
    del payload[name]
    assert not validator.is_valid(payload)
    with pytest.raises(pydantic.ValidationError, match=name):
        ProsthesisState.model_validate(payload)


@pytest.mark.parametrize(("name", "value"), [("knee_angle_rad", "0.3"), ("axial_force_n", True),
                                             ("gait_phase", 3), ("motor_velocity_rad_s", [1.0])])
def test_schema_and_model_agree_on_a_wrong_type(name: str, value: Any) -> None:
    payload = _sample() | {name: value}
    assert not jsonschema.Draft202012Validator(load_schema("ProsthesisState")).is_valid(payload)
    with pytest.raises(pydantic.ValidationError):
        ProsthesisState.model_validate(payload)


def _phase(duration_s: float) -> dict[str, float]:
    return {"duration_s": duration_s, "joint_mech_j": -4.0, "motor_mech_j": -3.0, "electrical_j": -2.0,
            "battery_j": -1.5}


def _stride(**changes: Any) -> dict[str, Any]:
    stride = {
        "index": 0, "t_start_s": 1.0, "t_end_s": 2.1, "duration_s": 1.1, "swing_duration_s": 0.45,
        "walking_speed_m_s": 1.2, "peak_flexion_rad": 1.05, "terminal_swing_velocity_rad_s": -0.2,
        "controller": "baseline", "joint_mech_j": -10.0, "motor_mech_j": -8.0, "electrical_j": -5.0,
        "battery_j": -3.0, "clutch_j": 0.4, "embedded_j": 1.32, "regen_efficiency": 0.5,
        "reverse_drive_efficiency": 0.8, "motor_efficiency": None, "flags": ["long"],
        "phases": {key: _phase(0.2) for key in ("stance_support", "stance_flexion", "swing_flexion",
                                                  "swing_extension")},
    }
    return stride | changes


def test_stride_record_schema_and_model_accept_and_reject_the_same_records() -> None:
    root = load_schema("StrideRecord")
    validator = jsonschema.Draft202012Validator(root)
    registry = Registry().with_resource("urn:regenlab:stride", Resource.from_contents(root))
    trial_validator = jsonschema.Draft202012Validator({"$ref": "urn:regenlab:stride#/$defs/TrialAnalysisRecord"},
                                                      registry=registry)
    good = _stride()
    assert validator.is_valid(good)
    assert StrideRecord.model_validate(good).phases.swing_flexion.duration_s == 0.2
    trial = {"strides": [good], "summary": {"energy": {"electrical_j": -5.0}}, "warnings": []}
    assert trial_validator.is_valid(trial)
    TrialAnalysisRecord.model_validate(trial)
    assert not trial_validator.is_valid({**trial, "strides": [_stride(index="0")]})
    phases_missing_one = {k: v for k, v in good["phases"].items() if k != "swing_extension"}
    for bad in (_stride(regen_efficiency="0.5"), _stride(index=1.5), _stride(flags="short"),
                _stride(phases=phases_missing_one), {k: v for k, v in good.items() if k != "battery_j"}):
        assert not validator.is_valid(bad)
        with pytest.raises(pydantic.ValidationError):
            StrideRecord.model_validate(bad)


def test_default_device_profile_validates_against_device_schema() -> None:
    validator = jsonschema.Draft202012Validator(load_schema("DeviceProfile"))
    assert validator.is_valid(orjson.loads(DeviceProfile().model_dump_json()))
    assert not validator.is_valid({"drive": {"winding_resistance_ohm": -1.0}})
    assert not validator.is_valid({"patient_mass": 80.0})
