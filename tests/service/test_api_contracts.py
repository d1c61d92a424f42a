"""The API's models come from the contracts: the drive designer's requests hold to the core's
dataclasses and its responses are the core's records."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

import pydantic
import pytest

from regenlab_api.api.routes import drive as drive_routes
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
    hints = typing.get_type_hints(core)
    expected = {field.name: _kind(hints[field.name]) for field in dataclasses.fields(core) if field.name not in internal}
    hints = typing.get_type_hints(model, include_extras=True)
    assert {name: _kind(hints[name]) for name in model.model_fields} == expected
    assert list(model.model_fields) == list(expected), "in the core's order"
    defaults = core()
    assert model().model_dump() == {name: getattr(defaults, name) for name in expected}


SHORT_SCENARIO = {"damping_nms_per_rad": 0.1, "damping_after_nms_per_rad": 1.5, "step_time_s": 0.3, "duration_s": 0.6}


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
