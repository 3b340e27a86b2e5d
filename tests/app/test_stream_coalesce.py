"""Reading stream sockets in bursts (app/streaming/coalesce.py): when the loop sleeps, that
HTTP and gRPC traffic keeps it awake, and that a server doing it gives the same answers."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import httpx
import numpy as np
import pytest
import tritonclient.grpc as grpcclient
from starlette.types import Message, Receive, Scope, Send
from websockets.sync.client import connect

from app.background import free_port, running
from app.main import create_app
from app.streaming.coalesce import TRAFFIC, MarkTraffic, OtherTraffic, ReadCoalescer
from app.streaming.settings import StreamSettings
from client.wire import decode_estimates, encode_binary
from registry.db import Database
from runtime.onnx_runtime import context_params
from tests.app.conftest import make_settings
from tests.app.stream_helpers import build, raw_samples, serving


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _coalescer(min_frames: int = 8, traffic: OtherTraffic | None = None
               ) -> tuple[ReadCoalescer, list[float]]:
    slept: list[float] = []
    return ReadCoalescer(margin_s=0.001, min_frames=min_frames, sleep=slept.append,
                         traffic=traffic or OtherTraffic(_Clock())), slept


def _after_tick(co: ReadCoalescer, engine: int, frames: int, next_due: float,
                now: float) -> float:
    """The engine's two calls after a tick, with no yield between (seconds slept)."""
    wake = co.wake_at(engine, frames, next_due, now)
    return 0.0 if wake is None else co.sleep_until(wake, now)


def test_a_loaded_tick_sleeps_until_just_before_the_next_one() -> None:
    co, slept = _coalescer()
    assert _after_tick(co, 1, 45, next_due=10.005, now=10.0) == pytest.approx(0.004)
    assert slept == [pytest.approx(0.004)]


def test_a_light_tick_never_sleeps_and_drops_its_engine() -> None:
    co, slept = _coalescer()
    _after_tick(co, 1, 45, next_due=10.005, now=10.0)
    assert _after_tick(co, 1, 7, next_due=10.010, now=10.005) == 0.0
    assert _after_tick(co, 2, 20, next_due=10.020, now=10.015) == pytest.approx(0.004)
    assert slept == [pytest.approx(0.004), pytest.approx(0.004)]  # engine 1 no longer binds


def test_the_earliest_engine_bounds_the_sleep_and_idle_ones_are_forgotten() -> None:
    co, slept = _coalescer()
    _after_tick(co, 1, 30, next_due=10.003, now=9.998)
    # engine 2 ticks while engine 1's next tick is due sooner than its own
    assert _after_tick(co, 2, 30, next_due=10.006, now=10.001) == pytest.approx(0.001)
    # engine 1 went idle (its due time passed without a tick): it no longer cuts sleeps
    assert _after_tick(co, 2, 30, next_due=10.011, now=10.006) == pytest.approx(0.004)
    co.forget(2)
    assert _after_tick(co, 3, 30, next_due=10.013, now=10.008) == pytest.approx(0.004)
    assert len(slept) == 4


def test_other_traffic_keeps_the_loop_awake_until_it_has_been_quiet() -> None:
    clock = _Clock()
    traffic = OtherTraffic(clock)
    co, slept = _coalescer(traffic=traffic)
    co.quiet_s = 0.25
    with traffic.serving():  # a request in flight: no sleep however long it runs
        clock.t = 200.0
        assert _after_tick(co, 1, 45, next_due=10.005, now=10.0) == 0.0
    clock.t = 200.2  # ended 0.2 s ago: still too recent
    assert _after_tick(co, 1, 45, next_due=10.010, now=10.005) == 0.0
    assert traffic.in_flight == 0
    assert not slept
    clock.t = 200.3  # quiet for 0.3 s: the loaded loop sleeps again
    assert _after_tick(co, 1, 45, next_due=10.015, now=10.010) == pytest.approx(0.004)
    assert slept == [pytest.approx(0.004)]


def test_a_request_started_after_the_tick_still_cancels_its_sleep() -> None:
    """The engine yields between ``wake_at`` and ``sleep_until``: a request read with the
    tick's frames starts then, and the loop must not go to sleep under it."""
    clock = _Clock()
    traffic = OtherTraffic(clock)
    co, slept = _coalescer(traffic=traffic)
    wake = co.wake_at(1, 45, next_due=10.005, now=10.0)
    assert wake is not None
    assert wake == pytest.approx(10.004)
    with traffic.serving():
        assert co.sleep_until(wake, 10.0) == 0.0
    assert co.counters() == {"sleeps": 0, "slept_s": 0.0, "kept_awake": 1}
    clock.t += 1.0  # quiet again
    assert co.sleep_until(10.001, 10.002) == 0.0  # the wake time already passed
    assert co.sleep_until(wake, 10.0) == pytest.approx(0.004)
    assert slept == [pytest.approx(0.004)]
    slept.clear()
    assert co.wake_at(1, 7, next_due=10.010, now=10.005) is None  # a light tick
    assert not slept


def test_every_http_request_counts_as_traffic_and_websockets_do_not() -> None:
    clock = _Clock()
    traffic = OtherTraffic(clock)
    seen: list[int] = []

    async def inner(scope: Scope, receive: Receive, send: Send) -> None:
        seen.append(traffic.in_flight)
        clock.t += 1.0
        if scope["path"] == "/fail":
            raise RuntimeError("the route failed")

    async def receive() -> Message:
        return {"type": "http.disconnect"}

    async def send(message: Message) -> None:
        pass

    app = MarkTraffic(inner, traffic)
    asyncio.run(app({"type": "websocket", "path": "/stream"}, receive, send))
    assert seen == [0]
    assert traffic.last_end == float("-inf")
    asyncio.run(app({"type": "http", "path": "/v2/health/live"}, receive, send))
    assert seen == [0, 1]
    assert traffic.last_end == 102.0
    with pytest.raises(RuntimeError):  # a failed request still ends its count
        asyncio.run(app({"type": "http", "path": "/fail"}, receive, send))
    assert traffic.in_flight == 0
    assert traffic.last_end == 103.0


def test_a_served_app_marks_its_http_requests_and_grpc_calls(
        database: Database, tmp_path: Path) -> None:
    grpc_port = free_port()
    with running(create_app(make_settings(tmp_path, database, grpc_port=grpc_port),
                            db=database)) as base:
        before = TRAFFIC.last_end
        assert httpx.get(f"{base}/v2/health/live", timeout=10).is_success
        after_http = TRAFFIC.last_end
        assert after_http > before
        with grpcclient.InferenceServerClient(f"127.0.0.1:{grpc_port}") as c:
            assert c.is_server_live()
        assert TRAFFIC.last_end > after_http
        assert TRAFFIC.in_flight == 0


def test_coalescing_is_on_by_default_and_the_environment_turns_it_off(
        monkeypatch: pytest.MonkeyPatch, database: Database, tmp_path: Path,
        backbone_dir: Path) -> None:
    monkeypatch.delenv("TIPFORCE_STREAM_COALESCE_READS", raising=False)
    assert StreamSettings().coalesce_reads is True
    monkeypatch.setenv("TIPFORCE_STREAM_COALESCE_READS", "false")
    off = StreamSettings()
    assert off.coalesce_reads is False
    assert build(database, tmp_path, backbone_dir, stream=off).app.state.streams._coalescer \
        is None


def test_a_coalescing_server_answers_as_stepping_alone(database: Database, tmp_path: Path,
                                                       backbone_dir: Path) -> None:
    """Same estimates with the loop sleeping after every tick, and HTTP still answered."""
    settings = StreamSettings(coalesce_reads=True)
    senv = build(database, tmp_path, backbone_dir, stream=settings)
    coalescer = senv.app.state.streams._coalescer
    assert coalescer is not None
    coalescer.min_frames = 1  # one robot: every tick counts as loaded
    coalescer.quiet_s = 0.0  # the readiness poll's HTTP requests just ended
    slept: list[float] = []
    real_sleep = coalescer._sleep

    def sleep(seconds: float) -> None:
        slept.append(seconds)
        real_sleep(seconds)

    coalescer._sleep = sleep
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
            answer = ws.recv(timeout=10)
            assert isinstance(answer, bytes)
            got = decode_estimates(answer)
            assert got.seq == seq
            np.testing.assert_allclose(got.adc, want[seq - 1], atol=2e-3)
        assert httpx.get(f"{base}/v2/health/live", timeout=10).is_success
        counted = httpx.get(f"{base}/dashboard/api/streams", timeout=10).json()
    assert slept
    assert counted["coalesced_reads"]["sleeps"] == len(slept)  # the dashboard counts them
    assert counted["coalesced_reads"]["slept_s"] == pytest.approx(sum(slept), abs=2e-3)
    assert all(0 < s <= settings.min_tick_interval_s for s in slept)
