"""Settings of the stream endpoint (``TIPFORCE_STREAM_<FIELD>`` in the environment).

A part of the one ``app.settings.Settings`` (its ``stream`` field), read with it.
"""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.streaming.frames import Strategy


class StreamSettings(BaseSettings):
    """Limits and timeouts of ``WS /v2/models/{name}/stream``."""

    model_config = SettingsConfigDict(env_prefix="TIPFORCE_STREAM_", extra="ignore")

    # Triton's sequence batcher frees an idle sequence's slot after 1 s by default; a
    # robot between trials pauses longer, so the default here is more forgiving.
    idle_timeout_s: float = Field(default=10.0, gt=0)
    open_timeout_s: float = Field(default=10.0, gt=0)
    max_streams: int = Field(default=4096, ge=1, description="Slots per model version.")
    max_rows_per_frame: int = Field(default=3000, ge=1)
    max_message_bytes: int = Field(default=4 * 1024 * 1024, ge=1024)
    # Messages a socket may have waiting unanswered (picows path; uvicorn's own WebSocket
    # stacks stop reading instead): over it the socket is closed with 1008.
    max_queued: int = Field(default=256, ge=8)
    strategy: Strategy = "batched"
    # ONNX Runtime in a worker thread (it releases the GIL, so sockets are served while a
    # tick computes). False runs ticks on the event loop: two thread wake-ups fewer per
    # tick. Unset (the default): offload only when this process may run on more than one
    # core; on one (a pinned process) the thread cannot run beside the loop, and the
    # hand-offs are pure cost (docs/results/streaming.md).
    offload: bool | None = None
    # The shortest time between two ticks' starts: frames arriving meanwhile share the
    # next tick (at most this much added latency; 0: a tick as soon as a frame is due).
    # 8 ms: at 300 robots ~70 frames share a tick. Against 5 ms it took 4-9 % off the
    # server's CPU per sample in alternating runs, for p99 7.4 → 10.5 ms at 300 robots and
    # 5.8 → 9.0 ms at 10, well inside a 33 ms frame period (docs/results/streaming.md,
    # seventh session).
    min_tick_interval_s: float = Field(default=0.008, ge=0, le=0.05)
    # Under stream load (ticks of ≥ 8 frames) the event loop reads its sockets in one
    # burst per tick instead of waking per frame: 3-7 % less server CPU per sample. Never
    # while an HTTP request or gRPC call is in flight or ended < 0.25 s ago; a request that
    # finds the loop asleep waits up to one tick (app/streaming/coalesce.py). false: off.
    coalesce_reads: bool = True
    # A PM QoS CPU wake-up latency (µs) held while the server runs: 0 keeps idle cores
    # polling instead of halting, where a cpuidle driver honours it (not on the VMs this
    # project is measured on: app/streaming/cpu_latency.py). Unset: none.
    cpu_latency_us: int | None = Field(default=None, ge=0)
    history_samples: int = Field(default=1500, ge=10,
                                 description="Recent samples kept per stream for the dashboard.")
    # Set by `tipforce serve --workers N` (a fresh directory per start): the processes
    # publish their live boards there, so the dashboard shows the streams of all of them.
    shared_dir: Path | None = None


def offload_ticks(setting: bool | None) -> bool:
    """Resolve ``offload``: the setting, or whether this process may use several cores."""
    if setting is not None:
        return setting
    return len(os.sched_getaffinity(0)) > 1
