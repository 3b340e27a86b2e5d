"""The robots of bench/stream_load.py: N robots at 300 Hz in one process, JSON results out.

Each robot opens a stream (a regime's context, binary frames), sends a frame of
``--frame`` samples every frame/rate seconds on its own schedule (random phase), waits
for the estimates and records the latency; the process prints one JSON line of counts
and percentiles. stream_load.py starts several of these next to the server.

    python bench/stream_robots.py --url ws://127.0.0.1:8000/v2/models/bench/stream --robots 100

With GCLOG=1 in the environment, collections longer than 1 ms are printed (here and in
the bench server).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from picows import WSListener, WSMsgType, ws_connect
from stream_robots_asyncio import REGIMES

from client.wire import _EST_HEAD, ESTIMATE_MAGIC, HEADER_BYTES, KIND_ESTIMATES, encode_binary


def gc_log() -> None:
    """With GCLOG=1 in the environment, print every collection longer than 1 ms."""
    if not os.environ.get("GCLOG"):
        return
    import gc

    started: list[float] = [0.0]

    def log(phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            started[0] = time.perf_counter()
            return
        ms = (time.perf_counter() - started[0]) * 1e3
        if ms > 1:
            print(f"GC gen{info['generation']} {ms:.1f} ms at {time.time():.1f} "
                  f"pid {os.getpid()}", file=sys.stderr, flush=True)

    gc.callbacks.append(log)


# --- the robots, on picows callbacks --------------------------------------------------------
# At 300 robots the asyncio-streams robots (bench/stream_robots_asyncio.py, --client asyncio)
# needed a whole core on a slow machine of
# this kind (a task, a wait_for timeout and two readexactly per frame), so their own
# queueing showed up as the server's latency. These are callbacks, as the server's path
# is: picows frames and masks in Cython, a send is scheduled with call_at, and one timer
# per process checks the 1 s reply timeout instead of one per frame.
class Frames:
    """The binary frames a robot sends: frame k carries rows[(k·frame) mod (n − frame)],
    as the asyncio robot's do, with seq k + 1 (encoded once per distinct body)."""

    def __init__(self, rows: np.ndarray, frame: int) -> None:
        n = len(rows)
        cycle = (n - frame) // int(np.gcd(frame, n - frame))
        self.frame = frame
        self.bodies = [rows[(k * frame) % (n - frame):][:frame].astype("<f4").tobytes()
                       for k in range(cycle)]
        self.head = encode_binary(0, rows[:frame])[:HEADER_BYTES]

    def message(self, k: int) -> bytes:
        """Frame k's message: the header with seq k + 1 (offset 8, uint64), then its rows."""
        head = self.head
        return (head[:8] + (k + 1).to_bytes(8, "little") + head[16:]
                + self.bodies[k % len(self.bodies)])


class PicowsRobot(WSListener):  # type: ignore[misc]
    """One robot: open, then a frame every period; the latency of each reply."""

    def __init__(self, i: int, frames: Frames, period: float, start_at: float,
                 end_at: float, out: list[float], counts: dict[str, int],
                 done: asyncio.Future[None]) -> None:
        super().__init__()
        self.i, self.frames, self.period = i, frames, period
        self.end_at, self.out, self.counts, self.done = end_at, out, counts, done
        self.t0 = start_at + random.random() * period
        self.k, self.transport, self.sent_at = 0, None, 0.0
        self.waiting = False  # a frame is out, its reply not yet in
        self.opened = False
        self.loop = asyncio.get_running_loop()

    def on_ws_connected(self, transport: Any) -> None:
        self.transport = transport
        surface, tool = REGIMES[self.i % len(REGIMES)]
        transport.send(WSMsgType.TEXT, json.dumps(
            {"type": "open", "surface": surface, "tool": tool,
             "label": f"robot-{self.i}"}).encode())

    def _due(self) -> float:
        return self.t0 + self.k * self.period

    def schedule(self) -> None:
        due = self._due()
        if due > self.end_at:
            self.finish()
            return
        delay = due - time.perf_counter()
        if delay > 0:
            self.loop.call_later(delay, self.send_frame)
        else:
            self.send_frame()

    def send_frame(self) -> None:
        if self.done.done() or self.transport is None:
            return
        self.sent_at = time.perf_counter()
        self.waiting = True
        self.transport.send(WSMsgType.BINARY, self.frames.message(self.k))
        self.counts["sent"] += 1

    def on_ws_frame(self, transport: Any, frame: Any) -> None:
        kind = frame.msg_type
        if not self.opened:
            if kind is WSMsgType.TEXT and json.loads(frame.get_payload_as_bytes()).get(
                    "type") == "opened":
                self.opened = True
                self.schedule()
            else:
                self.counts["open_failed"] += 1
                self.finish()
            return
        if kind is not WSMsgType.BINARY or not self.waiting:
            if kind is WSMsgType.CLOSE:
                self.finish()
            return
        got = time.perf_counter()
        self.waiting = False
        reply = frame.get_payload_as_bytes()
        magic, est_kind, _, _, seq, n = _EST_HEAD.unpack_from(reply)
        if (magic == ESTIMATE_MAGIC and est_kind == KIND_ESTIMATES and seq == self.k + 1
                and n == self.frames.frame):
            due = self._due()
            self.counts["answered"] += 1
            self.counts["samples"] += n
            self.out.append(got - self.sent_at)
            if got - due > self.period or self.sent_at - due > self.period:
                self.counts["late"] += 1
        self.k += 1
        self.schedule()

    def timed_out(self, now: float) -> bool:
        return self.waiting and now - self.sent_at > 1.0

    def finish(self) -> None:
        if not self.done.done():
            self.done.set_result(None)
        if self.transport is not None and not self.transport.is_disconnected:
            self.transport.send_close(1000)
            self.transport.disconnect()

    def on_ws_disconnected(self, transport: Any) -> None:
        if not self.done.done():
            self.counts["errors"] += 1
            self.done.set_result(None)


async def picows_robots(url: str, robots: int, rows: np.ndarray, *, duration: float,
                        rate: float, frame: int, start_at: float, out: list[float],
                        counts: dict[str, int]) -> None:
    """Run the robots on picows callbacks until every one is done."""
    frames = Frames(rows, frame)
    loop = asyncio.get_running_loop()
    period = frame / rate
    listeners = []

    def factory(i: int, done: asyncio.Future[None]) -> Any:  # picows calls it with no args
        return lambda: PicowsRobot(i, frames, period, start_at, start_at + duration, out,
                                   counts, done)

    for i in range(robots):
        done: asyncio.Future[None] = loop.create_future()
        try:
            _, lis = await ws_connect(factory(i, done), url)
        except Exception:  # refused, or the upgrade failed (picows' own errors)
            counts["open_failed"] += 1
            continue
        listeners.append(lis)

    async def watchdog() -> None:  # the 1 s reply timeout of every robot, 10 times a second
        while True:
            await asyncio.sleep(0.1)
            now = time.perf_counter()
            for lis in listeners:
                if lis.timed_out(now):
                    lis.finish()

    dog = loop.create_task(watchdog())
    try:
        await asyncio.gather(*(lis.done for lis in listeners))
    finally:
        dog.cancel()
        for lis in listeners:
            lis.finish()


async def load_main(url: str, robots: int, duration: float, rate: float, frame: int,
                    seed: int, client: str = "picows") -> dict[str, Any]:
    """Run the robots and return counts and latency percentiles."""
    rng = np.random.default_rng(seed)
    rows = (rng.standard_normal((3000, 24)) * 0.5).astype(np.float32)
    out: dict[str, list[float]] = {"latency": []}
    counts = dict.fromkeys(("sent", "answered", "samples", "dropped", "late", "errors",
                            "open_failed"), 0)
    # Robots connect during a 2 s ramp; the measured window starts after it.
    start_at = time.perf_counter() + 2.0 + robots / 500
    # the same instant on the wall clock, which the bench shares with this process
    window_start = time.time() + (start_at - time.perf_counter())
    cpu0, t0 = time.process_time(), time.perf_counter()
    if client == "picows":
        await picows_robots(url, robots, rows, duration=duration, rate=rate, frame=frame,
                            start_at=start_at, out=out["latency"], counts=counts)
    else:
        from stream_robots_asyncio import robot

        await asyncio.gather(*(robot(i, url, rows, duration=duration, rate=rate, frame=frame,
                                     start_at=start_at, out=out, counts=counts)
                               for i in range(robots)))
    lat = np.asarray(out["latency"]) * 1e3
    expected = robots * int(duration * rate / frame)
    # Every frame that was due but never answered (timeouts, closed sockets) is dropped.
    counts["dropped"] = max(0, expected - counts["answered"])
    return {**counts, "expected": expected,
            "p50_ms": float(np.percentile(lat, 50)) if lat.size else float("nan"),
            "p99_ms": float(np.percentile(lat, 99)) if lat.size else float("nan"),
            "max_ms": float(lat.max()) if lat.size else float("nan"),
            "gen_cpu_s": time.process_time() - cpu0, "gen_wall_s": time.perf_counter() - t0,
            # From the first due frame to the last reply: longer than --duration when the
            # server fell behind (each robot still sends every frame due in the window).
            "active_s": time.perf_counter() - start_at,
            # the measured window (every robot open, frames due), on the wall clock
            "window": [window_start, window_start + duration]}


def main() -> None:
    """Run the robots (uvloop, like the server) and print their results as one JSON line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--url", required=True)
    ap.add_argument("--robots", type=int, required=True)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=300.0)
    ap.add_argument("--frame", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--client", choices=("picows", "asyncio"), default="picows",
                    help="robots on picows callbacks, or on asyncio streams (MiniWS)")
    args = ap.parse_args()
    gc_log()
    import uvloop  # the server's loop too (uvicorn picks it): keep the load generator light

    print(json.dumps(uvloop.run(load_main(args.url, args.robots, args.duration, args.rate,
                                          args.frame, args.seed, args.client))))


if __name__ == "__main__":
    main()
