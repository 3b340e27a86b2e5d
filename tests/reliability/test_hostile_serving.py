"""The demo serves exactly what `tipforce serve` serves (issue 33, item 6): one set of
server options (app.background.server_options), so the stream route runs on the
project's picows path, with its message limit from the first fragment and a clean close
for text that is not UTF-8."""

from __future__ import annotations

import contextlib
import logging
import socket
import struct
from pathlib import Path
from typing import Any

import pytest
import uvicorn

from app import background
from app.background import running
from app.streaming.fastws import STREAM_WS
from client.wire import CloseCode
from registry.db import Database
from tests.app.stream_helpers import build


def test_serve_and_the_demo_share_the_server_options(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, database: Database,
        backbone_dir: Path) -> None:
    from app import commands

    served: dict[str, Any] = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: served.update(kw))
    monkeypatch.setenv("TIPFORCE_DATA_DIR", str(tmp_path / "serve"))
    monkeypatch.delenv("TIPFORCE_DATABASE_URL", raising=False)
    commands.serve(host="127.0.0.1", port=1, migrate=False, log_level="warning",
                   grpc_port=0, workers=1)
    configs: list[dict[str, Any]] = []
    real = uvicorn.Config

    def spy(app: Any, **kw: Any) -> uvicorn.Config:
        configs.append(kw)
        return real(app, **kw)

    monkeypatch.setattr(background.uvicorn, "Config", spy)
    with running(build(database, tmp_path, backbone_dir).app):
        pass
    assert served["ws"] == configs[0]["ws"] == STREAM_WS
    assert served["ws_per_message_deflate"] is configs[0]["ws_per_message_deflate"] is False


def _handshake(url: str) -> socket.socket:
    host, port = url.removeprefix("http://").split(":")
    s = socket.create_connection((host, int(port)), timeout=10)
    s.sendall(b"GET /v2/models/tiny/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
              b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
              b"Sec-WebSocket-Version: 13\r\n\r\n")
    answer = b""
    while b"\r\n\r\n" not in answer:
        answer += s.recv(4096)
    assert answer.startswith(b"HTTP/1.1 101"), answer
    return s


def _frame(opcode: int, payload: bytes, *, fin: bool = True) -> bytes:
    """A client frame (masked with a zero key, so the payload goes as it is)."""
    head = bytes([(0x80 if fin else 0) | opcode])
    n = len(payload)
    if n < 126:
        head += bytes([0x80 | n])
    elif n < 65536:
        head += bytes([0x80 | 126]) + struct.pack(">H", n)
    else:
        head += bytes([0x80 | 127]) + struct.pack(">Q", n)
    return head + b"\0\0\0\0" + payload


def _close_code(s: socket.socket) -> int:
    data = b""
    while True:
        chunk = s.recv(65536)
        if not chunk:
            raise AssertionError(f"no close frame; got {data[:80]!r}")
        data += chunk
        at = data.find(b"\x88")
        if at >= 0 and len(data) >= at + 4:
            code: int = struct.unpack(">H", data[at + 2:at + 4])[0]
            return code


def test_the_demo_server_closes_invalid_utf8_without_a_traceback(
        database: Database, tmp_path: Path, backbone_dir: Path,
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    with running(build(database, tmp_path, backbone_dir).app) as url, \
            _handshake(url) as s:
        s.sendall(_frame(0x1, b"\xff\xfe not utf-8"))
        assert _close_code(s) == 1007
    assert not [r for r in caplog.records if r.exc_info or r.levelno >= logging.ERROR]


@pytest.mark.parametrize("extra", [1024, None], ids=["message", "frame"])
def test_the_demo_server_refuses_an_oversized_first_fragment(
        database: Database, tmp_path: Path, backbone_dir: Path, extra: int | None,
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    senv = build(database, tmp_path, backbone_dir)
    limit = senv.app.state.streams.settings.max_message_bytes
    size = limit + extra if extra is not None else 2 * limit + 4096  # past picows' frame limit
    with running(senv.app) as url, _handshake(url) as s:
        # An unfinished message past the limit: closed at once, not buffered to 16 MiB.
        with contextlib.suppress(OSError):  # the server may close before the last byte
            s.sendall(_frame(0x2, b"\0" * size, fin=False))
        assert _close_code(s) == CloseCode.TOO_BIG
    # The client's mistake: nothing at ERROR (picows says "WS parser error" at INFO here).
    assert not [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]


def test_a_stream_that_sends_without_reading_is_closed_not_queued(
        database: Database, tmp_path: Path, backbone_dir: Path) -> None:
    import json

    import numpy as np
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    from app.streaming.settings import StreamSettings
    from client.stream import stream_url
    from client.wire import encode_binary

    senv = build(database, tmp_path, backbone_dir, stream=StreamSettings(max_queued=16))
    rows = np.zeros((10, 24), np.float32)
    with running(senv.app) as url, connect(stream_url(url, "tiny")) as ws:
        ws.send(json.dumps({"type": "open"}))
        assert json.loads(ws.recv(timeout=10))["type"] == "opened"
        with pytest.raises(ConnectionClosed) as closed:
            _flood(ws, encode_binary, rows)
    assert closed.value.rcvd is not None
    assert closed.value.rcvd.code == CloseCode.POLICY
    assert "unanswered" in closed.value.rcvd.reason


def _flood(ws: Any, encode: Any, rows: Any) -> None:
    """Send 5,000 frames, far faster than one stream's ticks answer them, then read."""
    for seq in range(5000):
        ws.send(encode(seq, rows))
    while True:
        ws.recv(timeout=10)
