"""Property-based fuzzing of the whole HTTP API with schemathesis: no input gives a 5xx.

Schemathesis reads the app's own OpenAPI document and sends every operation (one test item
each) requests made from it, valid and invalid (its coverage phase: each bound, each enum
value, missing and extra fields, wrong types, unexpected methods; then Hypothesis-generated
ones), in-process over ASGI.  Every request is authenticated as an admin, the broadest role,
and the clinic already holds a patient, a device and an analysed real trial (with its
finished job), so path ids (and the trial ids of a comparison's groups) hit real objects half
of the time.  The run is derandomized and
bounded (`CONFIG`): about 3,300 requests, under two minutes of CPU in all (one item per
operation, so `pytest -n 2` spreads them over both cores).

Checked: no 5xx, and every response body of a documented status and media type matches its
schema (the successful ones; error responses are problem+json, which the OpenAPI document
does not describe, so status-code and content-type conformance are not checked).

It runs on SQLite only: the database layer is tested on both elsewhere, and what the fuzz
looks for (unhandled inputs) does not depend on it.
"""

from __future__ import annotations

import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi import FastAPI
from fastapi.testclient import TestClient
from schemathesis import Case
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance
from schemathesis.config import SchemathesisConfig
from service_support import Account, TrialLog, analyze_into_db, make_account, upload

from regenlab_api import crud
from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.db import session_scope
from regenlab_api.jobs import store
from regenlab_api.jobs.attempts import run_in_process
from regenlab_api.services import Services

#: Schemathesis settings (its `schemathesis.toml` format).  Derandomized: the same cases every
#: run.  The drive designer's computations cost up to a few seconds per valid request (a damping
#: emulation about 4 s), so they get fewer generated cases, and the emulation no coverage phase
#: (its 300 boundary cases would take 5 minutes); everything else is cheap.
CONFIG = """
suppress-health-check = ["all"]

[generation]
deterministic = true
database = "none"
max-examples = 100

[[operations]]
include-path-regex = "^/api/drive/(surface|metrics|lookup-table)$"
generation.max-examples = 20

[[operations]]
include-path-regex = "^/api/actuator/(evaluate|viewer)$"
generation.max-examples = 20

[[operations]]
include-path-regex = "^/api/drive/emulation$"
generation.max-examples = 30
phases.coverage.enabled = false
"""


@pytest.fixture
def database_url(tmp_path: Path) -> str:
    """SQLite only (overrides the SQLite + PostgreSQL parametrisation of `service_support`)."""
    return f"sqlite:///{tmp_path / 'regenlab.db'}"


@dataclass(frozen=True)
class FuzzTarget:
    """Who calls (an admin of the fuzz clinic) and the ids of the clinic's real objects."""

    services: Services
    admin: Account
    ids: dict[str, str]

    def aim(self, case: Case) -> None:
        """Half of the cases (chosen by the generated ids, so the same each run) ask for the real
        objects instead of the generated ids: in the path, and as the trials of a comparison's
        groups (a non-empty list of ids becomes the real trial)."""
        if case.path_parameters and zlib.crc32(repr(sorted(case.path_parameters.items())).encode()) % 2:
            case.path_parameters.update({name: self.ids[name] for name in case.path_parameters if name in self.ids})
        if isinstance(case.body, dict) and zlib.crc32(repr(case.body).encode()) % 2:
            for group in (case.body.get("a"), case.body.get("b")):
                if isinstance(group, dict) and isinstance(group.get("trial_ids"), list) and group["trial_ids"]:
                    group["trial_ids"] = [self.ids["trial_id"]]

    def headers_for(self, case: Case) -> dict[str, str]:
        """The admin's bearer token; logout gets a fresh one, so that it ends only that token."""
        if case.operation.path != "/api/auth/logout":
            return self.admin.headers
        with session_scope(self.services.session_factory) as session:
            user = crud.find_user(session, email=self.admin.email)
            assert user is not None
            return {"Authorization": f"Bearer {crud.issue_token(session, user=user, ttl_s=3600)}"}


def _real_objects(client: TestClient, services: Services, admin: Account, log: TrialLog) -> dict[str, str]:
    """A patient, a device, an analysed trial whose job has finished and a finished actuator BBO
    run: the path ids to try."""
    patient = client.post("/api/patients", json={"code": "FZ-1", "body_mass_kg": 80.0, "side": "left"},
                          headers=admin.headers).json()
    device = client.post("/api/devices", json={"name": "fuzz knee"}, headers=admin.headers).json()
    uploaded = upload(client, admin, log.content, patient_id=patient["id"], device_id=device["id"])
    assert uploaded.status_code == 202, uploaded.text
    trial = uploaded.json()
    analyze_into_db(services, trial["trial_id"])
    with session_scope(services.session_factory) as session:
        store.mark_succeeded(session, trial["job_id"])  # a finished job: its event stream ends
    run = client.post("/api/actuator/optimizations", json={"population": 10, "generations": 3},
                      headers=admin.headers).json()
    claimed = store.claim(services.session_factory, run["id"], "fuzz", lease_s=120.0)
    assert claimed is not None and run_in_process(services.session_factory, claimed, services.settings) == "succeeded"
    return {"patient_id": patient["id"], "device_id": device["id"], "trial_id": trial["trial_id"],
            "job_id": trial["job_id"], "optimization_id": run["id"]}


@pytest.fixture
def fuzz_target(app: FastAPI, services: Services, trial_log: TrialLog) -> FuzzTarget:
    admin = make_account(services, clinic="Fuzz Clinic", email="admin@fuzz.example", role="admin")
    with TestClient(app) as client:
        return FuzzTarget(services, admin, _real_objects(client, services, admin, trial_log))


def _openapi_document() -> dict[str, Any]:
    """The app's OpenAPI document, from an app on a throw-away SQLite database (as
    `scripts/dump-openapi` makes it): schemathesis needs it at collection time."""
    with tempfile.TemporaryDirectory(prefix="regenlab-fuzz-") as data_dir:
        app = create_app(Settings(regenlab_data_dir=Path(data_dir), database_url=""), run_jobs=False)
        try:
            return app.openapi()
        finally:
            app.state.services.engine.dispose()


DOCUMENT = _openapi_document()
schema = schemathesis.openapi.from_dict(DOCUMENT, config=SchemathesisConfig.from_str(CONFIG))


def _numbers(node: Any, where: str, seen: set[str]) -> Iterator[tuple[str, dict[str, Any]]]:
    """Every `number` schema reachable from `node`, with its place."""
    if isinstance(node, dict):
        ref = node.get("$ref")
        if ref is not None and ref not in seen:
            seen.add(ref)
            yield from _numbers(DOCUMENT["components"]["schemas"][ref.rsplit("/", 1)[-1]], ref, seen)
        if node.get("type") == "number":
            yield where, node
        for key, value in node.items():
            yield from _numbers(value, f"{where}.{key}", seen)
    elif isinstance(node, list):
        for value in node:
            yield from _numbers(value, where, seen)


def test_every_number_a_request_body_carries_is_bounded() -> None:
    bodies = [operation["requestBody"] for path in DOCUMENT["paths"].values() for operation in path.values()
              if "requestBody" in operation]
    numbers = list(_numbers(bodies, "requestBody", set()))
    assert len(numbers) >= 40  # the walk reaches the nested models
    for where, number in numbers:
        assert {"minimum", "exclusiveMinimum"} & set(number) and "maximum" in number, where


@schema.parametrize()
def test_no_request_gives_a_server_error(case: Case, app: FastAPI, fuzz_target: FuzzTarget) -> None:
    fuzz_target.aim(case)
    case.call_and_validate(app=app, headers=fuzz_target.headers_for(case),
                           checks=[not_a_server_error, response_schema_conformance])
