"""Malformed and oversized WebSocket frames: an error or a close naming the problem, a
server that keeps serving other streams, and nothing stored."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from app.streaming.settings import StreamSettings
from client.wire import CloseCode, decode_estimates, encode_binary
from registry.db import Database
from tests.app.stream_helpers import STACKS, StreamEnv, build, raw_samples, serving
from tests.reliability.state import rows

MAX_MESSAGE = 8192


@pytest.fixture(params=STACKS)
def served(database: Database, tmp_path: Path, backbone_dir: Path,
           request: pytest.FixtureRequest) -> Iterator[tuple[StreamEnv, str]]:
    senv = build(database, tmp_path, backbone_dir,
                 stream=StreamSettings(max_message_bytes=MAX_MESSAGE))
    with serving(senv.app, request.param) as url:
        yield senv, url.replace("http", "ws") + "/v2/models/tiny/stream"


def _open(ws: ClientConnection) -> None:
    ws.send(json.dumps({"type": "open", "surface": "wood", "tool": "soft"}))
    assert json.loads(ws.recv(timeout=10))["type"] == "opened"


def _closed(ws: ClientConnection) -> tuple[int, str]:
    """Receive until the server closes (an error message may come first); return the close."""
    frame = None
    for _ in range(3):
        try:
            ws.recv(timeout=10)
        except ConnectionClosed as closed:
            frame = closed.rcvd
            break
    assert frame is not None, "the server did not close the socket"
    return frame.code, frame.reason


def _works(url: str, x: np.ndarray) -> None:
    with connect(url) as ws:
        _open(ws)
        ws.send(encode_binary(1, x))
        raw = ws.recv(timeout=10)
        assert isinstance(raw, bytes)
        assert len(decode_estimates(raw).adc) == len(x)


@pytest.mark.parametrize(("message", "code", "fragment"), [
    ("{not json", CloseCode.PROTOCOL, "not a message of this protocol"),
    (json.dumps([1, 2, 3]), CloseCode.PROTOCOL, "not a message of this protocol"),
    (b"\x00\x01\x02", CloseCode.PROTOCOL, "shorter than"),
    (b"XXXX" + bytes(60), CloseCode.PROTOCOL, "not a"),
    (encode_binary(1, np.zeros((4, 24), np.float32))[:-3], CloseCode.PROTOCOL, "bytes"),
    ("x" * (MAX_MESSAGE + 1), CloseCode.TOO_BIG, "exceeds the limit"),
    (encode_binary(1, np.zeros((MAX_MESSAGE // 96 + 1, 24), np.float32)), CloseCode.TOO_BIG,
     "exceeds the limit"),
], ids=["invalid json", "json array", "short binary", "bad magic", "truncated binary",
        "oversized text", "oversized binary"])
def test_malformed_and_oversized_frames(served: tuple[StreamEnv, str], message: str | bytes,
                                        code: int, fragment: str) -> None:
    senv, url = served
    before = rows(senv.db)
    x = raw_samples(senv.runtime, 10)
    with connect(url, max_size=None) as ws:
        _open(ws)
        ws.send(message)
        got, reason = _closed(ws)
    assert got == code, reason
    assert fragment in reason, reason
    _works(url, x)  # the server and other streams are unaffected
    assert rows(senv.db) == before


def test_bad_frames_inside_a_stream_are_answered_and_the_stream_goes_on(
        served: tuple[StreamEnv, str]) -> None:
    senv, url = served
    before = rows(senv.db)
    x = raw_samples(senv.runtime, 10)
    with connect(url) as ws:
        _open(ws)
        for bad in ({"type": "frame", "seq": 1, "samples": [[float("nan")] * 24]},
                    {"type": "frame", "seq": 1, "samples": [[1.0] * 23]},
                    {"type": "frame", "seq": "one", "samples": [[1.0] * 24]}):
            ws.send(json.dumps(bad))
            err = json.loads(ws.recv(timeout=10))
            assert err["type"] == "error", err
            assert err["message"], err
        ws.send(encode_binary(2, x))
        raw = ws.recv(timeout=10)
        assert isinstance(raw, bytes)
        assert decode_estimates(raw).seq == 2
    assert rows(senv.db) == before
