"""A small in-process cache of serialised responses, bounded by total size.

Keys carry a version that changes whenever the underlying rows change (for strides:
`Trial.results_version`), so an entry is never stale; old versions simply age out.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable


class ResponseCache:
    def __init__(self, max_bytes: int = 64 << 20) -> None:
        self.max_bytes = max_bytes
        self._entries: OrderedDict[Hashable, bytes] = OrderedDict()
        self._size = 0
        self._lock = threading.Lock()

    def get_or_build(self, key: Hashable, build: Callable[[], bytes]) -> bytes:
        """The cached body for `key`, building (outside the lock) and storing it on a miss."""
        with self._lock:
            body = self._entries.get(key)
            if body is not None:
                self._entries.move_to_end(key)
                return body
        body = build()
        if len(body) <= self.max_bytes:
            with self._lock:
                if key not in self._entries:
                    self._entries[key] = body
                    self._size += len(body)
                while self._size > self.max_bytes:
                    _, evicted = self._entries.popitem(last=False)
                    self._size -= len(evicted)
        return body
