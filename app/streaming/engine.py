"""The stream engine: every live stream of a model version stepped together, tick by tick.

This is the "oldest" strategy of Triton's sequence batcher without its extra hop: frames
that arrive while a tick runs wait for the next one, and each tick gathers their slots'
state and contexts from the pool, makes one ONNX Runtime call per frame length (all
frames have the same length in practice) and scatters the new state back. ONNX Runtime
runs in a worker thread (it releases the GIL), so the event loop keeps reading sockets.

``strategy`` selects baselines for the benchmark: ``unbatched`` (one call per frame) and
``naive`` (recompute a full window for every sample, no state).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import defaultdict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from app.serving.models import LoadedModel
from app.streaming.codec import estimates_messages
from app.streaming.metrics import TICK_ROWS
from app.streaming.pool import StatePool
from client.wire import HEADER_BYTES

F32 = NDArray[np.float32]
Strategy = Literal["batched", "unbatched", "naive"]
STRATEGIES: tuple[Strategy, ...] = ("batched", "unbatched", "naive")
MAX_ROWS_PER_CALL = 2048  # B×T of one step call
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Result:
    """Estimates of one frame: ADC, newton and the interval bounds (newton) if known."""

    adc: F32
    newton: F32
    interval: tuple[F32, F32] | None


class FrameRejected(Exception):
    """A raw frame failed the tick's vectorised check (a NaN or inf): never stepped."""


class FastOwner(Protocol):
    """Who queued a raw binary frame (the callback socket path): told once per frame."""

    def fast_answer(self, seq: int, message: NDArray[np.uint8], newton: F32,
                    wall: float) -> bool:
        """Write the frame's estimates message; return whether it was sent."""

    def fast_rejected(self, data: bytes) -> None:
        """The frame has a NaN or inf: hand it to the exact per-frame check."""

    def fast_failed(self, exc: BaseException) -> None:
        """The tick failed."""


# A raw frame waiting for its tick: slot, the message (header first), seq, owner, and
# perf_counter() when it was queued. A tuple, not an object: one is made per frame.
Raw = tuple[int, bytes, int, FastOwner, float]
Answered = Callable[[NDArray[np.float64]], None]  # server seconds of a tick's answered frames


@dataclass
class _RawOut:
    """A tick's answers to its raw frames, by frame: message and newton, or an error."""

    messages: list[NDArray[np.uint8] | None]
    newton: list[F32 | None]
    errors: dict[int, BaseException]


@dataclass(slots=True)
class _Work:
    slot: int
    kind: Literal["step", "window"]
    x: F32  # step: (T, F); window: (W, T, F); a raw frame's rows once the tick decoded it
    future: asyncio.Future[Result] | None = field(repr=False)

    def finish(self, outcome: Result | BaseException) -> None:
        """Hand the frame's estimates (or the tick's error) to whoever waits."""
        if self.future is not None and not self.future.done():
            if isinstance(outcome, BaseException):
                self.future.set_exception(outcome)
            else:
                self.future.set_result(outcome)


@dataclass
class EngineStats:
    """Counters of one engine (read by the dashboard and the benchmark)."""

    ticks: int = 0
    calls: int = 0
    rows: int = 0
    compute_s: float = 0.0
    max_batch: int = 0


class VersionEngine:
    """The pool and the tick loop of one loaded model version."""

    def __init__(self, model: LoadedModel, *, capacity: int, strategy: Strategy = "batched",
                 executor: ThreadPoolExecutor | None = None, offload: bool = True,
                 min_tick_interval_s: float = 0.0) -> None:
        # Ticks start at least this far apart: each costs a thread hand-off and an ONNX
        # Runtime call (~0.1 ms) whatever its size, so at light load one tick per frame
        # cost ten times the engine's own CPU per sample (docs/results/streaming.md).
        self.min_tick_interval_s = min_tick_interval_s
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown stream strategy {strategy!r}; expected one of "
                             f"{', '.join(STRATEGIES)}")
        self.model, self.strategy, self.offload = model, strategy, offload
        rt = model.runtime
        spec = rt.spec
        self.n_features, self.window_t = spec.n_features, spec.window
        self._state_in = [p.input for p in spec.state_pairs]
        self._state_out = [p.output for p in spec.state_pairs]
        self.pool = StatePool(capacity, state_names=self._state_in, hidden=spec.hidden,
                              d_h=spec.d_h, d_readout=spec.d_readout)
        self._step = rt.session("step")
        self._window = rt.session("window")
        self._step_outputs = ["force", *self._state_out]
        self._executor = executor or ThreadPoolExecutor(1, thread_name_prefix="tf-stream")
        self._pending: list[_Work] = []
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

    def submit_raw(self, slot: int, data: bytes, seq: int, owner: FastOwner) -> None:
        """Queue a binary frame whose header was checked; the tick decodes and checks rows.

        The hot path of the callback socket (app/streaming/fastws.py): one tuple per
        frame, and after the tick one ``owner.fast_answer`` call with the frame's
        encoded estimates. The rows of all raw frames of a tick are read with one join
        and one ``frombuffer``, checked for NaN/inf with one ``isfinite`` and stepped
        without a copy per frame; a frame that fails goes to ``owner.fast_rejected``.
        """
        self._raw.append((slot, data, seq, owner, time.perf_counter()))
        self._kick()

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
        last = 0.0
        while True:
            await self._wake.wait()
            self._wake.clear()
            wait = last + self.min_tick_interval_s - loop.time()
            if wait > 0:  # let more frames join this tick
                await asyncio.sleep(wait)
            last = loop.time()
            batch, self._pending = self._pending, []
            raw, self._raw = self._raw, []
            if not batch and not raw:
                continue
            TICK_ROWS.observe(len(batch) + len(raw))
            self._inflight = {w.slot for w in batch}
            self._inflight.update(r[0] for r in raw)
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
                queued = {w.slot for w in self._pending}  # their frames run next tick
                queued.update(r[0] for r in self._raw)
                for slot in [s for s in self._deferred_release if s not in queued]:
                    self._deferred_release.discard(slot)
                    self._history.pop(slot, None)
                    self.pool.release(slot)

    def _answer_raw(self, raw: list[Raw], out: _RawOut) -> None:
        """Hand each raw frame its answer (loop thread); report the answered ones' times."""
        wall, t0s = time.time(), []
        msgs, newton, errors = out.messages, out.newton, out.errors
        for i, (_, data, seq, owner, t0) in enumerate(raw):
            try:
                msg = msgs[i]
                if msg is not None:
                    if owner.fast_answer(seq, msg, newton[i], wall):  # type: ignore[arg-type]
                        t0s.append(t0)
                elif isinstance(errors[i], FrameRejected):
                    owner.fast_rejected(data)
                else:
                    owner.fast_failed(errors[i])
            except Exception:  # one socket's failure is not the tick's
                log.exception("stream frame callback failed")
        if t0s and self.on_answered is not None:
            self.on_answered(time.perf_counter() - np.array(t0s))

    def close(self) -> None:
        """Stop the tick loop."""
        if self._task is not None:
            self._task.cancel()

    # --- compute (worker thread) --------------------------------------------------------
    def _tick(self, batch: list[_Work], raw: list[Raw]
              ) -> tuple[list[Result | BaseException], _RawOut | None]:
        results = self._compute(batch) if batch else []
        raw_out = None
        if raw:
            start = time.perf_counter()
            raw_out = self._compute_raw(raw)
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
        out = _RawOut([None] * len(raw), [None] * len(raw), {})
        groups: dict[int, list[int]] = defaultdict(list)
        for i, r in enumerate(raw):
            groups[len(r[1])].append(i)
        for length, members in groups.items():
            rows = (length - HEADER_BYTES) // (4 * self.n_features)
            joined = b"".join([raw[i][1] for i in members])
            buf = np.frombuffer(joined, np.uint8).reshape(len(members), length)
            x = buf[:, HEADER_BYTES:].view("<f4").reshape(len(members), rows, self.n_features)
            finite = np.isfinite(x).all(axis=(1, 2))
            if not finite.all():
                for bad in np.flatnonzero(~finite):
                    out.errors[members[bad]] = FrameRejected()
                members = [m for m, ok in zip(members, finite, strict=True) if ok]
                x = x[finite]
                if not members:
                    continue
            slots = np.fromiter((raw[i][0] for i in members), np.int64, len(members))
            seqs = np.fromiter((raw[i][2] for i in members), np.uint64, len(members))
            adc = self._step_rows(slots, x)
            newton, msgs = self._encode(slots, seqs, adc)
            for j, m in enumerate(members):
                out.messages[m], out.newton[m] = msgs[j], newton[j]
        return out

    def _steps(self, works: list[_Work]) -> list[F32]:
        idx = np.fromiter((w.slot for w in works), dtype=np.int64, count=len(works))
        x = np.stack([w.x for w in works]) if len(works) > 1 else works[0].x[None]  # (B,T,F)
        return list(self._step_rows(idx, x))

    def _step_rows(self, idx: NDArray[np.int64], x: F32) -> F32:
        """Step B slots by their (B, T, F) rows; return the (B, T) forces (ADC)."""
        b, t = x.shape[:2]
        state = self.pool.gather_state(idx)
        ctx = self.pool.context_rows(idx)
        # ORT's LSTM slows down once B×T outgrows the cache (B=1000, T=10 ran ~3× slower
        # per step than T=5 here): long frames of large batches go in time chunks.
        chunk = max(1, min(t, MAX_ROWS_PER_CALL // b))
        forces = []
        for lo in range(0, t, chunk):
            feeds = {"x": np.ascontiguousarray(x[:, lo:lo + chunk], np.float32), **state, **ctx}
            outs = self._step.run(self._step_outputs, feeds)
            # artifacts.json pairs each output with its input explicitly (never by name order).
            state = dict(zip(self._state_in, outs[1:], strict=True))
            forces.append(outs[0])
            self._count(b * feeds["x"].shape[1])
        self.pool.scatter_state(idx, state)
        force: F32 = forces[0] if len(forces) == 1 else np.concatenate(forces, axis=1)
        return force

    def _windows(self, works: list[_Work]) -> list[F32]:
        counts = [len(w.x) for w in works]
        idx = np.repeat(np.fromiter((w.slot for w in works), np.int64, len(works)), counts)
        x = np.concatenate([w.x for w in works])
        feeds = {"x": np.ascontiguousarray(x, np.float32), **self.pool.context_rows(idx)}
        force: F32 = self._window.run(["force"], feeds)[0]
        self._count(len(x))
        return np.split(force, np.cumsum(counts)[:-1])

    def _naive(self, w: _Work) -> F32:
        t = self.window_t
        hist = self._history.get(w.slot)
        if hist is None:  # warm-up: pad the first window with its first sample
            hist = np.repeat(w.x[:1], t - 1, axis=0)
        seq = np.concatenate([hist, w.x])  # (T-1+n, F)
        windows = sliding_window_view(seq, (t, seq.shape[1]))[:, 0]  # (n, T, F)
        self._history[w.slot] = seq[-(t - 1):].copy() if t > 1 else seq[:0].copy()
        idx = np.full(len(windows), w.slot, np.int64)
        feeds = {"x": np.ascontiguousarray(windows, np.float32), **self.pool.context_rows(idx)}
        force: F32 = self._window.run(["force"], feeds)[0]
        self._count(len(windows))
        return force

    def _count(self, rows: int) -> None:
        self.stats.calls += 1
        self.stats.rows += rows

    def _finish(self, batch: list[_Work], adc: list[F32 | None]) -> list[Result]:
        """Convert every estimate of the tick to newton (and interval) in one go."""
        parts = [a for a in adc if a is not None]
        assert len(parts) == len(batch)  # every frame belongs to exactly one group
        counts = np.fromiter((len(a) for a in parts), np.int64, len(parts))
        flat = np.concatenate(parts)
        rows = np.repeat(np.fromiter((w.slot for w in batch), np.int64, len(batch)), counts)
        cuts = np.cumsum(counts)[:-1]
        newton = np.split(self.model.to_newton(flat), cuts)
        q = self.pool.half_width[rows]
        known = ~np.isnan(q)
        if not known.any():
            return [Result(a, n, None) for a, n in zip(parts, newton, strict=True)]
        q = np.where(known, q, 0.0).astype(np.float32)
        low = np.split(self.model.to_newton(flat - q), cuts)
        high = np.split(self.model.to_newton(flat + q), cuts)
        has = np.split(known, cuts)
        return [Result(a, n, (lo, hi) if h[0] else None)
                for a, n, lo, hi, h in zip(parts, newton, low, high, has, strict=True)]

    def _encode(self, slots: NDArray[np.int64], seqs: NDArray[np.uint64], adc: F32
                ) -> tuple[F32, list[NDArray[np.uint8]]]:
        """Return the (B, n) newton values and the B binary estimates messages.

        Frames with and without a conformal interval may share the tick: the interval
        rows are encoded apart, so each message has exactly the fields of its stream.
        """
        newton = self.model.to_newton(adc)
        q = self.pool.half_width[slots]
        known = ~np.isnan(q)
        msgs = estimates_messages(seqs, adc, newton)
        if not known.any():
            return newton, list(msgs)
        qk = q[known, None].astype(np.float32)
        low = self.model.to_newton(adc[known] - qk)
        high = self.model.to_newton(adc[known] + qk)
        with_iv = iter(estimates_messages(seqs[known], adc[known], newton[known], low, high))
        return newton, [next(with_iv) if k else m for k, m in zip(known, msgs, strict=True)]
