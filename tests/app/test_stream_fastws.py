"""The picows callback path keeps the order of a stream's messages when a client pipelines.

A client may send frames without waiting for their estimates, with control messages in
between; on the callback path a frame waits in the socket's backlog while the stream's
previous frame is in the engine, and a control message goes to the stream's coroutine
only after the frames before it are answered. Same answers as stepping the model one
frame after the other, with the switch and the reset applied exactly where they were sent.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.sync.client import connect

from app.streaming.fastws import STREAM_WS
from client.wire import decode_estimates, encode_binary
from registry.db import Database
from runtime.onnx_runtime import context_params
from tests.app.stream_helpers import STACKS, StreamEnv, build, raw_samples, serving

PATH = "/v2/models/tiny/stream"


@pytest.fixture
def senv(database: Database, tmp_path: Path, backbone_dir: Path) -> StreamEnv:
    return build(database, tmp_path, backbone_dir)


@pytest.fixture(params=STACKS)
def url(senv: StreamEnv, request: pytest.FixtureRequest) -> Iterator[str]:
    with serving(senv.app, request.param) as base:
        yield base.replace("http", "ws") + PATH


def _reference(senv: StreamEnv, frames: list[np.ndarray], plan: list[str]) -> list[np.ndarray]:
    """Step the runtime frame by frame, applying the plan's switch and reset in order."""
    rt = senv.runtime
    ctx = context_params(rt.head, senv.zs[("steel", "hard")])
    state = rt.zero_state(1)
    out, k = [], 0
    for step in plan:
        if step == "frame":
            force, state = rt.step(frames[k][None], state, ctx)
            out.append(force[0])
            k += 1
        elif step == "switch":
            ctx = context_params(rt.head, senv.zs[("wood", "soft")])
        elif step == "reset":
            state = rt.zero_state(1)
    return out


def test_pipelined_frames_and_control_messages_keep_their_order(senv: StreamEnv,
                                                                url: str) -> None:
    plan = ["frame"] * 5 + ["switch"] + ["frame"] * 4 + ["reset"] + ["frame"] * 3
    frames = [raw_samples(senv.runtime, 10, seed=i) for i in range(plan.count("frame"))]
    with connect(url) as ws:
        ws.send(json.dumps({"type": "open", "surface": "steel", "tool": "hard"}))
        assert json.loads(ws.recv(timeout=10))["type"] == "opened"
        seq = 0
        for step in plan:  # everything at once, no waiting
            if step == "frame":
                ws.send(encode_binary(seq + 1, frames[seq]))
                seq += 1
            elif step == "switch":
                ws.send(json.dumps({"type": "context", "surface": "wood", "tool": "soft"}))
            else:
                ws.send(json.dumps({"type": "reset"}))
        got: list[np.ndarray] = []
        kinds: list[str] = []
        for _ in range(len(plan)):
            raw = ws.recv(timeout=10)
            if isinstance(raw, bytes):
                est = decode_estimates(raw)
                assert est.seq == len(got) + 1
                got.append(est.adc)
                kinds.append("frame")
            else:
                kinds.append({"context": "switch", "reset": "reset"}[json.loads(raw)["type"]])
    assert kinds == plan
    for g, r in zip(got, _reference(senv, frames, plan), strict=True):
        np.testing.assert_allclose(g, r, atol=2e-3)


def test_the_fast_path_answers_most_frames_without_the_coroutine(
        senv: StreamEnv, monkeypatch: pytest.MonkeyPatch) -> None:
    """The callback path is really taken (not only the coroutine's fallback)."""
    from app.streaming.session import StreamConnection

    taken = {"fast": 0}
    original = StreamConnection.fast_answer  # the tick's answer to a frame it took

    def counting(self: StreamConnection, *args: Any) -> bool:
        ok: bool = original(self, *args)
        taken["fast"] += ok
        return ok

    monkeypatch.setattr(StreamConnection, "fast_answer", counting)
    x = raw_samples(senv.runtime, 10)
    with serving(senv.app, STREAM_WS) as base, connect(base.replace("http", "ws") + PATH) as ws:
        ws.send(json.dumps({"type": "open"}))
        assert json.loads(ws.recv(timeout=10))["type"] == "opened"
        for k in range(20):
            ws.send(encode_binary(k + 1, x))
            assert decode_estimates(ws.recv(timeout=10)).seq == k + 1
    assert taken["fast"] >= 15
