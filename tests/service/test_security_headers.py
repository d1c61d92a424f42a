"""Every response carries the security headers: every API route of the OpenAPI document, the UI,
errors, the strides fast path; no server banner from `regenlab serve`; HSTS in production."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import httpx
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from regenlab_api.app import create_app
from regenlab_api.config import Settings
from regenlab_api.frontend import DEFAULT_DIST_DIR
from regenlab_api.security_headers import APP_POLICY, DOCS_POLICY, content_security_policy
from regenlab_api.services import Services
from serve_support import running_service
from service_support import Account, TrialLog, analyze_into_db, make_account, upload

EXPECTED = {
    "x-content-type-options": "nosniff",
    "x-frame-options": "DENY",
    "referrer-policy": "no-referrer",
    "cross-origin-opener-policy": "same-origin",
    "cross-origin-resource-policy": "same-origin",
}
_PARAM = re.compile(r"\{(\w+)\}")
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def frontend_built() -> None:
    """frontend/dist, built by the project's own (idempotent) build script if it is not there."""
    if not (DEFAULT_DIST_DIR / "index.html").is_file():
        subprocess.run([str(ROOT / "scripts" / "build-frontend")], check=True, capture_output=True, timeout=600)


def assert_secured(response: httpx.Response, policy: str = APP_POLICY) -> None:
    for name, value in EXPECTED.items():
        assert response.headers.get(name) == value, (response.request.url, name, response.headers.get(name))
    assert "camera=()" in response.headers["permissions-policy"]
    assert response.headers["content-security-policy"] == policy, response.request.url
    assert len(response.headers.get_list("content-security-policy")) == 1


def test_the_ui_policy_allows_only_the_apps_own_origin() -> None:
    directives = dict(part.strip().split(" ", 1) for part in APP_POLICY.split(";"))
    assert directives["default-src"] == "'self'" and directives["script-src"] == "'self'"
    assert directives["frame-ancestors"] == "'none'" and directives["object-src"] == "'none'"
    assert "unsafe" not in APP_POLICY
    assert content_security_policy("/docs") == DOCS_POLICY and content_security_policy("/docsx") == APP_POLICY
    assert content_security_policy("/trials/abc") == APP_POLICY


def test_every_api_route_answers_with_the_headers(app: FastAPI, client: TestClient, services: Services) -> None:
    admin = make_account(services, clinic="North Clinic", email="admin@north.example", role="admin")
    document = app.openapi()
    walked = 0
    for path, item in document["paths"].items():
        for method in item:
            url = _PARAM.sub("0" * 32, path)
            for headers in ({}, admin.headers):  # refused (401) and answered (404, 422, 200, ...)
                assert_secured(client.request(method.upper(), url, headers=headers, json={}))
                walked += 1
    assert walked >= 60


def test_ui_pages_assets_errors_and_docs_answer_with_the_headers(client: TestClient, frontend_built: None) -> None:
    for url in ("/", "/trials", "/trials/abc", "/api/nope", "/assets/missing.js", "/openapi.json"):
        assert_secured(client.get(url))
    assert_secured(client.post("/trials"))  # 405 problem
    assets = re.findall(r'/assets/[^"]+', client.get("/").text)
    assert assets, "the built index.html names its assets"
    for asset in assets:
        assert_secured(client.get(asset))
    assert_secured(client.get("/docs"), DOCS_POLICY)


def test_the_strides_fast_path_answers_with_the_headers(client: TestClient, services: Services, alice: Account,
                                                        trial_log: TrialLog) -> None:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    analyze_into_db(services, trial_id)
    first = client.get(f"/api/trials/{trial_id}/strides", headers=alice.headers)  # built by the route
    again = client.get(f"/api/trials/{trial_id}/strides", headers=alice.headers)  # served by the fast path
    unchanged = client.get(f"/api/trials/{trial_id}/strides",
                           headers={**alice.headers, "If-None-Match": again.headers["etag"]})
    assert (first.status_code, again.status_code, unchanged.status_code) == (200, 200, 304)
    for response in (first, again, unchanged):
        assert_secured(response)


def test_hsts_is_sent_in_production_only(settings: Settings, client: TestClient) -> None:
    assert "strict-transport-security" not in client.get("/api/health").headers
    production = settings.model_copy(update={"regenlab_env": "production"})
    with TestClient(create_app(production, run_jobs=False)) as secure:
        response = secure.get("/api/health")
    assert response.headers["strict-transport-security"].startswith("max-age=63072000")
    assert_secured(response)


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_regenlab_serve_sends_no_server_banner(settings: Settings, tmp_path: Path) -> None:
    with running_service(settings, tmp_path, workers=1) as service, service.client() as http:
        for url in ("/api/health", "/", "/api/trials"):
            response = http.get(url)
            assert "server" not in response.headers, response.headers
            assert_secured(response)
