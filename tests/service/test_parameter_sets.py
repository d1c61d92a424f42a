"""Parameter sets over the API: the parameter schema, revisions (immutable, numbered per patient,
diffed field by field), their device export and import, approval and the audit trail."""

from __future__ import annotations

from fastapi.testclient import TestClient

from regenlab_schema import ControllerParams
from regenlab_schema.control import CLINICAL_RANGE, clinical_range
from service_support import Account


def test_the_parameter_schema_gives_every_field_its_unit_default_range_and_meaning(client: TestClient,
                                                                                   alice: Account) -> None:
    assert client.get("/api/parameter-schema").status_code == 401
    schema = client.get("/api/parameter-schema", headers=alice.headers).json()
    assert list(schema["properties"]) == list(ControllerParams.model_fields)
    defaults = ControllerParams().model_dump()
    for name, prop in schema["properties"].items():
        assert prop["default"] == defaults[name]
        assert prop[CLINICAL_RANGE] == [clinical_range(name).low, clinical_range(name).high]
        assert prop["x-unit"] == clinical_range(name).unit and prop["description"]
        assert prop.get("minimum", prop.get("exclusiveMinimum")) <= prop[CLINICAL_RANGE][0] < prop[CLINICAL_RANGE][1] <= prop["maximum"]
