"""The hand cache: an explicit, thread-safe object with a documented lifetime.

:func:`dexmanip.hand.load_hand` keeps the hands it built in :data:`HAND_CACHE` (hands are immutable, so
sharing one is safe). An entry lives until it is one of more than ``size`` entries (the oldest goes first),
until :meth:`HandCache.clear`, or until the process ends; a changed source file (size or modification time)
gives a different key, so a stale hand is never returned.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

__all__ = ["HAND_CACHE", "HandCache"]

V = TypeVar("V")


class HandCache(Generic[V]):
    """A least-recently-used mapping guarded by a lock (any thread may get, put and clear).

    Parameters
    ----------
    size
        Most entries kept.
    """

    def __init__(self, size: int = 16) -> None:
        if size < 1:
            raise ValueError(f"size must be at least 1, got {size}")
        self.size = size
        self._lock = threading.Lock()
        self._entries: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable) -> V | None:
        """The value stored under ``key`` (now the most recently used), or None."""
        with self._lock:
            value = self._entries.get(key)
            if value is not None:
                self._entries.move_to_end(key)
            return value

    def put(self, key: Hashable, value: V) -> None:
        """Store ``value`` under ``key``, dropping the least recently used entry beyond ``size``."""
        with self._lock:
            self._entries[key] = value
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)

    def clear(self) -> None:
        """Forget every entry."""
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def __repr__(self) -> str:
        return f"HandCache({len(self)} of {self.size} entries)"


HAND_CACHE: HandCache[object] = HandCache(16)
"""The cache :func:`dexmanip.hand.load_hand` uses: (hand, files it was built from) by source and arguments."""
