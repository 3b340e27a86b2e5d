"""Recent estimates of every live stream, kept for the dashboard's live panel."""

from __future__ import annotations

import threading
import time

import numpy as np
from numpy.typing import NDArray

from app.streaming._tick import record_rows

F32 = NDArray[np.float32]


class LiveRows:
    """The recent estimates (and FSR) of every slot of an engine, one ring row per slot.

    An engine's tick writes the rows of all its frames at once (``record_many``: a few
    numpy calls a tick); a frame answered by the connection's coroutine writes its own
    (``record``). A Python object per frame (the deque of each stream's arrays that this
    replaces) touched a stream's cold objects on every frame: ~3 µs a frame at 300 robots,
    5 % of the server's CPU (docs/results/streaming.md). Unwritten ring rows cost no
    memory (zero pages); a row is cleared when its slot is handed out.
    """

    def __init__(self, slots: int, history: int) -> None:
        self.history = history
        self.est = np.zeros((slots, history), np.float32)
        self.fsr = np.zeros((slots, history), np.float32)
        self.count = np.zeros(slots, np.int64)  # samples seen since the slot was handed out
        self.frames = np.zeros(slots, np.int64)
        self.last_seen = np.zeros(slots, np.float64)  # time.time()

    def clear(self, slot: int) -> None:
        """Start a slot's row afresh (a new stream)."""
        self.count[slot] = self.frames[slot] = 0
        self.last_seen[slot] = time.time()

    def record(self, slot: int, est: F32, fsr: F32 | None, now: float | None = None) -> None:
        """Append one frame's estimates (and FSR, newton) to a slot's row."""
        self.record_many(np.array([slot]), np.asarray(est, np.float32)[None],
                         None if fsr is None else np.asarray(fsr, np.float32)[None], now)

    def record_many(self, slots: NDArray[np.int64], est: F32, fsr: F32 | None = None,
                    now: float | None = None) -> None:
        """Append each slot's frame: ``est`` (and ``fsr``) are (B, n); the slots distinct.

        Only the newest ``history`` samples of a longer frame are kept. Compiled
        (``_tick.record_rows``): the numpy calls it replaces cost ~35 µs a tick.
        """
        record_rows(self.est, self.fsr, self.count, self.frames, self.last_seen,
                    np.ascontiguousarray(slots, np.int64), np.ascontiguousarray(est, np.float32),
                    None if fsr is None else np.ascontiguousarray(fsr, np.float32),
                    time.time() if now is None else now)

    def since(self, slot: int, after: int) -> tuple[int, F32, F32]:
        """Return (first index, estimates, FSR) of a slot's samples after index ``after``."""
        count = int(self.count[slot])
        first = max(after, count - self.history, 0)
        pos = np.arange(first, count) % self.history
        return first, self.est[slot, pos], self.fsr[slot, pos]


class LiveStream:
    """One stream's description and its latest estimates (and FSR), in newton.

    The samples are its slot's row of the engine's ``LiveRows`` (the tick writes them);
    ``rows=None`` gives the stream a row of its own, of ``capacity`` samples.
    """

    def __init__(self, *, id: str, model: str, context: str, mode: str, label: str,
                 capacity: int, rate_hz: float = 300.0, rows: LiveRows | None = None,
                 slot: int = 0) -> None:
        self.id, self.model, self.context, self.mode, self.label = id, model, context, mode, label
        self.rate_hz = rate_hz
        self.rows = rows if rows is not None else LiveRows(1, capacity)
        self.slot = slot
        self.opened_at = time.time()
        self.errors = 0

    @property
    def capacity(self) -> int:
        """Samples kept (the newest ones)."""
        return self.rows.history

    @property
    def count(self) -> int:
        """Samples seen since open; the newest ``capacity`` are kept."""
        return int(self.rows.count[self.slot])

    @property
    def frames(self) -> int:
        """Frames answered since open."""
        return int(self.rows.frames[self.slot])

    @property
    def last_seen(self) -> float:
        """time.time() of the latest answered frame (or of the open)."""
        return float(self.rows.last_seen[self.slot])

    def record(self, estimate_n: F32, fsr_n: F32 | None, now: float | None = None) -> None:
        """Append one frame's estimates (and FSR) answered outside a tick's bulk write."""
        self.rows.record(self.slot, estimate_n, fsr_n, now)

    def since(self, after: int) -> tuple[int, F32, F32]:
        """Return (first index, estimates, FSR) of the samples after index ``after``."""
        return self.rows.since(self.slot, after)

    def summary(self) -> dict[str, object]:
        """Return the stream's description as JSON-ready values."""
        return {"id": self.id, "model": self.model, "context": self.context,
                "mode": self.mode, "label": self.label, "samples": self.count,
                "rate_hz": self.rate_hz,
                "frames": self.frames, "errors": self.errors,
                "opened_at": self.opened_at, "idle_s": round(time.time() - self.last_seen, 2)}


class LiveBoard:
    """The live streams of this process, by stream id."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._streams: dict[str, LiveStream] = {}
        self._lock = threading.Lock()

    def add(self, *, id: str, model: str, context: str, mode: str, label: str,
            rate_hz: float = 300.0, rows: LiveRows | None = None, slot: int = 0
            ) -> LiveStream:
        """Register an opened stream (its samples: ``slot``'s row of ``rows``)."""
        s = LiveStream(id=id, model=model, context=context, mode=mode, label=label,
                       capacity=self.capacity, rate_hz=rate_hz, rows=rows, slot=slot)
        with self._lock:
            self._streams[id] = s
        return s

    def remove(self, id: str) -> None:
        """Forget a closed stream."""
        with self._lock:
            self._streams.pop(id, None)

    def get(self, id: str) -> LiveStream | None:
        """Return a live stream or None."""
        return self._streams.get(id)

    def list(self) -> list[LiveStream]:
        """Return the live streams, oldest first."""
        with self._lock:
            return sorted(self._streams.values(), key=lambda s: s.opened_at)
