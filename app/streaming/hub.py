"""The streams of one server process: an engine per loaded model version and the live board."""

from __future__ import annotations

import gc
import os
import threading
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any

import numpy as np
from fastapi import FastAPI
from numpy.typing import NDArray

from app.serving.dataplane import DataPlane
from app.serving.models import LoadedModel
from app.state import Services
from app.streaming.coalesce import ReadCoalescer
from app.streaming.engine import VersionEngine
from app.streaming.live import LiveBoard
from app.streaming.metrics import FRAME_SECONDS, FRAMES, observe_many
from app.streaming.settings import StreamSettings, offload_ticks
from app.streaming.shared import SharedBoard


class StreamHub:
    """Engines keyed by model version id, sharing one ONNX Runtime worker thread."""

    def __init__(self, services: Services, settings: StreamSettings | None = None,
                 plane: DataPlane | None = None) -> None:
        self.services = services
        self.plane = plane or services.dataplane  # resolves every open and context switch
        self.settings = settings or StreamSettings()
        self.live = LiveBoard(self.settings.history_samples)
        self._engines: dict[int, VersionEngine] = {}
        # Server-side time of the latest frames (taken from uvicorn's queue → estimates
        # written), so a load test can tell the server's share of a round trip.
        self.frame_seconds: deque[float] = deque(maxlen=200_000)
        # One worker: ticks of all versions run one after another while the event loop
        # (the other core) reads and writes sockets.
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="tf-stream")
        self._coalescer = ReadCoalescer() if self.settings.coalesce_reads else None
        self._lock = threading.Lock()
        self.shared = (SharedBoard(self.settings.shared_dir, self.live, self.counters)
                       if self.settings.shared_dir else None)

    def counters(self) -> dict[str, Any]:
        """Return this process's engine counters and server-side frame times."""
        engines = [{"model": e.model.version.ref, "strategy": e.strategy,
                    "slots_in_use": e.pool.in_use, "ticks": e.stats.ticks,
                    "calls": e.stats.calls, "rows": e.stats.rows,
                    "compute_s": round(e.stats.compute_s, 3),
                    "model_cpu_s": round(e.stats.model_cpu_s, 4),
                    "tick_cpu_s": round(e.stats.tick_cpu_s, 4),
                    "max_batch": e.stats.max_batch} for e in self.engines()]
        coalesced = self._coalescer.counters() if self._coalescer is not None else None
        return {"engines": engines, "frame_latency_ms": self.frame_latency_ms(),
                "coalesced_reads": coalesced}

    def overview(self) -> dict[str, Any]:
        """Return the live streams and counters of every server process (the dashboard's).

        One process: its own. With ``--workers``: every process's published board, each
        engine and latency entry tagged with its process id (latencies are per process).
        """
        if self.shared is None:
            return {"streams": [s.summary() for s in self.live.list()], **self.counters()}
        boards = [b for b in self.shared.boards() if b["pid"] != os.getpid()]
        boards.append({"pid": os.getpid(), "streams": [s.summary() for s in self.live.list()],
                       **self.counters()})
        streams = sorted((dict(s, pid=b["pid"]) for b in boards for s in b["streams"]),
                         key=lambda s: s["opened_at"])
        return {"streams": streams,
                "engines": [dict(e, pid=b["pid"]) for b in boards for e in b["engines"]],
                "frame_latency_ms": self.frame_latency_ms(),
                "processes": [{"pid": b["pid"], "streams": len(b["streams"]),
                               "frame_latency_ms": b["frame_latency_ms"],
                               "coalesced_reads": b.get("coalesced_reads")}
                              for b in boards]}

    def engine(self, model: LoadedModel) -> VersionEngine:
        """Return the engine of a loaded version (built on first use)."""
        with self._lock:
            eng = self._engines.get(model.version.id)
            if eng is None:
                eng = VersionEngine(model, capacity=self.settings.max_streams,
                                    strategy=self.settings.strategy, executor=self._executor,
                                    offload=offload_ticks(self.settings.offload),
                                    min_tick_interval_s=self.settings.min_tick_interval_s,
                                    history=self.settings.history_samples,
                                    coalescer=self._coalescer)
                eng.on_answered = partial(self._answered, FRAMES.labels(model=model.version.ref))
                self._engines[model.version.id] = eng
                _freeze_heap()
            return eng

    def _answered(self, frames: Any, seconds: NDArray[np.float64]) -> None:
        """Record the fast frames of one tick: server time per frame and the counter."""
        self.frame_seconds.extend(seconds.tolist())
        observe_many(FRAME_SECONDS, seconds)
        frames.inc(len(seconds))

    def frame_latency_ms(self) -> dict[str, float]:
        """Return p50/p99/max (ms) and count of the recorded server-side frame times."""
        if not self.frame_seconds:
            return {"n": 0}
        ms = 1e3 * np.fromiter(self.frame_seconds, np.float64, len(self.frame_seconds))
        return {"n": float(ms.size), "p50": float(np.percentile(ms, 50)),
                "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}

    def engines(self) -> list[VersionEngine]:
        """Return the engines built so far."""
        with self._lock:
            return list(self._engines.values())


def _freeze_heap() -> None:
    """Move every object alive now (the app, the loaded model) out of the collector's view.

    A full (generation 2) collection walks the whole heap: with a model and hundreds of
    streams loaded it took 12–64 ms in the stream benchmark, every stream's frames waiting
    meanwhile. Frozen objects are never scanned again, so later collections see only the
    streams' own objects. The youngest generation is collected after 10,000 net
    allocations instead of 700: a frame's objects die by reference count within its
    tick, and at 9,000 frames/s the default ran about a hundred young collections a
    second (6 % of the event loop in the flame graph of docs/results/streaming.md).
    """
    gc.freeze()
    young, middle, old = gc.get_threshold()
    gc.set_threshold(max(young, 10_000), middle, old)


_hub_lock = threading.Lock()


def hub_of(app: FastAPI) -> StreamHub:
    """Return the app's stream hub (``create_app`` builds it; made here for a bare app)."""
    with _hub_lock:
        hub: StreamHub | None = getattr(app.state, "streams", None)
        if hub is None:
            hub = StreamHub(app.state.services)
            app.state.streams = hub
        return hub
