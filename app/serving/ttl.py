"""A small thread-safe cache whose entries expire after a fixed time."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class TTLCache(Generic[V]):
    """Remember values for ``ttl_s`` seconds (0 disables caching), at most ``size`` of them."""

    def __init__(self, ttl_s: float, size: int = 4096) -> None:
        self.ttl_s, self.size = ttl_s, size
        self._items: dict[Hashable, tuple[float, V]] = {}
        self._lock = threading.Lock()

    def peek(self, key: Hashable) -> V | None:
        """Return the cached, fresh value of key, or None."""
        with self._lock:
            hit = self._items.get(key)
        return hit[1] if hit is not None and hit[0] > time.monotonic() else None

    def get_or_load(self, key: Hashable, load: Callable[[], V]) -> V:
        """Return the cached value of key, loading (outside the lock) when absent or stale."""
        now = time.monotonic()
        with self._lock:
            hit = self._items.get(key)
            if hit is not None and hit[0] > now:
                return hit[1]
        value = load()
        if self.ttl_s > 0:
            with self._lock:
                if len(self._items) >= self.size:
                    self._items.clear()  # rare: a simple bound beats an LRU here
                self._items[key] = (now + self.ttl_s, value)
        return value

    def clear(self) -> None:
        """Forget everything (after a local write that must be visible at once)."""
        with self._lock:
            self._items.clear()
