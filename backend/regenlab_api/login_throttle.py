"""Failed-login throttling per account, so a password cannot be guessed at argon2's pace.

After `max_failures` failed logins for one email within `window_s`, further attempts for that
email are refused with 429 until the oldest of those failures leaves the window; a successful
login clears the count.  Refused attempts are not checked against the password hash, so they
cost the server nothing.  The count lives in each API process: with N HTTP workers a guesser
gets at most N × `max_failures` tries per window (REGENLAB_LOGIN_MAX_FAILURES,
REGENLAB_LOGIN_WINDOW_S).  Memory is bounded: at most `max_accounts` emails are tracked, the
least recently failed dropped first.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable

DEFAULT_MAX_ACCOUNTS = 10_000


class LoginThrottle:
    """Recent failed logins per (case-folded) email, in this process."""

    def __init__(self, max_failures: int, window_s: float, *, max_accounts: int = DEFAULT_MAX_ACCOUNTS,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.max_failures, self.window_s, self.max_accounts, self.clock = max_failures, window_s, max_accounts, clock
        self._failures: OrderedDict[str, deque[float]] = OrderedDict()
        self._lock = threading.Lock()

    def retry_after_s(self, email: str) -> float | None:
        """Seconds until this email may try again, or None when it may try now."""
        with self._lock:
            recent = self._recent(email.casefold())
            if recent is None or len(recent) < self.max_failures:
                return None
            return max(recent[0] + self.window_s - self.clock(), 0.0)

    def failed(self, email: str) -> None:
        """Count one failed login for this email."""
        key = email.casefold()
        with self._lock:
            recent = self._recent(key)
            if recent is None:
                recent = self._failures[key] = deque(maxlen=self.max_failures)
            recent.append(self.clock())
            self._failures.move_to_end(key)
            while len(self._failures) > self.max_accounts:
                self._failures.popitem(last=False)

    def succeeded(self, email: str) -> None:
        """A correct password: forget this email's failures."""
        with self._lock:
            self._failures.pop(email.casefold(), None)

    def _recent(self, key: str) -> deque[float] | None:
        recent = self._failures.get(key)
        if recent is None:
            return None
        horizon = self.clock() - self.window_s
        while recent and recent[0] <= horizon:
            recent.popleft()
        if not recent:
            del self._failures[key]
            return None
        return recent
