"""The stream engine: every live stream of a model version stepped together, tick by tick.

This is the "oldest" strategy of Triton's sequence batcher without its extra hop: frames
that arrive while a tick runs wait for the next one, and each tick gathers their slots'
state and contexts from the pool, makes one ONNX Runtime call per frame length (all
frames have the same length in practice) and scatters the new state back. ONNX Runtime
runs in a worker thread (it releases the GIL), so the event loop keeps reading sockets.

``strategy`` selects baselines for the benchmark: ``unbatched`` (one call per frame) and
``naive`` (recompute a full window for every sample, no state).

The numeric kernels of a tick are in ``kernels``; the queued frames and their results in
``frames``.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from typing import Literal

import numpy as np

from app.serving.models import LoadedModel
from app.streaming._fastlane import answer_frames, group_raw
from app.streaming.coalesce import ReadCoalescer
from app.streaming.frames import (
    F32,
    STRATEGIES,
    Answered,
    EngineStats,
    FastOwner,
    FrameRejected,
    Raw,
    Result,
    Strategy,
    _RawOut,
    _Work,
)
from app.streaming.kernels import MAX_ROWS_PER_CALL, TickKernels
from app.streaming.live import LiveRows
from app.streaming.metrics import TICK_ROWS
from app.streaming.pool import StatePool

__all__ = ["F32", "MAX_ROWS_PER_CALL", "STRATEGIES", "Answered", "EngineStats", "FastOwner",
           "FrameRejected", "Raw", "Result", "Strategy", "VersionEngine", "_RawOut", "_Work"]

log = logging.getLogger(__name__)


class VersionEngine(TickKernels):
    """The pool and the tick loop of one loaded model version."""

    def __init__(self, model: LoadedModel, *, capacity: int, strategy: Strategy = "batched",
                 executor: ThreadPoolExecutor | None = None, offload: bool = True,
                 min_tick_interval_s: float = 0.0, history: int = 1500,
                 coalescer: ReadCoalescer | None = None) -> None:
        # Ticks start at least this far apart: each costs a thread hand-off and an ONNX
        # Runtime call (~0.1 ms) whatever its size, so at light load one tick per frame
        # cost ten times the engine's own CPU per sample (docs/results/streaming.md).
        self.min_tick_interval_s = min_tick_interval_s
        # After a loaded tick, the loop sleeps until shortly before the next one, so it
        # reads the frames of that tick in one burst (app/streaming/coalesce.py).
        self.coalescer = coalescer
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown stream strategy {strategy!r}; expected one of "
                             f"{', '.join(STRATEGIES)}")
        self.model, self.strategy, self.offload = model, strategy, offload
        rt = model.runtime
        spec = rt.spec
        self.n_features, self.window_t = spec.n_features, spec.window
        self.fsr_coeffs = np.ascontiguousarray(model.fsr_coeffs, np.float64)
        self._state_in = [p.input for p in spec.state_pairs]
        self._state_out = [p.output for p in spec.state_pairs]
        self.pool = StatePool(capacity, state_names=self._state_in, hidden=spec.hidden,
                              d_h=spec.d_h, d_readout=spec.d_readout)
        # The dashboard's recent samples of each slot (``history`` of them): the tick
        # writes its raw frames' estimates there in one go.
        self.live_rows = LiveRows(capacity, history)
        self._step = rt.session("step")
        self._window = rt.session("window")
        self._step_outputs = ["force", *self._state_out]
        self._executor = executor or ThreadPoolExecutor(1, thread_name_prefix="tf-stream")
        self._pending: list[_Work] = []
        # Binary frames whose header was checked, queued by the compiled socket path
        # (app/streaming/_fastlane.pyx ``_take``: one tuple per frame; ``_kick`` when the
        # queue becomes non-empty). The tick reads their rows with one join and one
        # ``frombuffer``, checks them for NaN/inf with one ``isfinite``, steps them without
        # a copy per frame and answers each through its owner's ``fast_answer`` (or
        # ``fast_rejected`` for a NaN/inf, ``fast_failed`` if the tick failed).
        self._raw: list[Raw] = []
        # Told the server seconds of each tick's answered raw frames (the hub's metrics),
        # once per tick instead of once per frame.
        self.on_answered: Answered | None = None
        self._wake: asyncio.Event | None = None
        self._task: asyncio.Task[None] | None = None
        self._inflight: set[int] = set()
        self._deferred_release: set[int] = set()
        self._history: dict[int, F32] = {}  # naive: the last T-1 samples of each slot
        self.stats = EngineStats()

    # --- slots (event-loop thread only) -------------------------------------------------
    def allocate(self) -> int:
        """Return a fresh slot (zero state)."""
        slot = self.pool.allocate()
        self._history.pop(slot, None)
        self.live_rows.clear(slot)
        return slot

    def reset(self, slot: int) -> None:
        """Zero a slot's state (its frames are never in flight when the owner resets)."""
        self.pool.zero(slot)
        self._history.pop(slot, None)

    def release(self, slot: int) -> None:
        """Free a slot, after its queued or in-flight frame (if any) has been computed."""
        if (slot in self._inflight or any(w.slot == slot for w in self._pending)
                or any(r[0] == slot for r in self._raw)):
            self._deferred_release.add(slot)
        else:
            self._history.pop(slot, None)
            self.pool.release(slot)

    # --- submission ---------------------------------------------------------------------
    async def submit(self, slot: int, x: F32, kind: Literal["step", "window"] = "step"
                     ) -> Result:
        """Queue one frame of a slot for the next tick and wait for its estimates."""
        loop = asyncio.get_running_loop()
        work = _Work(slot=slot, kind=kind, x=x, future=loop.create_future())
        self._enqueue(work)
        assert work.future is not None
        return await work.future

    def _enqueue(self, work: _Work) -> None:
        self._pending.append(work)
        self._kick()

    def _kick(self) -> None:
        if self._task is None or self._task.done():
            self._wake = asyncio.Event()
            self._task = asyncio.get_running_loop().create_task(
                self._run(), name="tipforce-stream-ticks")
        assert self._wake is not None
        self._wake.set()

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        assert self._wake is not None
        # Not loop.time(): uvloop's counts whole milliseconds (libuv's uv_now), which
        # rounded the coalescer's 0.5 ms margin before a due tick away.
        clock = time.monotonic
        last = 0.0
        while True:
            await self._wake.wait()
            self._wake.clear()
            wait = last + self.min_tick_interval_s - clock()
            if wait > 0:  # let more frames join this tick
                await asyncio.sleep(wait)
            last = clock()
            batch, self._pending = self._pending, []
            raw, self._raw = self._raw, []
            if not batch and not raw:
                continue
            TICK_ROWS.observe(len(batch) + len(raw))
            self._inflight = {w.slot for w in batch} | {r[0] for r in raw}
            try:
                if self.offload:
                    results, raw_out = await loop.run_in_executor(
                        self._executor, self._tick, batch, raw)
                else:  # on the loop: no thread wake-ups, but no socket I/O meanwhile
                    results, raw_out = self._tick(batch, raw)
            except Exception as exc:  # a failed call fails its frames, not the loop
                log.exception("stream tick failed")
                for w in batch:
                    w.finish(exc)
                for r in raw:
                    r[3].fast_failed(exc)
            else:
                self._inflight = set()  # the callbacks may release or resubmit their slots
                for w, res in zip(batch, results, strict=True):
                    try:
                        w.finish(res)
                    except Exception:  # one socket's failure is not the tick's
                        log.exception("stream frame callback failed")
                if raw_out is not None:
                    self._answer_raw(raw, raw_out)
            finally:
                self._inflight = set()
                queued = ({w.slot for w in self._pending} | {r[0] for r in self._raw}
                          if self._deferred_release else set())  # their frames run next tick
                for slot in [s for s in self._deferred_release if s not in queued]:
                    self._deferred_release.discard(slot)
                    self._history.pop(slot, None)
                    self.pool.release(slot)
            if self.coalescer is not None:
                wake = self.coalescer.wake_at(id(self), len(batch) + len(raw),
                                              last + self.min_tick_interval_s, clock())
                if wake is not None:
                    await asyncio.sleep(0)  # requests read before the tick start (and count)
                    if self.coalescer.sleep_until(wake, clock()) > 0:
                        # Let the loop read what arrived meanwhile before the next tick
                        # starts. Without it, a tick due at once (the margin rounded away
                        # or overslept) ran without those frames: they waited one more
                        # tick (p99 17 instead of 10 ms at 300 robots).
                        await asyncio.sleep(0)

    def _answer_raw(self, raw: list[Raw], out: _RawOut) -> None:
        """Hand each raw frame its answer (loop thread); report the answered ones' times.

        Compiled (``answer_frames``, app/streaming/_fastlane.pyx): per frame, the owner's
        ``fast_answer`` with its message (the tick wrote the estimates to ``live_rows``),
        ``fast_rejected`` for a NaN/inf, else ``fast_failed``; one socket's failure is
        logged, not the tick's.
        """
        t0s = answer_frames(raw, out.messages, out.where, out.errors, FrameRejected, log)
        if t0s and self.on_answered is not None:
            self.on_answered(time.perf_counter() - np.array(t0s))

    def close(self) -> None:
        """Stop the tick loop."""
        if self.coalescer is not None:
            self.coalescer.forget(id(self))
        if self._task is not None:
            self._task.cancel()

    # --- compute (worker thread) --------------------------------------------------------
    def _tick(self, batch: list[_Work], raw: list[Raw]
              ) -> tuple[list[Result | BaseException], _RawOut | None]:
        results = self._compute(batch) if batch else []
        raw_out = None
        if raw:
            start, c0 = time.perf_counter(), time.thread_time()
            raw_out = self._compute_raw(raw)
            self.stats.tick_cpu_s += time.thread_time() - c0
            self.stats.ticks += not batch  # _compute counted it otherwise
            self.stats.max_batch = max(self.stats.max_batch, len(batch) + len(raw))
            self.stats.compute_s += time.perf_counter() - start
        return results, raw_out

    def _compute(self, batch: list[_Work]) -> list[Result | BaseException]:
        start = time.perf_counter()
        adc: list[F32 | None] = [None] * len(batch)
        groups: dict[tuple[str, int], list[int]] = defaultdict(list)
        for i, w in enumerate(batch):
            if self.strategy == "naive" and w.kind == "step":
                adc[i] = self._naive(w)
            elif self.strategy == "unbatched":
                groups[(w.kind, -1 - i)].append(i)  # one group, one call per frame
            else:
                groups[(w.kind, w.x.shape[-2])].append(i)
        for (kind, _), members in groups.items():
            outs = (self._steps if kind == "step" else self._windows)(
                [batch[i] for i in members])
            for i, out in zip(members, outs, strict=True):
                adc[i] = out
        self.stats.ticks += 1
        self.stats.max_batch = max(self.stats.max_batch, len(batch))
        results: list[Result | BaseException] = list(self._finish(batch, adc))
        self.stats.compute_s += time.perf_counter() - start
        return results

    def _compute_raw(self, raw: list[Raw]) -> _RawOut:
        """Step the raw frames of a tick: decode, check, step and encode, per frame length."""
        out = _RawOut([], np.full((len(raw), 2), -1, np.int64), {})
        wall = time.time()
        for members, x, slots, seqs in group_raw(raw):
            finite = np.isfinite(x).all(axis=(1, 2))
            if not finite.all():
                for bad in np.flatnonzero(~finite):
                    out.errors[int(members[bad])] = FrameRejected()
                members, x, slots, seqs = members[finite], x[finite], slots[finite], seqs[finite]
                if not len(members):
                    continue
            adc = self._step_rows(slots, x)
            newton, msgs, spans = self._encode(slots, seqs, adc)
            self.live_rows.record_many(slots, newton, None, wall)
            out.where[members, 0] = len(out.messages)
            out.where[members, 1] = np.arange(len(members))
            out.messages.append((msgs, spans))
        return out
