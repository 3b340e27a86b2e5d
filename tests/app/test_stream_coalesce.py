"""Reading stream sockets in bursts (app/streaming/coalesce.py): when the loop sleeps, and
that a server doing it gives the same answers."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import numpy as np
import pytest
from websockets.sync.client import connect

from app.streaming.coalesce import ReadCoalescer
from app.streaming.settings import StreamSettings
from client.wire import decode_estimates, encode_binary
from registry.db import Database
from runtime.onnx_runtime import context_params
from tests.app.stream_helpers import build, raw_samples, serving


def _coalescer(min_frames: int = 8) -> tuple[ReadCoalescer, list[float]]:
    slept: list[float] = []
    return ReadCoalescer(margin_s=0.001, min_frames=min_frames, sleep=slept.append), slept


def test_a_loaded_tick_sleeps_until_just_before_the_next_one() -> None:
    co, slept = _coalescer()
    assert co.after_tick(1, 45, next_due=10.005, now=10.0) == pytest.approx(0.004)
    assert slept == [pytest.approx(0.004)]


def test_a_light_tick_never_sleeps_and_drops_its_engine() -> None:
    co, slept = _coalescer()
    co.after_tick(1, 45, next_due=10.005, now=10.0)
    assert co.after_tick(1, 7, next_due=10.010, now=10.005) == 0.0
    assert co.after_tick(2, 20, next_due=10.020, now=10.015) == pytest.approx(0.004)
    assert slept == [pytest.approx(0.004), pytest.approx(0.004)]  # engine 1 no longer binds


def test_the_earliest_engine_bounds_the_sleep_and_idle_ones_are_forgotten() -> None:
    co, slept = _coalescer()
    co.after_tick(1, 30, next_due=10.003, now=9.998)
    # engine 2 ticks while engine 1's next tick is due sooner than its own
    assert co.after_tick(2, 30, next_due=10.006, now=10.001) == pytest.approx(0.001)
    # engine 1 went idle (its due time passed without a tick): it no longer cuts sleeps
    assert co.after_tick(2, 30, next_due=10.011, now=10.006) == pytest.approx(0.004)
    co.forget(2)
    assert co.after_tick(3, 30, next_due=10.013, now=10.008) == pytest.approx(0.004)
    assert len(slept) == 4


def test_a_coalescing_server_answers_as_stepping_alone(database: Database, tmp_path: Path,
                                                       backbone_dir: Path) -> None:
    """Same estimates with the loop sleeping after every tick, and HTTP still answered."""
    senv = build(database, tmp_path, backbone_dir,
                 stream=StreamSettings(coalesce_reads=True))
    coalescer = senv.app.state.streams._coalescer
    assert coalescer is not None
    coalescer.min_frames = 1  # one robot: every tick counts as loaded
    slept: list[float] = []
    real_sleep = coalescer._sleep
    coalescer._sleep = lambda s: (slept.append(s), real_sleep(s))
    frames = [raw_samples(senv.runtime, 10, seed=i) for i in range(8)]
    rt = senv.runtime
    ctx = context_params(rt.head, senv.zs[("steel", "hard")])
    state, want = rt.zero_state(1), []
    for x in frames:
        force, state = rt.step(x[None], state, ctx)
        want.append(force[0])
    with serving(senv.app) as base, connect(base.replace("http", "ws")
                                            + "/v2/models/tiny/stream") as ws:
        ws.send(json.dumps({"type": "open", "surface": "steel", "tool": "hard"}))
        assert json.loads(ws.recv(timeout=10))["type"] == "opened"
        for seq, x in enumerate(frames, 1):
            ws.send(encode_binary(seq, x))
            got = decode_estimates(ws.recv(timeout=10))
            assert got.seq == seq
            np.testing.assert_allclose(got.adc, want[seq - 1], atol=2e-3)
        assert httpx.get(f"{base}/v2/health/live", timeout=10).is_success
    assert slept
    assert all(0 < s <= 0.005 for s in slept)
