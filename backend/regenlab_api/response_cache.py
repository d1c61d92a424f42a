"""A small in-process cache of serialised responses, bounded by total size.

Keys carry a version that changes whenever the underlying rows change (for strides:
`Trial.results_version`), so an entry is never stale; old versions simply age out.
A body missing from the cache is built once, however many requests ask for it at the same time.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable


class ResponseCache:
    """Bodies by key, least recently used evicted first once `max_bytes` are held."""

    def __init__(self, max_bytes: int = 64 << 20) -> None:
        self.max_bytes = max_bytes
        self._entries: OrderedDict[Hashable, bytes] = OrderedDict()
        self._size = 0
        self._lock = threading.Lock()
        self._building: dict[Hashable, threading.Lock] = {}

    def get(self, key: Hashable) -> bytes | None:
        """The cached body for `key`, or None."""
        with self._lock:
            body = self._entries.get(key)
            if body is not None:
                self._entries.move_to_end(key)
            return body

    def get_or_build(self, key: Hashable, build: Callable[[], bytes]) -> bytes:
        """The cached body for `key`, else built (outside the cache lock) and stored.  Concurrent
        callers for the same missing key wait for the first one's build instead of repeating it."""
        body = self.get(key)
        if body is not None:
            return body
        with self._lock:
            building = self._building.setdefault(key, threading.Lock())
        try:
            with building:
                body = self.get(key)
                if body is None:
                    body = build()
                    self._store(key, body)
        finally:
            with self._lock:
                if self._building.get(key) is building:
                    del self._building[key]
        return body

    def _store(self, key: Hashable, body: bytes) -> None:
        if len(body) > self.max_bytes:
            return
        with self._lock:
            if key not in self._entries:
                self._entries[key] = body
                self._size += len(body)
            while self._size > self.max_bytes:
                _, evicted = self._entries.popitem(last=False)
                self._size -= len(evicted)
