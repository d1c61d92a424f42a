"""The strides fast path answers exactly as the FastAPI route does, and leaves everything else to it."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from regenlab_api.api import fast_paths
from regenlab_api.services import Services

from service_support import Account, TrialLog, analyze_into_db, upload

SAME_HEADERS = ("content-type", "content-encoding", "content-length", "etag", "cache-control", "vary",
                "content-disposition")


@pytest.fixture
def fast_answers(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The status of every request the fast path answered itself."""
    answered: list[int] = []
    real = fast_paths._send

    async def recording(send, status, headers, body, media_type):  # type: ignore[no-untyped-def]
        answered.append(status)
        await real(send, status, headers, body, media_type)

    monkeypatch.setattr(fast_paths, "_send", recording)
    return answered


@pytest.fixture
def analysed(client: TestClient, services: Services, alice: Account, trial_log: TrialLog) -> str:
    trial_id = upload(client, alice, trial_log.content).json()["trial_id"]
    analyze_into_db(services, trial_id)
    return trial_id


def _headers(response) -> dict[str, str | None]:  # type: ignore[no-untyped-def]
    return {name: response.headers.get(name) for name in SAME_HEADERS}


@pytest.mark.parametrize("query, accept", [("", "gzip"), ("", "identity"), ("?format=csv", "gzip"),
                                           ("?format=json", "gzip, deflate")])
def test_the_fast_answer_equals_the_routes(client: TestClient, alice: Account, analysed: str, fast_answers: list[int],
                                           query: str, accept: str) -> None:
    url = f"/api/trials/{analysed}/strides{query}"
    headers = {**alice.headers, "Accept-Encoding": accept}
    built = client.get(url, headers=headers)  # the route builds and caches the body
    assert fast_answers == []
    fast = client.get(url, headers=headers)
    assert fast_answers == [200]
    assert fast.status_code == built.status_code == 200
    assert _headers(fast) == _headers(built)
    assert fast.content == built.content
    if "csv" not in query:
        assert fast.json() == built.json() and len(fast.json()["strides"]) == 6


def test_not_modified_carries_the_validators_only(client: TestClient, alice: Account, analysed: str,
                                                  fast_answers: list[int]) -> None:
    url = f"/api/trials/{analysed}/strides"
    first = client.get(url, headers={**alice.headers, "Accept-Encoding": "gzip"})
    conditional = {**alice.headers, "Accept-Encoding": "gzip", "If-None-Match": first.headers["etag"]}
    again = client.get(url, headers=conditional)
    assert fast_answers == [304] and again.status_code == 304 and again.content == b""
    assert again.headers["etag"] == first.headers["etag"] and again.headers["vary"] == "Accept-Encoding"
    assert again.headers["cache-control"] == "private, no-cache" and "content-encoding" not in again.headers


def test_the_route_answers_what_the_fast_path_cannot(client: TestClient, alice: Account, bob: Account, analysed: str,
                                                     fast_answers: list[int]) -> None:
    url = f"/api/trials/{analysed}/strides"
    assert client.get(url, headers=alice.headers).status_code == 200  # body now cached
    foreign = client.get(url, headers=bob.headers)
    assert foreign.status_code == 404 and foreign.json()["code"] == "not_found"  # another clinic's trial
    assert client.get(url).status_code == 401
    assert client.get(url, headers={"Authorization": "Bearer nonsense"}).status_code == 401
    assert client.get(f"{url}?format=xml", headers=alice.headers).status_code == 422
    assert client.get(f"/api/trials/{'0' * 32}/strides", headers=alice.headers).status_code == 404
    assert fast_answers == []
    assert client.post("/api/auth/logout", headers=alice.headers).status_code == 204
    assert client.get(url, headers=alice.headers).status_code == 401  # logged out: at once, here
    assert fast_answers == []


def test_a_new_results_version_is_served_fresh(client: TestClient, services: Services, alice: Account,
                                               analysed: str, fast_answers: list[int]) -> None:
    url = f"/api/trials/{analysed}/strides"
    first = client.get(url, headers=alice.headers)
    client.get(url, headers=alice.headers)
    assert fast_answers == [200]
    analyze_into_db(services, analysed)  # a re-analysis: version + 1, no body cached for it yet
    rebuilt = client.get(url, headers={**alice.headers, "If-None-Match": first.headers["etag"]})
    assert rebuilt.status_code == 200 and rebuilt.headers["etag"] != first.headers["etag"]
    assert fast_answers == [200]  # the route built the new version's body
    assert rebuilt.json() == first.json()


def test_each_representation_has_its_own_etag_and_if_none_match_lists_are_understood(
        client: TestClient, alice: Account, analysed: str) -> None:
    url = f"/api/trials/{analysed}/strides"
    plain = client.get(url, headers={**alice.headers, "Accept-Encoding": "identity"})
    gzipped = client.get(url, headers={**alice.headers, "Accept-Encoding": "gzip"})
    assert "content-encoding" not in plain.headers and gzipped.headers["content-encoding"] == "gzip"
    assert plain.headers["etag"] != gzipped.headers["etag"]
    # the plain body's tag does not validate the gzip representation
    cross = client.get(url, headers={**alice.headers, "Accept-Encoding": "gzip", "If-None-Match": plain.headers["etag"]})
    assert cross.status_code == 200
    for condition in (f'"other", {gzipped.headers["etag"]}', f'W/{gzipped.headers["etag"]}', "*"):
        again = client.get(url, headers={**alice.headers, "Accept-Encoding": "gzip", "If-None-Match": condition})
        assert again.status_code == 304, condition
