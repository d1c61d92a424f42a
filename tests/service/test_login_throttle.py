"""Failed logins are throttled per account: the limit, Retry-After, the window and reset on success."""

from __future__ import annotations

from fastapi.testclient import TestClient

from regenlab_api.login_throttle import LoginThrottle
from regenlab_api.services import Services

from service_support import PASSWORD, Account


class _Clock:
    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


def test_throttle_refuses_at_the_limit_until_the_oldest_failure_leaves_the_window() -> None:
    clock = _Clock()
    throttle = LoginThrottle(3, 60.0, clock=clock)
    for step in range(3):
        assert throttle.retry_after_s("A@x.example") is None
        throttle.failed("a@X.example")  # emails are compared case-folded
        clock.now_s += 10.0
    assert throttle.retry_after_s("a@x.example") == 30.0  # first failure at 1000 s, window 60 s, now 1030 s
    assert throttle.retry_after_s("b@x.example") is None  # other accounts are not affected
    clock.now_s += 30.0
    assert throttle.retry_after_s("a@x.example") is None
    throttle.failed("a@x.example")
    assert throttle.retry_after_s("a@x.example") is not None  # the failures at 1010, 1020 and 1060 s
    throttle.succeeded("a@x.example")
    assert throttle.retry_after_s("a@x.example") is None


def test_throttle_tracks_a_bounded_number_of_accounts() -> None:
    throttle = LoginThrottle(1, 60.0, max_accounts=2, clock=_Clock())
    for email in ("a@x", "b@x", "c@x"):
        throttle.failed(email)
    assert throttle.retry_after_s("a@x") is None  # the least recently failed was dropped
    assert throttle.retry_after_s("b@x") is not None and throttle.retry_after_s("c@x") is not None


def test_the_api_answers_429_with_retry_after_once_an_account_is_at_the_limit(
        client: TestClient, services: Services, alice: Account) -> None:
    clock = _Clock()
    services.login_throttle.clock = clock
    limit = services.settings.regenlab_login_max_failures
    for _ in range(limit):
        assert client.post("/api/auth/token", data={"username": alice.email, "password": "nope"}).status_code == 401
    refused = client.post("/api/auth/token", data={"username": alice.email, "password": PASSWORD})
    assert refused.status_code == 429 and refused.headers["content-type"] == "application/problem+json"
    assert refused.json()["code"] == "too_many_failed_logins"
    assert int(refused.headers["retry-after"]) == int(services.settings.regenlab_login_window_s)
    assert client.post("/api/auth/login", json={"email": alice.email, "password": PASSWORD}).status_code == 429
    unknown = client.post("/api/auth/token", data={"username": "eve@nowhere.example", "password": "nope"})
    assert unknown.status_code == 401  # counted per account: others can still try
    clock.now_s += services.settings.regenlab_login_window_s
    accepted = client.post("/api/auth/token", data={"username": alice.email, "password": PASSWORD})
    assert accepted.status_code == 200
    # success cleared the count: one new failure is just a 401 again
    assert client.post("/api/auth/token", data={"username": alice.email, "password": "nope"}).status_code == 401
