"""The token cache: callers known without a query, within the documented TTL and the token's expiry.

Two apps on one database stand for two API processes; their caches run on clocks the tests move.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import event

from regenlab_api.app import create_app
from regenlab_api.auth_cache import AuthenticatedUser, TokenCache
from regenlab_api.config import Settings
from regenlab_api.models import Role
from regenlab_api.services import Services

from service_support import Account

ME = "/api/auth/me"


class ManualClock:
    """A monotonic clock that moves only when told."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s

    def advance(self, seconds: float) -> None:
        self.now_s += seconds


@pytest.fixture
def clock(services: Services) -> ManualClock:
    manual = ManualClock()
    services.token_cache.clock = manual
    return manual


@pytest.fixture
def other_process(settings: Settings) -> Iterator[tuple[TestClient, ManualClock]]:
    """A second API process on the same database, with its own token cache and clock."""
    other: FastAPI = create_app(settings, run_jobs=False)
    manual = ManualClock()
    other.state.services.token_cache.clock = manual
    with TestClient(other) as client:
        yield client, manual


def _token_queries(services: Services) -> list[str]:
    statements: list[str] = []

    def record(_conn, _cursor, statement, *_args) -> None:  # type: ignore[no-untyped-def]
        if "access_tokens" in statement:
            statements.append(statement)

    event.listen(services.engine, "before_cursor_execute", record)
    return statements


USER = AuthenticatedUser(id="u1", clinic_id="c1", email="a@b.example", role=Role.clinician)


def test_an_answer_is_reused_for_the_ttl_and_no_longer() -> None:
    clock = ManualClock()
    cache = TokenCache(2.0, clock=clock)
    cache.put("d", USER, dt.datetime.now(dt.UTC) + dt.timedelta(hours=1), looked_up_at_s=cache.now_s())
    clock.advance(1.999)
    assert cache.get("d") == USER
    clock.advance(0.001)
    assert cache.get("d") is None


def test_token_expiry_is_honoured_inside_the_ttl() -> None:
    expires_at = dt.datetime(2030, 1, 1, tzinfo=dt.UTC)
    wall = [expires_at - dt.timedelta(seconds=1)]
    cache = TokenCache(3600.0, wall_clock=lambda: wall[0])
    cache.put("d", USER, expires_at, looked_up_at_s=cache.now_s())
    assert cache.get("d") == USER
    wall[0] = expires_at
    assert cache.get("d") is None


def test_a_lookup_that_began_before_a_logout_cannot_store_the_token() -> None:
    clock = ManualClock()
    cache = TokenCache(2.0, clock=clock)
    started = cache.now_s()  # a request reads the token row ...
    cache.evict("d")  # ... a logout commits and evicts ...
    cache.put("d", USER, dt.datetime.now(dt.UTC) + dt.timedelta(hours=1), looked_up_at_s=started)  # ... too late
    assert cache.get("d") is None
    clock.advance(0.5)
    cache.put("d", USER, dt.datetime.now(dt.UTC) + dt.timedelta(hours=1), looked_up_at_s=cache.now_s())
    assert cache.get("d") == USER  # a lookup after the eviction may store again


def test_a_cached_token_costs_no_query(client: TestClient, services: Services, alice: Account,
                                       clock: ManualClock) -> None:
    queries = _token_queries(services)
    assert client.get(ME, headers=alice.headers).status_code == 200
    assert client.get(ME, headers=alice.headers).status_code == 200
    assert len(queries) == 1
    clock.advance(services.token_cache.ttl_s)
    assert client.get(ME, headers=alice.headers).status_code == 200
    assert len(queries) == 2  # asked again once the TTL had passed


def test_refusals_are_not_cached(client: TestClient, services: Services, alice: Account) -> None:
    queries = _token_queries(services)
    for _ in range(2):
        assert client.get(ME, headers={"Authorization": "Bearer not-a-token"}).status_code == 401
    assert len(queries) == 2


def test_logout_is_refused_at_once_here_and_within_the_ttl_elsewhere(
        client: TestClient, alice: Account, clock: ManualClock,
        other_process: tuple[TestClient, ManualClock]) -> None:
    other, other_clock = other_process
    assert client.get(ME, headers=alice.headers).status_code == 200
    assert other.get(ME, headers=alice.headers).status_code == 200  # both processes now believe the token
    assert client.post("/api/auth/logout", headers=alice.headers).status_code == 204
    assert client.get(ME, headers=alice.headers).status_code == 401  # this process: at once
    assert other.get(ME, headers=alice.headers).status_code == 200  # documented: believed up to the TTL
    other_clock.advance(other.app.state.services.token_cache.ttl_s)
    assert other.get(ME, headers=alice.headers).status_code == 401


def test_ttl_zero_turns_the_cache_off(settings: Settings, alice: Account) -> None:
    uncached = settings.model_copy(update={"regenlab_auth_cache_ttl_s": 0.0})
    app = create_app(uncached, run_jobs=False)
    services = app.state.services
    assert not services.token_cache.enabled
    queries = _token_queries(services)
    with TestClient(app) as client:
        for _ in range(3):
            assert client.get(ME, headers=alice.headers).status_code == 200
    assert len(queries) == 3
