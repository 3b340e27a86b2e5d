"""Per model version inference statistics, as Triton's model statistics extension counts them.

Counted in this process for REST and gRPC inference (with ``serve --workers N`` each process
answers its own): requests that succeeded and failed with their time, the windows inferred
(``inference_count``), the model calls (``execution_count``), the time spent reading the
input (``compute_input``), in ONNX Runtime (``compute_infer``) and encoding the answer
(``compute_output``), per batch size too. Durations are nanoseconds. ``queue`` is always
zero: a request runs on arrival (no dynamic batcher), and a stream's ticks are counted
by the stream engine, not here.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

STAT_NAMES = ("success", "fail", "queue", "compute_input", "compute_infer", "compute_output",
              "cache_hit", "cache_miss")


@dataclass
class Duration:
    """A count and a total duration in nanoseconds (Triton's StatisticDuration)."""

    count: int = 0
    ns: int = 0

    def add(self, seconds: float, n: int = 1) -> None:
        """Add ``n`` events that took ``seconds`` together."""
        self.count += n
        self.ns += int(seconds * 1e9)

    def as_dict(self) -> dict[str, int]:
        """Return ``{"count", "ns"}``."""
        return {"count": self.count, "ns": self.ns}


@dataclass
class VersionStats:
    """Every counter of one model version."""

    name: str
    version: str
    last_inference_ms: int = 0
    inference_count: int = 0
    execution_count: int = 0
    durations: dict[str, Duration] = field(
        default_factory=lambda: {k: Duration() for k in STAT_NAMES})
    batches: dict[int, dict[str, Duration]] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Return the statistics in the JSON form of Triton's REST extension."""
        return {"name": self.name, "version": self.version,
                "last_inference": self.last_inference_ms,
                "inference_count": self.inference_count,
                "execution_count": self.execution_count,
                "inference_stats": {k: d.as_dict() for k, d in self.durations.items()},
                "batch_stats": [{"batch_size": b, **{k: d.as_dict() for k, d in v.items()}}
                                for b, v in sorted(self.batches.items())],
                "memory_usage": []}


@dataclass(frozen=True)
class Timing:
    """How long the parts of one successful request took, in seconds."""

    total: float
    compute_input: float
    compute_infer: float
    compute_output: float
    batch: int


class Statistics:
    """The statistics of every model version this process answered, thread-safe."""

    def __init__(self) -> None:
        self._stats: dict[tuple[str, str], VersionStats] = {}
        self._lock = threading.Lock()

    def _of(self, name: str, version: str) -> VersionStats:
        found = self._stats.get((name, version))
        if found is None:
            found = self._stats[(name, version)] = VersionStats(name, version)
        return found

    def success(self, name: str, version: int, timing: Timing) -> None:
        """Count a request answered (its windows, one model call) and its timing."""
        with self._lock:
            st = self._of(name, str(version))
            st.last_inference_ms = int(time.time() * 1000)
            st.inference_count += timing.batch
            st.execution_count += 1
            st.durations["success"].add(timing.total)
            st.durations["queue"].add(0.0)
            parts = {"compute_input": timing.compute_input,
                     "compute_infer": timing.compute_infer,
                     "compute_output": timing.compute_output}
            batch = st.batches.setdefault(timing.batch, {k: Duration() for k in parts})
            for key, seconds in parts.items():
                st.durations[key].add(seconds)
                batch[key].add(seconds)

    def failure(self, name: str, version: int, seconds: float) -> None:
        """Count a request of a known version that failed."""
        with self._lock:
            self._of(name, str(version)).durations["fail"].add(seconds)

    def report(self, name: str | None = None, version: int | None = None
               ) -> list[dict[str, Any]]:
        """Return the statistics of every version (of one model, or of one version)."""
        with self._lock:
            found = [s.as_dict() for (n, v), s in sorted(self._stats.items())
                     if (name is None or n == name) and (version is None or v == str(version))]
        if name is not None and version is not None and not found:
            found = [VersionStats(name, str(version)).as_dict()]  # known, not yet called
        return found
