"""The batched engine against single-stream stepping (exact), and its baselines."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from app.streaming.engine import VersionEngine
from app.streaming.frames import _Work
from runtime.onnx_runtime import ContextParams, Runtime, context_params
from tests.app.stream_helpers import raw_samples


@dataclass
class _Model:
    """The part of a LoadedModel the engine uses."""

    runtime: Runtime
    fsr_coeffs = np.array([1 / 120.0, 0.0])  # 1 N = 120 ADC

    def to_newton(self, adc: np.ndarray) -> np.ndarray:
        return np.polyval(self.fsr_coeffs, adc.astype(np.float64)).astype(np.float32)


def _contexts(rt: Runtime, n: int) -> list[ContextParams]:
    rng = np.random.default_rng(1)
    return [context_params(rt.head, rt.head.z0 + rng.standard_normal(rt.spec.d_z))
            for _ in range(n)]


def _reference(rt: Runtime, x: np.ndarray, ctx: ContextParams) -> np.ndarray:
    """Step one stream alone, one sample per call."""
    state, out = rt.zero_state(1), []
    for t in range(len(x)):
        force, state = rt.step(x[None, t:t + 1], state, ctx)
        out.append(force[0, 0])
    return np.array(out, np.float32)


def test_batched_streams_equal_single_stream_exactly(backbone_dir: Path) -> None:
    rt = Runtime(backbone_dir)
    engine = VersionEngine(_Model(rt), capacity=16)  # type: ignore[arg-type]
    n_streams, n = 6, 40
    ctxs = _contexts(rt, n_streams)
    xs = [raw_samples(rt, n, seed=s) for s in range(n_streams)]
    # Streams use different frame lengths, so ticks mix groups and batch sizes.
    frames = [10, 10, 5, 4, 1, 8]

    async def robot(i: int, slot: int) -> np.ndarray:
        out = []
        for start in range(0, n, frames[i]):
            res = await engine.submit(slot, xs[i][start:start + frames[i]])
            out.append(res.adc)
        return np.concatenate(out)

    async def main() -> list[np.ndarray]:
        slots = [engine.allocate() for _ in range(n_streams)]
        for slot, ctx in zip(slots, ctxs, strict=True):
            engine.pool.set_context(slot, ctx, None)
        got = await asyncio.gather(*(robot(i, s) for i, s in enumerate(slots)))
        engine.close()
        return list(got)

    got = asyncio.run(main())
    assert engine.stats.max_batch > 1, "streams were never stepped together"
    assert engine.stats.calls < sum(-(-n // f) for f in frames)
    for i in range(n_streams):
        np.testing.assert_array_equal(got[i], _reference(rt, xs[i], ctxs[i]))


def test_state_pairing_is_explicit(backbone_dir: Path) -> None:
    rt = Runtime(backbone_dir)
    engine = VersionEngine(_Model(rt), capacity=2)  # type: ignore[arg-type]
    pairs = {p.input: p.output for p in rt.spec.state_pairs}
    assert engine._state_out == [pairs[name] for name in engine._state_in]
    assert set(engine.pool.state) == {"h1", "c1", "h2", "c2"}


def test_release_waits_for_the_inflight_frame(backbone_dir: Path) -> None:
    rt = Runtime(backbone_dir)
    engine = VersionEngine(_Model(rt), capacity=1)  # type: ignore[arg-type]

    async def main() -> None:
        slot = engine.allocate()
        engine.pool.set_context(slot, rt.baseline(), None)
        task = asyncio.ensure_future(engine.submit(slot, raw_samples(rt, 10)))
        await asyncio.sleep(0)  # queued; the tick starts
        await asyncio.sleep(0)
        engine.release(slot)
        await task
        assert engine.pool.in_use == 0
        engine.close()

    asyncio.run(main())


def test_naive_strategy_recomputes_full_windows(backbone_dir: Path) -> None:
    rt = Runtime(backbone_dir)
    engine = VersionEngine(_Model(rt), capacity=2, strategy="naive")  # type: ignore[arg-type]
    t = rt.spec.window
    n = 10 * (t // 10 + 3)
    x = raw_samples(rt, n, seed=3)

    async def main() -> np.ndarray:
        slot = engine.allocate()
        engine.pool.set_context(slot, rt.baseline(), None)
        out = [(await engine.submit(slot, x[i:i + 10])).adc for i in range(0, n, 10)]
        engine.close()
        return np.concatenate(out)

    got = asyncio.run(main())
    windows = np.stack([x[i - t + 1:i + 1] for i in range(t - 1, n)])
    np.testing.assert_allclose(got[t - 1:], rt.predict(windows, rt.baseline()), rtol=1e-5,
                               atol=1e-3)


def test_unknown_strategy_names_the_valid_ones(backbone_dir: Path) -> None:
    with pytest.raises(ValueError, match="batched, unbatched, naive"):
        VersionEngine(_Model(Runtime(backbone_dir)), capacity=1,  # type: ignore[arg-type]
                      strategy="fast")  # type: ignore[arg-type]


def test_raw_frames_estimates_reach_the_dashboard_rows(backbone_dir: Path) -> None:
    """The tick writes its raw frames' newton estimates to ``live_rows``, the answers' own."""
    from client.wire import decode_estimates, encode_binary

    rt = Runtime(backbone_dir)
    engine = VersionEngine(_Model(rt), capacity=4, history=25)  # type: ignore[arg-type]
    slots = [engine.allocate() for _ in range(3)]
    for slot in slots:
        engine.pool.set_context(slot, rt.baseline(), None)
    sent: dict[int, list[np.ndarray]] = {s: [] for s in slots}
    for seq in range(1, 4):
        raw = [(s, encode_binary(seq, raw_samples(rt, 10, seed=10 * seq + s)), seq, None, 0.0)
               for s in slots]
        out = engine._compute_raw(raw)  # type: ignore[arg-type]  # no owner is called
        (buf, spans), = out.messages  # one group: every frame has 10 rows
        for (slot, *_), (group, row) in zip(raw, out.where, strict=True):
            assert group == 0
            msg = buf[spans[row, 0]:spans[row, 1]].tobytes()
            sent[slot].append(decode_estimates(msg).newton)
    for slot in slots:
        first, est, fsr = engine.live_rows.since(slot, 0)
        assert first == 5  # 30 samples seen, the newest 25 kept
        np.testing.assert_array_equal(est, np.concatenate(sent[slot])[5:])
        assert np.isnan(fsr).all()
        assert engine.live_rows.frames[slot] == 3
    engine.release(slots[0])
    assert engine.allocate() == slots[0]
    assert engine.live_rows.since(slots[0], 0)[1].size == 0




def test_frames_that_arrive_while_the_loop_sleeps_join_the_next_tick(
        backbone_dir: Path) -> None:
    """The coalescer sleeps after a loaded tick; what arrives meanwhile must be read
    before the next tick starts, even when that tick is due the moment the sleep ends
    (here: no margin) and a frame is already waiting. It used to run at once without
    them, and they waited one more tick (p99 17 instead of 10 ms in the bench).

    Frames arrive as a socket's read callback queues them: robot A's second frame during
    tick 1, robot B's first during the sleep after it."""
    import uvloop

    from app.streaming.coalesce import OtherTraffic, ReadCoalescer

    rt = Runtime(backbone_dir)
    x = raw_samples(rt, 10, seed=0)
    works: list[_Work] = []
    sizes: list[int] = []

    def arrive(slot: int) -> None:
        works.append(_Work(slot, "step", x, asyncio.get_running_loop().create_future()))
        engine._enqueue(works[-1])

    def sleep(rest: float) -> None:
        if len(sizes) == 1:
            asyncio.get_running_loop().call_soon(arrive, 1)
        time.sleep(rest)

    coalescer = ReadCoalescer(margin_s=0.0, min_frames=1, quiet_s=0.0,
                              traffic=OtherTraffic(), sleep=sleep)
    engine = VersionEngine(_Model(rt), capacity=2, offload=False,  # type: ignore[arg-type]
                           min_tick_interval_s=0.05, coalescer=coalescer)
    compute = engine._compute

    def tick(batch: list[_Work]) -> list[object]:
        sizes.append(len(batch))
        if len(sizes) == 1:
            asyncio.get_running_loop().call_soon(arrive, 0)
        return list(compute(batch))

    engine._compute = tick  # type: ignore[method-assign,assignment]

    async def main() -> None:
        for slot in (engine.allocate(), engine.allocate()):
            engine.pool.set_context(slot, rt.baseline(), None)
        arrive(0)
        while len(works) < 3 or not all(w.future is not None and w.future.done()
                                        for w in works):
            await asyncio.sleep(0.01)
        engine.close()

    uvloop.run(main())
    assert sizes[:2] == [1, 2], f"frames per tick: {sizes}"  # B joined A's second frame
