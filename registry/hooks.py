"""After-commit notifications: which areas of the registry a unit of work changed.

``Registry`` (registry/services.py) fires its ``CommitHooks`` once a write has committed,
so subscribers (the server's caches) drop what they hold of the changed ``Topic``s.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable
from typing import Literal

log = logging.getLogger(__name__)

#: The areas a unit of work can change; subscribers drop what they cached of them.
Topic = Literal["models", "contexts", "keys", "trials", "jobs"]
Listener = Callable[[frozenset[Topic]], None]


class CommitHooks:
    """Callbacks told, after a unit of work has committed, which areas it changed.

    Hand-written rather than SQLAlchemy's ``after_commit`` session event because the
    listener needs to know *what* changed, which the service that made the change knows
    and the session does not; it fires only when the ``with`` block of the write exits
    normally, i.e. after ``COMMIT`` returned.
    """

    def __init__(self) -> None:
        self._listeners: list[Listener] = []
        self._lock = threading.Lock()

    def subscribe(self, listener: Listener) -> None:
        """Call ``listener(changed_topics)`` after every committed change."""
        with self._lock:
            self._listeners.append(listener)

    def fire(self, topics: Iterable[Topic]) -> None:
        """Tell every listener; one failing listener neither hides the others nor the commit."""
        changed = frozenset(topics)
        if not changed:
            return
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(changed)
            except Exception:  # the change is committed: report, never undo or re-raise
                log.exception("commit listener %r failed for %s", listener, sorted(changed))
