"""The API's models come from the contracts: the drive designer's requests hold to the core's
dataclasses, its responses are the core's records, the trial responses carry the schema's
records, and every number a request or a contract carries has its label, its symbol and the
unit of its name in the OpenAPI document."""

from __future__ import annotations

import dataclasses
import tempfile
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pydantic
import pytest

from regenlab_api.api.routes import drive as drive_routes
from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.drive_schemas import (
    ControllerIn,
    EmulationIn,
    EmulationOut,
    LookupTableIn,
    LookupTableOut,
    MetricsIn,
    MetricsOut,
    RigIn,
    ScenarioIn,
    SurfaceIn,
    SurfaceOut,
    TableResolutionIn,
)
from regenlab_core.pwm import lookup
from regenlab_core.pwm.damping_emulation import DampingRig, EmulationController, EmulationScenario
from regenlab_schema import PWM_DRIVE_PRESETS
from regenlab_schema.metadata import LABEL, SYMBOL, UNIT, number_schemas, unit_of_name

Schema = dict[str, Any]

#: Contract schemas the UI draws forms, tables or plots from, whether or not a request carries them.
CONTRACTS = ("DriveParams", "LegParams", "DeviceProfile", "ControllerParams", "PwmDriveParams", "StrideRecord",
             "PhaseEnergyRecord", "AnalysisSummary", "SummaryGroup")


@pytest.fixture(scope="module")
def document() -> Iterator[Schema]:
    with tempfile.TemporaryDirectory(prefix="regenlab-openapi-") as data_dir:
        app = create_app(Settings(regenlab_data_dir=Path(data_dir), database_url=""), run_jobs=False)
        try:
            yield app.openapi()
        finally:
            app.state.services.engine.dispose()


def _base_name(component: str) -> str:
    """A component's model name: FastAPI writes `X-Input` and `X-Output` where they differ."""
    return component.removesuffix("-Input").removesuffix("-Output")


def _reachable(node: Any, components: Schema, found: set[str]) -> set[str]:
    """Names of the component schemas `node` refers to, directly or through others."""
    if isinstance(node, dict):
        ref = node.get("$ref")
        if isinstance(ref, str) and ref.rsplit("/", 1)[-1] not in found:
            name = ref.rsplit("/", 1)[-1]
            found.add(name)
            _reachable(components[name], components, found)
        for value in node.values():
            _reachable(value, components, found)
    elif isinstance(node, list):
        for value in node:
            _reachable(value, components, found)
    return found


def test_every_number_a_request_or_a_contract_carries_is_labelled(document: Schema) -> None:
    components = document["components"]["schemas"]
    bodies = [operation["requestBody"] for item in document["paths"].values() for operation in item.values()
              if isinstance(operation, dict) and "requestBody" in operation]
    names = _reachable(bodies, components, set()) | {name for name in components if _base_name(name) in CONTRACTS}
    assert {_base_name(name) for name in names} >= {*CONTRACTS, "SurfaceIn", "ScenarioIn", "PatientIn"}
    checked = 0
    for name in sorted(names):
        for field, prop in components[name].get("properties", {}).items():
            if number_schemas(prop):
                where = f"{name}.{field}"
                assert isinstance(prop.get(LABEL), str) and prop[LABEL], f"{where} has no {LABEL}"
                assert isinstance(prop.get(SYMBOL), str), f"{where} has no {SYMBOL}"
                assert prop.get(UNIT) == unit_of_name(field), f"{where}: {prop.get(UNIT)!r} is not its name's unit"
                checked += 1
    assert checked >= 80


def test_every_unit_in_the_document_is_the_unit_of_its_fields_name(document: Schema) -> None:
    units = [(f"{name}.{field}", field, prop[UNIT]) for name, schema in document["components"]["schemas"].items()
             for field, prop in schema.get("properties", {}).items() if UNIT in prop]
    assert len(units) >= 150
    for where, field, unit in units:
        assert unit == unit_of_name(field), where


def test_the_controller_parameters_are_in_the_document_with_their_ranges(document: Schema) -> None:
    properties = document["components"]["schemas"]["ControllerParams"]["properties"]
    for field, prop in properties.items():
        assert {LABEL, SYMBOL, UNIT, "default", "maximum"} <= set(prop), field
        assert {"minimum", "exclusiveMinimum"} & set(prop), field


def _kind(annotation: Any) -> str:
    """A field type in one spelling for dataclasses and pydantic models (bounds left out)."""
    if typing.get_origin(annotation) is typing.Annotated:
        return _kind(typing.get_args(annotation)[0])
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return " | ".join(sorted(_kind(arg) for arg in typing.get_args(annotation)))
    return "None" if annotation is type(None) else annotation.__name__


# (request model, core dataclass, core fields a request cannot set: the route keeps the core's default)
REQUESTS = [
    (RigIn, DampingRig, {"lever_arm_m"}),
    (ControllerIn, EmulationController, set()),
    (ScenarioIn, EmulationScenario, {"imposed_velocity_rad_s", "divergence_factor", "output_step_s",
                                     "max_solver_evaluations"}),
    (TableResolutionIn, lookup.TableAxes, {"current_min_a", "velocity_min_rad_s"}),
]


@pytest.mark.parametrize(("model", "core", "internal"), REQUESTS, ids=[model.__name__ for model, _, _ in REQUESTS])
def test_drive_requests_hold_to_the_cores_dataclasses(model: type[pydantic.BaseModel], core: type,
                                                      internal: set[str]) -> None:
    core_hints = typing.get_type_hints(core)
    expected = {field.name: _kind(core_hints[field.name]) for field in dataclasses.fields(core)
                if field.name not in internal}
    hints = typing.get_type_hints(model, include_extras=True)
    assert {name: _kind(hints[name]) for name in model.model_fields} == expected
    assert list(model.model_fields) == list(expected), "in the core's order"
    defaults = core()
    assert model().model_dump() == {name: getattr(defaults, name) for name in expected}


SHORT_SCENARIO = {"damping_nms_rad": 0.1, "damping_after_nms_rad": 1.5, "step_time_s": 0.3, "duration_s": 0.6}


@pytest.mark.parametrize(("build", "model"), [
    (lambda: drive_routes.surface_data(SurfaceIn(omega_points=11, duty_points=9, boundary_points=7, speed_points=9)),
     SurfaceOut),
    (lambda: drive_routes.metrics_data(MetricsIn()), MetricsOut),
    (lambda: drive_routes.emulation_data(EmulationIn(scenario=ScenarioIn(**SHORT_SCENARIO), locus_points=20)),
     EmulationOut),
    (lambda: lookup.table_to_dict(drive_routes.build_table(LookupTableIn(
        drive=PWM_DRIVE_PRESETS["table4.1"], resolution=TableResolutionIn(n_current=20, n_velocity=12)))),
     LookupTableOut),
], ids=["surface", "metrics", "emulation", "lookup-table"])
def test_drive_responses_are_exactly_the_documented_records(build: Any, model: type[pydantic.BaseModel]) -> None:
    body = drive_routes.orjson.loads(drive_routes.orjson.dumps(build(), option=drive_routes._JSON_OPTIONS))
    # Every field is required and no other is allowed: the keys are the model's, at every level.
    assert model.model_validate(body).model_dump(mode="json") == body
