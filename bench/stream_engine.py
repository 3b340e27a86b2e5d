"""The stream engine alone, no sockets: one tick of N frames, batched vs naive, timed.

Part of bench/stream_load.py (its ``--engine`` table, or ``--engine-only``): the server's
own path for binary frames against recomputing a window per sample, in this process.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def engine_table(backbone: Path, robots: list[int], frame: int, rate: float,
                 repeats: int = 15) -> list[dict[str, Any]]:
    """Time one tick of N frames in the engine itself, batched vs naive, in this process.

    ``batched`` runs the server's own path for binary frames (``_compute_raw``: decode
    the messages, check for NaN/inf, step, convert with the version's FSR polynomial,
    encode the answers); ``naive`` recomputes a window per sample. No sockets.
    """
    import asyncio as aio

    from app.streaming.engine import VersionEngine, _Work
    from client.wire import encode_binary
    from runtime.onnx_runtime import Runtime

    rt = Runtime(backbone)
    loop = aio.new_event_loop()
    rng = np.random.default_rng(0)
    rows = []
    for n in robots:
        for strategy in ("batched", "naive"):
            eng = VersionEngine(_FsrModel(rt), capacity=n, strategy=strategy)  # type: ignore[arg-type]
            slots = [eng.allocate() for _ in range(n)]
            for slot in slots:
                eng.pool.set_context(slot, rt.baseline(), None)
            xs = [(rng.standard_normal((frame, 24)) * 0.5).astype(np.float32) for _ in slots]
            pairs = list(zip(slots, xs, strict=True))
            works = [_Work(slot, "step", x, loop.create_future()) for slot, x in pairs]
            raw = [(slot, encode_binary(1, x), 1, None, 0.0) for slot, x in pairs]
            times, cpu = [], []
            for _ in range(repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                if strategy == "batched":
                    eng._compute_raw(raw)  # type: ignore[arg-type]  # no owner is called
                else:
                    eng._compute(works)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            tick, tick_cpu = float(np.median(times)), float(np.median(cpu))
            # CPU seconds of this process (all its threads), like the server's column:
            # on a busy machine wall time also counts the time other jobs held the core.
            rows.append({"robots": n, "strategy": strategy, "tick_ms": 1e3 * tick,
                         "us_per_sample": 1e6 * tick / (n * frame),
                         "cpu_us_per_sample": 1e6 * tick_cpu / (n * frame),
                         "core_share": tick * rate / frame})
    loop.close()
    return rows


def engine_cpu_us(backbone: Path, robots: int, frame: int, *, seconds: float = 1.0,
                  cpus: set[int] | None = None) -> float:
    """The engine alone, batched: median CPU µs per sample of one tick of all robots.

    ``engine_table``'s batched row, timed for ``seconds`` (not a fixed 15 ticks) and on
    ``cpus`` (the server's core when the bench pins it). stream_load.py takes it right
    before and right after each socket run: on this kind of machine the same tick's cost
    drifted by up to 1.5× within minutes, so an engine figure taken once at the start
    made the ratio a measure of the drift.
    """
    with _on_cpus(cpus):
        eng, raw = _warm_engine(backbone, robots, frame)
        cpu: list[float] = []
        end = time.perf_counter() + seconds
        while time.perf_counter() < end or len(cpu) < 15:
            c0 = time.process_time()
            eng._compute_raw(raw)
            cpu.append(time.process_time() - c0)
        return 1e6 * float(np.median(cpu)) / (robots * frame)


def engine_paced_cpu_us(backbone: Path, frames: int, frame: int, interval: float, *,
                        seconds: float = 2.0, cpus: set[int] | None = None) -> float:
    """The engine alone as the server ran it: ticks of ``frames`` frames, ``interval`` apart.

    CPU µs per sample over ``seconds``, the core idle between ticks as the server's is
    between its ticks. ``engine_cpu_us`` runs its ticks back to back instead; on this kind
    of machine a tick right after the core had idled for a few ms cost up to 1.6× as much
    (docs/results/streaming.md), so the two bracket what the model costs inside the server.
    """
    with _on_cpus(cpus):
        eng, raw = _warm_engine(backbone, max(1, frames), frame)
        ticks, c0 = 0, time.process_time()
        start = due = time.perf_counter()
        while time.perf_counter() - start < seconds:
            eng._compute_raw(raw)
            ticks += 1
            due += interval
            time.sleep(max(0.0, due - time.perf_counter()))
        return 1e6 * (time.process_time() - c0) / (ticks * len(raw) * frame)


@contextmanager
def _on_cpus(cpus: set[int] | None) -> Iterator[None]:
    """Run the block on ``cpus`` (None: where this process already runs)."""
    keep = os.sched_getaffinity(0)
    if cpus:
        os.sched_setaffinity(0, cpus)
    try:
        yield
    finally:
        os.sched_setaffinity(0, keep)


def _warm_engine(backbone: Path, robots: int, frame: int) -> tuple[Any, list[Any]]:
    """``_batched_engine``, after three warm-up ticks."""
    eng, raw = _batched_engine(backbone, robots, frame)
    for _ in range(3):
        eng._compute_raw(raw)
    return eng, raw


def _batched_engine(backbone: Path, robots: int, frame: int) -> tuple[Any, list[Any]]:
    """A batched engine with one open slot per robot, and one raw frame per slot."""
    from app.streaming.engine import VersionEngine
    from client.wire import encode_binary
    from runtime.onnx_runtime import Runtime

    rt = Runtime(backbone)
    eng = VersionEngine(_FsrModel(rt), capacity=robots)  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    raw = []
    for _ in range(robots):
        slot = eng.allocate()
        eng.pool.set_context(slot, rt.baseline(), None)
        x = (rng.standard_normal((frame, 24)) * 0.5).astype(np.float32)
        raw.append((slot, encode_binary(1, x), 1, None, 0.0))
    return eng, raw


class _FsrModel:  # the part of a LoadedModel the engine uses (LoadedModel.to_newton)
    def __init__(self, rt: Any) -> None:
        from registry.models.registration import NOMINAL_FSR_COEFFS

        self.runtime = rt
        self.fsr_coeffs = np.asarray(NOMINAL_FSR_COEFFS, np.float64)  # what the bench registers

    def to_newton(self, adc: np.ndarray) -> np.ndarray:
        return np.polyval(self.fsr_coeffs, adc.astype(np.float64)).astype(np.float32)
