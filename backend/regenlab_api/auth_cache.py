"""An in-process cache of access token -> caller, so that most authenticated requests need no
database query to learn who is asking.

What the TTL (`REGENLAB_AUTH_CACHE_TTL_S`) means: a token found valid in the database (live,
its user active) is believed for at most that many seconds without asking again, and never
past the token's own expiry.  A logout in this process evicts the token at once.  A logout,
an expiry moved earlier or a user deactivated by another process (another API worker, an
admin command) is seen here within the TTL at the latest.  Refusals are never cached.
`0` turns the cache off.

Keys are token digests (`security.token_digest`), never tokens.
"""

from __future__ import annotations

import datetime as dt
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from .models import Role

DEFAULT_MAX_ENTRIES = 10_000


@dataclass(frozen=True)
class AuthenticatedUser:
    """The caller of a request: an immutable snapshot of the fields of their `User` row that
    routes use, safe to share between requests and threads."""

    id: str
    clinic_id: str
    email: str
    role: Role
    is_active: bool = True


@dataclass(frozen=True)
class _Entry:
    user: AuthenticatedUser
    fresh_until_s: float  # on the cache's clock
    expires_at: dt.datetime  # the token's expiry, aware UTC


class TokenCache:
    """token digest -> `AuthenticatedUser`, each answer reused for at most `ttl_s` seconds.

    `clock` is the monotonic clock of the TTL; token expiry is checked against `wall_clock`
    (aware UTC) on every hit.  Tests pass their own clocks.
    """

    def __init__(self, ttl_s: float, *, clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], dt.datetime] = lambda: dt.datetime.now(dt.UTC),
                 max_entries: int = DEFAULT_MAX_ENTRIES) -> None:
        self.ttl_s = max(float(ttl_s), 0.0)
        self.clock = clock
        self.wall_clock = wall_clock
        self.max_entries = max_entries
        self._entries: dict[str, _Entry] = {}
        self._evicted_at_s: dict[str, float] = {}  # tombstones: a lookup that began earlier may not store
        self._lock = threading.Lock()

    @property
    def enabled(self) -> bool:
        """False when the TTL is 0: nothing is stored."""
        return self.ttl_s > 0

    def now_s(self) -> float:
        """The cache clock; take it before the database lookup whose answer `put` stores."""
        return self.clock()

    def get(self, digest: str) -> AuthenticatedUser | None:
        """The cached caller for a token digest, or None (unknown, stale or expired)."""
        entry = self._entries.get(digest)
        if entry is None:
            return None
        if entry.fresh_until_s <= self.clock() or entry.expires_at <= self.wall_clock():
            with self._lock:
                if self._entries.get(digest) is entry:
                    del self._entries[digest]
            return None
        return entry.user

    def put(self, digest: str, user: AuthenticatedUser, expires_at: dt.datetime, *, looked_up_at_s: float) -> None:
        """Remember a valid token found by a lookup that began at `looked_up_at_s` (from `now_s`).

        Nothing is stored if the token was evicted after that lookup began: a logout racing the
        lookup must win.
        """
        if not self.enabled:
            return
        with self._lock:
            evicted = self._evicted_at_s.get(digest)
            if evicted is not None and evicted >= looked_up_at_s:
                return
            if len(self._entries) >= self.max_entries:
                self._make_room()
            self._entries[digest] = _Entry(user, looked_up_at_s + self.ttl_s, expires_at)

    def evict(self, digest: str) -> None:
        """Forget a token now (it was revoked in this process)."""
        with self._lock:
            self._entries.pop(digest, None)
            now = self.clock()
            self._evicted_at_s[digest] = now
            if len(self._evicted_at_s) > self.max_entries:
                self._evicted_at_s = {key: at for key, at in self._evicted_at_s.items() if at > now - self.ttl_s}

    def evict_user(self, user_id: str) -> None:
        """Forget every token of one user now (their role, activity or password changed here)."""
        for digest in [key for key, entry in list(self._entries.items()) if entry.user.id == user_id]:
            self.evict(digest)

    def _make_room(self) -> None:
        now = self.clock()
        self._entries = {key: entry for key, entry in self._entries.items() if entry.fresh_until_s > now}
        while len(self._entries) >= self.max_entries:
            del self._entries[next(iter(self._entries))]  # the oldest insertion
