"""The viewer sessions of one process, by id, each owned by the user who opened it.

A session is reaped `GRACE_S` after its last connection closes, or when no connection has been
open for `IDLE_S` (one opened and never connected, a tab left behind); a user keeps at most
`SESSIONS_PER_USER` (opening another ends the oldest: a reload makes a fresh session).  At its
next tick after a session ends the reaper collects and trims the heap, so that the process
returns to its size between replays.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import secrets
import threading
import time
from dataclasses import dataclass, field

from .replay import Replay
from .session import ViewerSession

GRACE_S = 5.0
IDLE_S = 120.0
SESSIONS_PER_USER = 3
REAP_EVERY_S = 0.5  #: the reaper's tick: sessions due end, and the heap of ended ones is trimmed


def _libc_malloc_trim():
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):  # not glibc
        return None


_MALLOC_TRIM = _libc_malloc_trim()


def _release_memory() -> None:
    """Collect the ended session's cycles (viser's handles and callbacks refer to each other) and
    hand the freed heap back to the system, so that the process returns to its size between replays."""
    gc.collect()
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)


@dataclass(frozen=True)
class SessionInfo:
    """Where a session listens (loopback port) and whose it is."""

    session_id: str
    port: int
    user_id: str
    clinic_id: str
    frames: int
    duration_s: float


@dataclass
class _Entry:
    session: ViewerSession
    info: SessionInfo
    opened_s: float
    idle_since_s: float | None = field(default=None)  # None while a connection is open


class ViewerHub:
    """Opens, finds and reaps viewer sessions; thread-safe."""

    def __init__(self, *, grace_s: float = GRACE_S, idle_s: float = IDLE_S) -> None:
        self.grace_s, self.idle_s = grace_s, idle_s
        self._entries: dict[str, _Entry] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ended = threading.Event()  # a session ended since the reaper last trimmed the heap
        self._reaper: threading.Thread | None = None  # started with the first session

    def open(self, replay: Replay, *, user_id: str, clinic_id: str) -> SessionInfo:
        """A new session replaying `replay` for this user (the user's oldest ends beyond the limit)."""
        self._start_reaper()
        session_id = secrets.token_urlsafe(18)
        session = ViewerSession(replay, on_clients=lambda count: self._clients_changed(session_id, count))
        info = SessionInfo(session_id, session.port, user_id, clinic_id, replay.frames, session.duration_s)
        now = time.monotonic()
        with self._lock:
            self._entries[session_id] = _Entry(session, info, now, idle_since_s=now)
            mine = sorted((e for e in self._entries.values() if e.info.user_id == user_id), key=lambda e: e.opened_s)
            surplus = [e.info.session_id for e in mine[:-SESSIONS_PER_USER]]
        for old in surplus:
            self.close(old)
        return info

    def _start_reaper(self) -> None:
        with self._lock:
            if self._reaper is None:
                self._reaper = threading.Thread(target=self._reap_loop, name="viewer-reaper", daemon=True)
                self._reaper.start()

    def lookup(self, session_id: str) -> SessionInfo | None:
        with self._lock:
            entry = self._entries.get(session_id)
            return entry.info if entry else None

    def command(self, session_id: str, action: str, value: float | None = None) -> dict[str, float | bool] | None:
        """`seek` (to `value` [s]), `play`, `pause`, `speed` (`value` [×]) or `state`; the cursor after it."""
        with self._lock:
            entry = self._entries.get(session_id)
        if entry is None:
            return None
        session = entry.session
        if action == "seek" and value is not None:
            session.seek(value)
        elif action in ("play", "pause"):
            session.set_playing(action == "play")
        elif action == "speed" and value is not None:
            session.set_speed(value)
        return {"cursor_s": session.cursor_s, "playing": session.playing, "speed": session.speed,
                "frames_sent": session.frames_sent}

    def close(self, session_id: str) -> bool:
        with self._lock:
            entry = self._entries.pop(session_id, None)
        if entry is None:
            return False
        entry.session.stop()
        self._ended.set()
        return True

    def session_ids(self) -> list[str]:
        with self._lock:
            return list(self._entries)

    def _clients_changed(self, session_id: str, count: int) -> None:
        with self._lock:
            entry = self._entries.get(session_id)
            if entry is not None:
                entry.idle_since_s = None if count > 0 else time.monotonic()

    def _expired(self, now: float) -> list[str]:
        with self._lock:
            return [sid for sid, e in self._entries.items() if e.idle_since_s is not None and (
                now - e.idle_since_s >= (self.grace_s if e.idle_since_s > e.opened_s else self.idle_s))]

    def _reap_loop(self) -> None:
        while not self._stop.wait(REAP_EVERY_S):
            for session_id in self._expired(time.monotonic()):
                self.close(session_id)
            if self._ended.is_set():  # here, not in `close`: a full collection costs ~0.1 s
                self._ended.clear()
                _release_memory()

    def stop(self) -> None:
        """End every session (their connections close) and the reaper; a later `open` starts anew."""
        self._stop.set()
        for session_id in self.session_ids():
            self.close(session_id)
        if self._reaper is not None:
            self._reaper.join(timeout=5)
        with self._lock:
            self._reaper, self._stop = None, threading.Event()
