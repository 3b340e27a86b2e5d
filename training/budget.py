"""Time caps on training runs, counted on a clock the run's settings name.

``cpu`` (the default of the tables) counts this process's CPU time divided by its torch
thread count. On an idle machine that is the wall-clock time; on a loaded machine, or
while the run is paused (``kill -STOP``), it does not run on, so a capped table gives
every architecture the same compute whatever else the machine was doing. ``wall`` is
plain elapsed time (the demo's set-up promise is a wall-clock one).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

CLOCKS = ("cpu", "wall")


class Budget:
    """A cap of ``minutes`` on ``clock``; ``None`` minutes = no cap."""

    def __init__(self, minutes: float | None, *, clock: str = "cpu", threads: int = 1) -> None:
        if clock not in CLOCKS:
            raise ValueError(f"unknown budget clock {clock!r}; expected one of {CLOCKS}")
        self.limit = math.inf if not minutes else 60.0 * minutes
        self._threads = max(threads, 1)
        self._clock = clock
        self._start = self._now()
        self._excluded = 0.0

    def _now(self) -> float:
        if self._clock == "wall":
            return time.perf_counter()
        return time.process_time() / self._threads

    @property
    def spent(self) -> float:
        """Seconds counted so far (on the budget's clock, less excluded bookkeeping)."""
        return self._now() - self._start - self._excluded

    @property
    def exceeded(self) -> bool:
        return self.spent > self.limit

    @contextmanager
    def excluded(self) -> Iterator[None]:
        """Do not count the time spent in this block (benchmark bookkeeping)."""
        t0 = self._now()
        try:
            yield
        finally:
            self._excluded += self._now() - t0
