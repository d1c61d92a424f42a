"""The prediction bases of the trials predicted on last, per API process.

A basis (`regenlab_core.predict.PredictionBasis`: every recorded swing's exogenous inputs) is
what a prediction needs and no parameter changes, so a tuning session's second and later
requests only re-simulate.  Keys name everything a basis is built from (the log's content hash,
the trial and its results version, the device profile), so an entry is never stale; old ones
age out, least recently used first, beyond `max_trials` (a 100-stride basis is about 2 MB).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable

from regenlab_core.predict import PredictionBasis

DEFAULT_MAX_TRIALS = 8


class PredictionBases:
    """Bases by key, at most `max_trials`; a missing one is built once, however many requests
    ask for it at the same time."""

    def __init__(self, max_trials: int = DEFAULT_MAX_TRIALS) -> None:
        self.max_trials = max_trials
        self._entries: OrderedDict[Hashable, PredictionBasis] = OrderedDict()
        self._lock = threading.Lock()
        self._building: dict[Hashable, threading.Lock] = {}

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, key: Hashable) -> PredictionBasis | None:
        with self._lock:
            basis = self._entries.get(key)
            if basis is not None:
                self._entries.move_to_end(key)
            return basis

    def get_or_build(self, key: Hashable, build: Callable[[], PredictionBasis]) -> PredictionBasis:
        basis = self.get(key)
        if basis is not None:
            return basis
        with self._lock:
            building = self._building.setdefault(key, threading.Lock())
        try:
            with building:
                basis = self.get(key)
                if basis is None:
                    basis = build()
                    self._store(key, basis)
        finally:
            with self._lock:
                if self._building.get(key) is building:
                    del self._building[key]
        return basis

    def _store(self, key: Hashable, basis: PredictionBasis) -> None:
        with self._lock:
            self._entries[key] = basis
            self._entries.move_to_end(key)
            while len(self._entries) > self.max_trials:
                self._entries.popitem(last=False)
