"""Read a loaded server's stream sockets in bursts, one per tick (opt-in).

``TIPFORCE_STREAM_COALESCE_READS=true``: after a tick of at least ``min_frames`` frames,
the event-loop thread sleeps until shortly before the next tick of any loaded engine is
due. The frames that arrive meanwhile wait in the kernel's socket buffers, and the loop
reads them all in one pass just before that tick, instead of waking once per frame.

Why: at 300 robots the loop woke ~9,000 times a second, once per frame, and each wake-up
from a halted core costs kernel and event-loop work on cold caches. Reading in bursts took
5 % off the server's CPU per sample against the model's own cost, and ~10 % off the part
outside the tick (docs/results/streaming.md, sixth session). No event loop offers this:
epoll returns as soon as one socket is readable.

The price: while the loop sleeps nothing else on it runs, so an HTTP request or a control
message waits up to one tick interval (5 ms by default) under stream load. It is meant
for processes that serve streams first. Below ``min_frames`` frames a tick there is
little to gain, and the loop never sleeps.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class ReadCoalescer:
    """One per event loop: the engines' next tick times, and the sleep until the earliest."""

    def __init__(self, *, margin_s: float = 0.0005, min_frames: int = 8,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        # margin_s: wake this long before the tick is due, to read the sockets first.
        self.margin_s, self.min_frames, self._sleep = margin_s, min_frames, sleep
        self._due: dict[int, float] = {}  # engine id → loop time its next tick is due

    def after_tick(self, engine: int, frames: int, next_due: float, now: float) -> float:
        """An engine ticked ``frames`` frames; sleep until the earliest due tick (seconds slept).

        ``now`` and ``next_due`` are the loop's clock (``loop.time()``). Engines whose
        due time has passed (idle ones) are forgotten, so they never cut a sleep short.
        """
        if frames < self.min_frames:
            self._due.pop(engine, None)
            return 0.0
        self._due = {k: t for k, t in self._due.items() if t > now}
        self._due[engine] = next_due
        rest = min(self._due.values()) - self.margin_s - now
        if rest <= 0:
            return 0.0
        self._sleep(rest)
        return rest

    def forget(self, engine: int) -> None:
        """The engine stopped: its ticks no longer bound the sleep."""
        self._due.pop(engine, None)
