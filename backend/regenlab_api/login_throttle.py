"""Failed-login throttling per account, so a password cannot be guessed at argon2's pace.

After `max_failures` failed logins for one account within `window_s`, further attempts are
refused with 429 until the oldest of those failures leaves the window; a successful login
clears the count.  Refused attempts are not checked against the password hash, so they cost
the server nothing.

The count lives in the database (`login_throttle`, one row per account key), so the limit holds
whatever the number of API processes or machines.  An attempt reserves its place before the
password is checked: it is counted as a failure first and cleared if the password was right, in
a transaction that locks the account's row (an UPDATE of it: a row lock on PostgreSQL, the
write lock on SQLite).  So concurrent guesses, in one process or many, never get more than
`max_failures` verifications per window.  The key is `identity.normalize_email`, the same
function that spells the email of the account lookup: every spelling that reaches an account
meets that account's count (REGENLAB_LOGIN_MAX_FAILURES, REGENLAB_LOGIN_WINDOW_S).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from sqlalchemy import Connection, Engine, delete, select, update
from sqlalchemy.dialects import postgresql, sqlite

from .identity import normalize_email
from .models import LoginThrottleRow


class LoginThrottled(Exception):
    """The account is at its limit; `retry_after_s` until it may try again."""

    def __init__(self, account: str, retry_after_s: float) -> None:
        super().__init__(f"too many failed logins for {account}")
        self.account, self.retry_after_s = account, retry_after_s


class LoginThrottle:
    """Recent failed logins per account key, kept in the database at `engine`."""

    def __init__(self, engine: Engine, max_failures: int, window_s: float, *,
                 clock: Callable[[], float] = time.time) -> None:
        self.engine, self.max_failures, self.window_s, self.clock = engine, max_failures, window_s, clock

    def reserve(self, email: str) -> str:
        """Count one attempt for this account before its password is checked; returns the key
        to pass to `succeeded`.  Raises LoginThrottled (and counts nothing) at the limit."""
        key = normalize_email(email)
        with self.engine.begin() as connection:
            now = self.clock()
            recent = self._locked_recent(connection, key, now)
            if len(recent) >= self.max_failures:
                raise LoginThrottled(key, max(recent[-self.max_failures] + self.window_s - now, 0.0))
            recent.append(now)
            connection.execute(update(LoginThrottleRow).where(LoginThrottleRow.account_key == key)
                               .values(failed_at_s=recent, last_failed_at_s=now))
        return key

    def succeeded(self, key: str) -> None:
        """A correct password: forget this account's failures."""
        with self.engine.begin() as connection:
            connection.execute(delete(LoginThrottleRow).where(LoginThrottleRow.account_key == key))

    def retry_after_s(self, email: str) -> float | None:
        """Seconds until this account may try again, or None when it may try now (read only)."""
        with self.engine.connect() as connection:
            stored = connection.execute(select(LoginThrottleRow.failed_at_s)
                                        .where(LoginThrottleRow.account_key == normalize_email(email))).scalar()
        now = self.clock()
        recent = sorted(t for t in (stored or []) if t > now - self.window_s)
        if len(recent) < self.max_failures:
            return None
        return max(recent[-self.max_failures] + self.window_s - now, 0.0)

    def _locked_recent(self, connection: Connection, key: str, now: float) -> list[float]:
        """The account's failures inside the window, with its row locked until the transaction
        ends; rows of accounts whose last failure has left the window are dropped on the way."""
        horizon = now - self.window_s
        connection.execute(delete(LoginThrottleRow).where(LoginThrottleRow.last_failed_at_s <= horizon,
                                                          LoginThrottleRow.account_key != key))
        insert = postgresql.insert if connection.dialect.name == "postgresql" else sqlite.insert
        connection.execute(insert(LoginThrottleRow).values(account_key=key, failed_at_s=[], last_failed_at_s=now)
                           .on_conflict_do_nothing(index_elements=["account_key"]))
        connection.execute(update(LoginThrottleRow).where(LoginThrottleRow.account_key == key)
                           .values(account_key=LoginThrottleRow.account_key))  # the lock
        stored = connection.execute(select(LoginThrottleRow.failed_at_s)
                                    .where(LoginThrottleRow.account_key == key)).scalar_one()
        return sorted(t for t in stored if t > horizon)
