"""The engine's compute kernels: a tick's frames to ONNX Runtime calls and estimates.

Run in the engine's worker thread. Stateful frames step their slots' LSTM state by time
chunks (``_step_rows``), window frames and the ``naive`` baseline run the window session,
and ``_finish``/``_encode`` turn the forces (ADC) into newton, conformal intervals and,
for raw frames, the binary estimates messages. ``VersionEngine`` (app/streaming/engine.py)
mixes these in and owns the state they read.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from app.serving.models import LoadedModel
from app.streaming._tick import answer_rows
from app.streaming.frames import F32, EngineStats, Result, _Work
from app.streaming.pool import StatePool

if TYPE_CHECKING:
    import onnxruntime as ort

MAX_ROWS_PER_CALL = 2048  # B×T of one step call
# Free bytes in front of each estimates message: picows writes the WebSocket frame header
# (≤ 14 bytes) there and sends the message where it is (app/streaming/_fastlane.pyx).
HEADROOM = 16


class TickKernels:
    """The numeric part of a tick, over the attributes ``VersionEngine`` sets up."""

    model: LoadedModel
    pool: StatePool
    stats: EngineStats
    window_t: int
    fsr_coeffs: NDArray[np.float64]  # the model's FSR calibration (LoadedModel.fsr_coeffs)
    _step: ort.InferenceSession  # the sessions of the model's step and window graphs
    _window: ort.InferenceSession
    _step_outputs: list[str]
    _state_in: list[str]
    _history: dict[int, F32]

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
            c0 = time.thread_time()
            outs = self._step.run(self._step_outputs, feeds)
            self.stats.model_cpu_s += time.thread_time() - c0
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
                ) -> tuple[F32, NDArray[np.uint8], NDArray[np.int64]]:
        """Return the (B, n) newton values and the B binary estimates messages.

        The messages are one buffer, frame j's at ``spans[j, 0]:spans[j, 1]`` after
        ``HEADROOM`` bytes where the socket writes its frame header; a frame
        whose slot has a conformal half-width gets the interval fields, the others not,
        so each message has exactly the fields of its stream (``_tick.answer_rows``,
        compiled: the calibration polynomial and the layout of client.wire).
        """
        adc = np.ascontiguousarray(adc, np.float32)
        newton = np.empty_like(adc)
        buf, spans = answer_rows(adc, np.ascontiguousarray(slots, np.int64),
                                 np.ascontiguousarray(seqs, np.uint64), self.fsr_coeffs,
                                 self.pool.half_width, newton, HEADROOM)
        return newton, buf, spans
