"""Failed logins are throttled per account, in the database: the limit, Retry-After, the window,
reset on success, every spelling of an address, and several API processes at once."""

from __future__ import annotations

import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from regenlab_api.config import Settings
from regenlab_api.db import make_engine
from regenlab_api.identity import normalize_email
from regenlab_api.login_throttle import LoginThrottle, LoginThrottled
from regenlab_api.migrate import upgrade_to_head
from regenlab_api.services import Services
from serve_support import REGENLAB, running_service, service_env
from service_support import PASSWORD, Account


class _Clock:
    def __init__(self) -> None:
        self.now_s = 1_000_000.0

    def __call__(self) -> float:
        return self.now_s


def _failures(throttle: LoginThrottle, email: str, count: int) -> None:
    for _ in range(count):
        throttle.reserve(email)  # reserved and never cleared: a failed attempt


def test_throttle_refuses_at_the_limit_until_the_oldest_failure_leaves_the_window(services: Services) -> None:
    clock = _Clock()
    throttle = LoginThrottle(services.engine, 3, 60.0, clock=clock)
    for _ in range(3):
        assert throttle.retry_after_s("A@x.example") is None
        throttle.reserve("a@X.example")
        clock.now_s += 10.0
    with pytest.raises(LoginThrottled) as refused:
        throttle.reserve("a@x.example")
    assert refused.value.retry_after_s == 30.0  # first failure at t0, window 60 s, now t0 + 30 s
    assert throttle.retry_after_s("a@x.example") == 30.0
    assert throttle.retry_after_s("b@x.example") is None  # other accounts are not affected
    clock.now_s += 30.0
    key = throttle.reserve("a@x.example")  # the first failure left the window
    with pytest.raises(LoginThrottled):
        throttle.reserve("a@x.example")  # failures at t0+10, t0+20 and t0+60 s
    throttle.succeeded(key)
    assert throttle.retry_after_s("a@x.example") is None


def test_refused_attempts_do_not_extend_the_lock(services: Services) -> None:
    clock = _Clock()
    throttle = LoginThrottle(services.engine, 2, 60.0, clock=clock)
    _failures(throttle, "a@x.example", 2)
    for _ in range(5):
        clock.now_s += 10.0
        with pytest.raises(LoginThrottled):
            throttle.reserve("a@x.example")
    clock.now_s += 10.0  # 60 s after the failures
    throttle.reserve("a@x.example")


def test_rows_of_accounts_whose_failures_left_the_window_are_dropped(services: Services) -> None:
    clock = _Clock()
    throttle = LoginThrottle(services.engine, 3, 60.0, clock=clock)
    for n in range(50):
        throttle.reserve(f"user{n}@x.example")
    clock.now_s += 61.0
    throttle.reserve("late@x.example")
    with services.engine.connect() as connection:
        assert connection.exec_driver_sql("SELECT account_key FROM login_throttle").scalars().all() == \
            ["late@x.example"]


SPELLINGS = (" {local}@{domain}", "{LOCAL}@{DOMAIN}", "{local}@{domain}\t", "{local}\u200b@{domain}",
             "{wide}@{domain}", "\u00a0{local}@{DOMAIN}\u00a0")


def _spellings(email: str) -> list[str]:
    local, domain = email.split("@")
    wide = "".join(chr(ord(char) + 0xFEE0) if "!" <= char <= "~" else char for char in local)  # full-width forms
    return [form.format(local=local, LOCAL=local.upper(), domain=domain, DOMAIN=domain.upper(), wide=wide)
            for form in SPELLINGS]


def test_every_spelling_of_an_address_reaches_the_account_and_its_count(client: TestClient, services: Services,
                                                                         alice: Account) -> None:
    spellings = _spellings(alice.email)
    assert {normalize_email(spelling) for spelling in spellings} == {alice.email}
    for spelling in spellings:  # each reaches the account: the right password logs in with it
        ok = client.post("/api/auth/token", data={"username": spelling, "password": PASSWORD})
        assert ok.status_code == 200, (spelling, ok.text)
    limit = services.settings.regenlab_login_max_failures
    outcomes = [client.post("/api/auth/token", data={"username": spellings[n % len(spellings)],
                                                     "password": "wrong"}).status_code for n in range(limit + 20)]
    assert outcomes == [401] * limit + [429] * 20
    for spelling in spellings:
        for route, body in (("token", {"data": {"username": spelling, "password": PASSWORD}}),
                            ("login", {"json": {"email": spelling, "password": PASSWORD}})):
            refused = client.post(f"/api/auth/{route}", **body)  # type: ignore[arg-type]
            assert refused.status_code == 429, (route, spelling)
            assert alice.email in refused.json()["detail"]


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


def test_the_limit_holds_across_api_processes_and_concurrent_guesses(settings: Settings, tmp_path: Path) -> None:
    engine = make_engine(settings)
    upgrade_to_head(engine)
    engine.dispose()
    email, limit = "guarded@north.example", 6
    created = subprocess.run([REGENLAB, "admin", "create-user", "--email", email, "--password", PASSWORD,
                              "--clinic", "North", "--role", "clinician"], env=service_env(settings),
                             capture_output=True, text=True, timeout=120)
    assert created.returncode == 0, created.stderr
    env = service_env(settings, REGENLAB_LOGIN_MAX_FAILURES=str(limit))
    with running_service(settings, tmp_path, workers=2, env=env) as service:
        serving = {worker.pid for worker in service.workers()}
        assert len(serving) == 2

        def guess(n: int) -> int:
            with service.client() as http:  # a connection of its own: the kernel spreads them over the workers
                spelling = email.upper() if n % 2 else f" {email}"
                return http.post("/api/auth/token", data={"username": spelling, "password": f"guess {n}"}).status_code

        with ThreadPoolExecutor(max_workers=12) as pool:
            outcomes = list(pool.map(guess, range(40)))
        assert sorted(outcomes) == [401] * limit + [429] * (40 - limit)
        with service.client() as http:
            right = http.post("/api/auth/token", data={"username": email, "password": PASSWORD})
            assert right.status_code == 429 and int(right.headers["retry-after"]) >= 1
