"""Read a loaded server's stream sockets in bursts, one per tick.

On by default (``TIPFORCE_STREAM_COALESCE_READS``): after a tick of ``min_frames`` or more,
the event-loop thread sleeps until shortly before the next tick of any loaded engine is
due. The frames that arrive meanwhile wait in the kernel's socket buffers, and the loop
reads them all in one pass just before that tick, instead of waking once per frame.

Why: at 300 robots the loop woke ~9,000 times a second, once per frame, and each wake-up
from a halted core costs kernel and event-loop work on cold caches. Reading in bursts took
3-7 % off the server's CPU per sample at 300 robots, in alternating runs against reading
per frame (docs/results/streaming.md, seventh session). No event loop offers this: epoll
returns as soon as one socket is readable.

The price: while the loop sleeps nothing else on it runs. So it never sleeps while this
process serves anything else (``OtherTraffic``: an HTTP request or gRPC call in flight,
or one that ended less than ``quiet_s`` ago, 0.25 s); only the first request after a quiet
spell can wait, up to one tick interval. At 300 robots with the 8 ms floor, a GET every
0.5 s took p50 7.0 / p99 12.1 ms, against 2.1 / 5.2 reading per frame. Control messages
on the stream sockets (open, context, close) wait up to one tick too, as frames do.
Below ``min_frames`` frames a tick there is little to gain, and the loop never sleeps.
``TIPFORCE_STREAM_COALESCE_READS=false`` turns it off.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from starlette.types import ASGIApp, Receive, Scope, Send


class OtherTraffic:
    """The requests this process serves besides streams: how many now, and when the last ended.

    One per process (``TRAFFIC``): the HTTP middleware (``MarkTraffic``) and the gRPC
    handlers (app/grpc/server.py) count themselves in, every loop's coalescer reads it.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock, self.in_flight, self.last_end = clock, 0, float("-inf")
        # One loop per process in a deployment; tests run several apps in threads of one
        # process, whose counts must not be lost (a lost -1 would end coalescing for good).
        self._lock = threading.Lock()

    @contextmanager
    def serving(self) -> Iterator[None]:
        """Count one request in while the block runs (its ``await`` included)."""
        with self._lock:
            self.in_flight += 1
        try:
            yield
        finally:
            with self._lock:
                self.in_flight -= 1
                self.last_end = self.clock()

    def recent(self, quiet_s: float) -> bool:
        """Whether a request is in flight or ended less than ``quiet_s`` ago."""
        return self.in_flight > 0 or self.clock() - self.last_end < quiet_s


TRAFFIC = OtherTraffic()


class MarkTraffic:
    """ASGI middleware: every HTTP request counts as other traffic while it is served."""

    def __init__(self, app: ASGIApp, traffic: OtherTraffic = TRAFFIC) -> None:
        self.app, self.traffic = app, traffic

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        with self.traffic.serving():
            await self.app(scope, receive, send)


class ReadCoalescer:
    """One per event loop: the engines' next tick times, and the sleep until the earliest."""

    def __init__(self, *, margin_s: float = 0.0005, min_frames: int = 8,
                 quiet_s: float = 0.25, traffic: OtherTraffic = TRAFFIC,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        # margin_s: wake this long before the tick is due, to read the sockets first.
        self.margin_s, self.min_frames, self._sleep = margin_s, min_frames, sleep
        self.quiet_s, self.traffic = quiet_s, traffic
        self._due: dict[int, float] = {}  # engine id → when its next tick is due
        # For the dashboard's counters: sleeps taken, their seconds, and sleeps left out
        # because other traffic was recent.
        self.sleeps, self.slept_s, self.kept_awake = 0, 0.0, 0

    def wake_at(self, engine: int, frames: int, next_due: float, now: float) -> float | None:
        """An engine ticked ``frames`` frames: when to sleep until, or None (too few frames).

        All times are the engine's clock (``time.monotonic``). The answer is shortly before
        the earliest due tick of the loaded engines. Engines whose due time has passed
        (idle ones) are forgotten, so they never cut a sleep short.
        """
        if frames < self.min_frames:
            self._due.pop(engine, None)
            return None
        self._due = {k: t for k, t in self._due.items() if t > now}
        self._due[engine] = next_due
        return min(self._due.values()) - self.margin_s

    def sleep_until(self, wake: float, now: float) -> float:
        """Sleep until ``wake`` unless other traffic is recent (``OtherTraffic.recent``).

        The engine yields to the loop once between ``wake_at`` and this call, so a
        request read just before the tick has started (and counts) by then.
        """
        rest = wake - now
        if rest <= 0:
            return 0.0
        if self.traffic.recent(self.quiet_s):
            self.kept_awake += 1
            return 0.0
        self._sleep(rest)
        self.sleeps += 1
        self.slept_s += rest
        return rest

    def counters(self) -> dict[str, float]:
        """Sleeps taken, seconds slept, and sleeps left out for other traffic."""
        return {"sleeps": self.sleeps, "slept_s": round(self.slept_s, 3),
                "kept_awake": self.kept_awake}

    def forget(self, engine: int) -> None:
        """The engine stopped: its ticks no longer bound the sleep."""
        self._due.pop(engine, None)
