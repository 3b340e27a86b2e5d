"""Recent estimates of every live stream, kept for the dashboard's live panel."""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from app.streaming._fastlane import live_record

F32 = NDArray[np.float32]


@dataclass
class LiveStream:
    """One stream's description and its latest estimates (and FSR, newton).

    The recent samples are kept as the frames' own arrays in a deque, trimmed to about
    ``capacity`` samples: appending a frame is O(1) with no copy (a frame's estimates
    are fresh arrays of their tick), and the copy into one array happens only when the
    dashboard asks (``since``). A ring written per frame cost ~8 small numpy calls a
    frame, the largest Python item of the socket path after the codec.
    """

    id: str
    model: str
    context: str
    mode: str
    label: str
    capacity: int
    rate_hz: float = 300.0
    opened_at: float = field(default_factory=time.time)
    last_seen: float = field(default_factory=time.time)
    count: int = 0  # samples seen since open; the newest `capacity` are kept
    frames: int = 0
    errors: int = 0
    _chunks: deque[tuple[int, F32, F32 | None]] = field(default_factory=deque, repr=False)
    _kept: int = 0  # samples in _chunks

    # Append one frame's estimates (and FSR); ``now``: time.time(), if the caller has it.
    # Compiled (app/streaming/_fastlane.pyx): it runs once per frame of every stream.
    record = live_record

    def since(self, after: int) -> tuple[int, F32, F32]:
        """Return (first index, estimates, FSR) of the samples after index ``after``."""
        first = max(after, self.count - self.capacity, 0)
        est, fsr = [], []
        for start, e, f in list(self._chunks):
            lo = max(first - start, 0)
            if lo >= len(e):
                continue
            est.append(np.asarray(e[lo:], np.float32))
            fsr.append(np.full(len(e) - lo, np.nan, np.float32) if f is None
                       else np.asarray(f[lo:], np.float32))
        if not est:
            empty = np.zeros(0, np.float32)
            return first, empty, empty.copy()
        return first, np.concatenate(est), np.concatenate(fsr)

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
            rate_hz: float = 300.0) -> LiveStream:
        """Register an opened stream."""
        s = LiveStream(id=id, model=model, context=context, mode=mode, label=label,
                       capacity=self.capacity, rate_hz=rate_hz)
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
