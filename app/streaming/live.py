"""Recent estimates of every live stream, kept for the dashboard's live panel."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]


@dataclass
class LiveStream:
    """One stream's description and a ring of its latest estimates (and FSR, newton)."""

    id: str
    model: str
    context: str
    mode: str
    label: str
    capacity: int
    rate_hz: float = 300.0
    opened_at: float = field(default_factory=time.time)
    last_seen: float = field(default_factory=time.time)
    count: int = 0  # samples seen since open; the ring holds the last `capacity`
    frames: int = 0
    errors: int = 0
    estimate_n: F32 = field(init=False)
    fsr_n: F32 = field(init=False)

    def __post_init__(self) -> None:
        self.estimate_n = np.full(self.capacity, np.nan, np.float32)
        self.fsr_n = np.full(self.capacity, np.nan, np.float32)

    def record(self, estimate_n: F32, fsr_n: F32 | None) -> None:
        """Append one frame's estimates (and FSR) to the ring."""
        n = len(estimate_n)
        if n > self.capacity:  # only the newest `capacity` samples fit
            skip = n - self.capacity
            self.count += skip
            estimate_n = estimate_n[skip:]
            fsr_n = None if fsr_n is None else fsr_n[skip:]
            n = self.capacity
        start = self.count % self.capacity
        head = min(n, self.capacity - start)  # up to the end of the ring, then wrap
        for dst, src in ((self.estimate_n, estimate_n), (self.fsr_n, fsr_n)):
            if src is None:
                dst[start:start + head] = np.nan
                dst[:n - head] = np.nan
            else:
                dst[start:start + head] = src[:head]
                dst[:n - head] = src[head:]
        self.count += n
        self.frames += 1
        self.last_seen = time.time()

    def since(self, after: int) -> tuple[int, F32, F32]:
        """Return (first index, estimates, FSR) of the samples after index ``after``."""
        first = max(after, self.count - self.capacity, 0)
        pos = np.arange(first, self.count) % self.capacity
        return first, self.estimate_n[pos], self.fsr_n[pos]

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
