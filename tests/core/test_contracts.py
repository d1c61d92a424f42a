"""The contracts are defined once: the generated JSON Schemas are current, the core's stride
records and summary are the schema's records field for field, and every number of a contract
carries a label, a symbol and the unit its name ends in."""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from typing import Any

import pydantic
import pytest

from regenlab_core.analysis import analyze
from regenlab_core.gait import PHASES
from regenlab_core.strides import PhaseEnergy
from regenlab_core.strides import StrideRecord as CoreStrideRecord
from regenlab_core.summary import summary_fields
from regenlab_schema import (
    AnalysisSummary,
    ControllerParams,
    DeviceProfile,
    DriveParams,
    LegParams,
    PhaseEnergyRecord,
    PwmDriveParams,
    StridePhases,
    StrideRecord,
    TrialAnalysisRecord,
)
from regenlab_schema import json_schemas
from regenlab_schema.log_models import SCHEMA_DIR, SCHEMA_FILES
from regenlab_schema.metadata import LABEL, SYMBOL, UNIT, labelled, number_schemas, unit_of_name
from signals import gait_trial

Schema = dict[str, Any]

#: Every model whose numbers a form, a table or a plot shows.
CONTRACTS = [DriveParams, LegParams, DeviceProfile, ControllerParams, PwmDriveParams, StrideRecord, PhaseEnergyRecord,
             AnalysisSummary, TrialAnalysisRecord]


def _properties(schema: Schema) -> list[tuple[str, str, Schema]]:
    """(model, field, property schema) of the root and every `$defs` model."""
    objects = [(str(schema.get("title")), schema), *schema.get("$defs", {}).items()]
    return [(model, name, prop) for model, node in objects for name, prop in node.get("properties", {}).items()]


@pytest.mark.parametrize("title", list(json_schemas.GENERATED))
def test_generated_json_schemas_are_current(title: str) -> None:
    assert (SCHEMA_DIR / SCHEMA_FILES[title]).read_text(encoding="utf-8") == json_schemas.text_of(title), (
        f"{SCHEMA_FILES[title]} is stale: run python -m regenlab_schema.json_schemas")


def test_the_generator_checks_the_files_it_writes() -> None:
    assert json_schemas.main(["--check"]) == 0


@pytest.mark.parametrize("model", CONTRACTS, ids=[model.__name__ for model in CONTRACTS])
def test_every_number_has_a_label_a_symbol_and_the_unit_of_its_name(model: type[pydantic.BaseModel]) -> None:
    numbers = [(where, name, prop) for where, name, prop in _properties(model.model_json_schema())
               if number_schemas(prop)]
    assert numbers
    for where, name, prop in numbers:
        assert isinstance(prop.get(LABEL), str) and prop[LABEL].strip(), f"{where}.{name} has no {LABEL}"
        assert isinstance(prop.get(SYMBOL), str), f"{where}.{name} has no {SYMBOL}"
        assert prop.get(UNIT) == unit_of_name(name), f"{where}.{name}: {prop.get(UNIT)!r} is not its name's unit"
        for number in number_schemas(prop):
            assert number.get(UNIT, prop[UNIT]) == prop[UNIT], f"{where}.{name}: its quantity type has another unit"


@pytest.mark.parametrize("model", [DriveParams, LegParams, DeviceProfile, ControllerParams, PwmDriveParams])
def test_a_parameter_sets_numbers_carry_their_range_beside_label_and_unit(model: type[pydantic.BaseModel]) -> None:
    for name, prop in model.model_json_schema()["properties"].items():
        if prop.get("type") == "number":
            assert {LABEL, SYMBOL, UNIT, "maximum", "default"} <= set(prop), name
            assert {"minimum", "exclusiveMinimum"} & set(prop), name


def test_every_control_parameter_has_a_clinical_range_inside_its_bounds_around_its_default() -> None:
    from regenlab_schema.control import CLINICAL_RANGE, clinical_range, outside_clinical_range
    from regenlab_schema.quantities import bounds_of

    hints = typing.get_type_hints(ControllerParams, include_extras=True)
    properties = ControllerParams.model_json_schema()["properties"]
    assert outside_clinical_range(ControllerParams()) == []  # Table 5.3 is a clinical set
    for name, prop in properties.items():
        low, high = prop[CLINICAL_RANGE]
        physical, clinical = bounds_of(hints[name]), clinical_range(name)
        assert (clinical.low, clinical.high, clinical.unit) == (low, high, prop[UNIT]), name
        assert low < high and low in physical and high in physical, name
        assert (physical.low, physical.high) != (low, high), f"{name}: the clinical range is the physical one"
        assert low <= prop["default"] <= high, name
        assert prop["description"] and "\n" not in prop["description"], name
    just_outside = ControllerParams(flexion_gamma1_nms_rad_per_m_s=clinical_range("flexion_gamma1_nms_rad_per_m_s").high
                                    + 1e-9)
    assert [name for name, _value, _range in outside_clinical_range(just_outside)] == ["flexion_gamma1_nms_rad_per_m_s"]


@pytest.mark.parametrize(("name", "unit"), [
    ("torque_constant_nm_per_a", "N·m/A"), ("winding_resistance_ohm", "Ω"), ("inductance_h", "H"),
    ("pwm_frequency_hz", "Hz"), ("omega_rad_s", "rad/s"), ("extension_delta1_rad_per_m_s", "rad/(m/s)"),
    ("flexion_gamma1_nms_rad_per_m_s", "(N·m·s/rad)/(m/s)"), ("stance_beta1_s_per_m", "s/m"),
    ("integral_gain_per_a_s", "1/(A·s)"), ("inertia_kg_m2", "kg·m²"), ("transmission_alpha2_per_rad2", "1/rad²"),
    ("axial_force_f0_n", "N"), ("t_s", "s"), ("gear_ratio", "1"), ("n", "1"), ("n_current", "1"),
])
def test_unit_of_name_reads_the_suffix(name: str, unit: str) -> None:
    assert unit_of_name(name) == unit


def test_labelling_a_field_a_model_does_not_have_fails_at_schema_time() -> None:
    class Renamed(pydantic.BaseModel):
        model_config = pydantic.ConfigDict(json_schema_extra=labelled(old_name_s=("old", "t")))
        new_name_s: float

    with pytest.raises(TypeError, match="Renamed labels fields it does not have: old_name_s"):
        Renamed.model_json_schema()


def _kind(annotation: Any) -> str:
    """A field type in one spelling for dataclasses and pydantic models (tuples are lists)."""
    args = typing.get_args(annotation)
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(sorted(_kind(arg) for arg in args))
    if origin in (list, tuple):
        return f"list[{_kind(args[0])}]"
    if origin is dict:
        return f"dict[{_kind(args[0])}, {_kind(args[1])}]"
    return "None" if annotation is type(None) else annotation.__name__


def _fields(record: type) -> dict[str, str]:
    if dataclasses.is_dataclass(record):
        hints = typing.get_type_hints(record)
        return {field.name: _kind(hints[field.name]) for field in dataclasses.fields(record)}
    return {name: _kind(info.annotation) for name, info in record.model_fields.items()}


@pytest.mark.parametrize(("core", "contract"), [(CoreStrideRecord, StrideRecord), (PhaseEnergy, PhaseEnergyRecord)],
                         ids=["StrideRecord", "PhaseEnergy"])
def test_the_cores_records_are_the_schemas_field_for_field(core: type, contract: type[pydantic.BaseModel]) -> None:
    core_fields, contract_fields = _fields(core), _fields(contract)
    if core is CoreStrideRecord:  # the phases: a dict keyed by phase in the core, one field per phase in the schema
        assert core_fields.pop("phases") == "dict[str, PhaseEnergy]" and contract_fields.pop("phases") == "StridePhases"
        assert list(StridePhases.model_fields) == list(PHASES)
    assert list(core_fields.items()) == list(contract_fields.items())


def test_the_cores_summary_is_an_analysis_summary() -> None:
    samples, _ = gait_trial([1.1, 0.5, 1.05, 1.1, 2.8, 1.0], controllers=["baseline", "optimized_swing"] * 3)
    summary = json.loads(json.dumps(analyze(samples).to_dict()["summary"]))
    record = AnalysisSummary.model_validate(summary, strict=True)
    assert record.model_dump() == summary
    assert record.n_excluded == 2 and set(record.controllers) == {"baseline", "optimized_swing"}
    for controller in record.controllers.values():
        for group in [controller.overall, *controller.speed_bins.values()]:
            assert list(group.mean) == list(group.sd) == list(summary_fields())
