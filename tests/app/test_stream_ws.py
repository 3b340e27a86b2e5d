"""``WS /v2/models/{name}/stream`` on a real server: estimates, bad frames, violations,
timeouts."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from app.streaming.settings import StreamSettings
from client.wire import CloseCode, decode_estimates, encode_binary
from registry.db import Database
from runtime.onnx_runtime import context_params
from tests.app.stream_helpers import STACKS, StreamEnv, build, raw_samples, serving

PATH = "/v2/models/tiny/stream"


class WS:
    """A small synchronous test client over websockets."""

    def __init__(self, conn: ClientConnection) -> None:
        self.conn = conn

    def send_json(self, msg: Any) -> None:
        self.conn.send(json.dumps(msg))

    def send_text(self, text: str) -> None:
        self.conn.send(text)

    def send_bytes(self, data: bytes) -> None:
        self.conn.send(data)

    def receive_json(self) -> Any:
        raw = self.conn.recv(timeout=10)
        assert isinstance(raw, str), "expected a JSON message"
        return json.loads(raw)

    def receive_bytes(self) -> bytes:
        raw = self.conn.recv(timeout=10)
        assert isinstance(raw, bytes), f"expected binary, got {raw!r}"
        return raw

    def closed_with(self) -> tuple[int, str]:
        """Wait for the server's close; return its code and reason."""
        with pytest.raises(ConnectionClosed) as closed:
            self.conn.recv(timeout=10)
        rcvd = closed.value.rcvd
        assert rcvd is not None
        return rcvd.code, rcvd.reason


class Client:
    """Opens sockets on a served app."""

    def __init__(self, url: str) -> None:
        self.url = url.replace("http://", "ws://")

    @contextmanager
    def websocket_connect(self, path: str) -> Iterator[WS]:
        with connect(self.url + path) as conn:
            yield WS(conn)


@pytest.fixture
def senv(database: Database, tmp_path: Path, backbone_dir: Path) -> StreamEnv:
    """An app with nine contexts and a short idle timeout."""
    return build(database, tmp_path, backbone_dir,
                 stream=StreamSettings(idle_timeout_s=1.0, open_timeout_s=1.0))


@pytest.fixture(params=STACKS)
def client(senv: StreamEnv, request: pytest.FixtureRequest) -> Iterator[Client]:
    with serving(senv.app, request.param) as url:
        yield Client(url)


def _open(ws: WS, **kw: Any) -> dict[str, Any]:
    ws.send_json({"type": "open", "surface": "steel", "tool": "hard", **kw})
    msg: dict[str, Any] = ws.receive_json()
    assert msg["type"] == "opened", msg
    return msg


def _expected(senv: StreamEnv, x: np.ndarray, regime: tuple[str, str]) -> np.ndarray:
    rt = senv.runtime
    ctx = context_params(rt.head, senv.zs[regime])
    force, _ = rt.step(x[None], rt.zero_state(1), ctx)
    return force[0]


def test_json_and_binary_frames_give_one_estimate_per_sample(senv: StreamEnv,
                                                             client: Client) -> None:
    x = raw_samples(senv.runtime, 30)
    with client.websocket_connect(PATH) as ws:
        info = _open(ws, label="r1")
        assert info["context"]["surface"] == "steel"
        assert info["n_features"] == 24
        ws.send_json({"type": "frame", "seq": 1, "samples": x[:10].tolist()})
        first = ws.receive_json()
        assert first["type"] == "estimates"
        assert len(first["adc"]) == 10
        ws.send_bytes(encode_binary(2, x[10:30]))
        second = decode_estimates(ws.receive_bytes())
        assert second.seq == 2
        assert len(second.adc) == 20
        got = np.concatenate([np.asarray(first["adc"], np.float32), second.adc])
        np.testing.assert_allclose(got, _expected(senv, x, ("steel", "hard")), atol=2e-3)
        np.testing.assert_allclose(second.newton, second.adc / 120.0, rtol=1e-5)


def test_bad_frames_answer_errors_and_the_stream_goes_on(senv: StreamEnv,
                                                         client: Client) -> None:
    x = raw_samples(senv.runtime, 20)
    bad = x[:5].copy()
    bad[2, 3] = np.nan
    with client.websocket_connect(PATH) as ws:
        _open(ws)
        cases = [
            ({"type": "frame", "seq": 1, "samples": x[:5, :20].tolist()}, "bad_width"),
            (encode_binary(1, bad), "not_finite"),
            ({"type": "frame", "seq": 1, "samples": "nope"}, "bad_frame"),
            ({"type": "context", "surface": "ice", "tool": "hard", "strict": True},
             "not_found"),
        ]
        for msg, code in cases:
            if isinstance(msg, bytes):
                ws.send_bytes(msg)
            else:
                ws.send_json(msg)
            err = ws.receive_json()
            assert err["type"] == "error", err
            assert err["code"] == code, err
        ws.send_bytes(encode_binary(5, x[:10]))
        assert decode_estimates(ws.receive_bytes()).seq == 5
        ws.send_bytes(encode_binary(5, x[10:20]))
        err = ws.receive_json()
        assert err["code"] == "out_of_order"
        assert err["seq"] == 5
        ws.send_bytes(encode_binary(6, x[10:20]))
        est = decode_estimates(ws.receive_bytes())
        # The rejected frames never touched the state: the estimates continue exactly.
        np.testing.assert_allclose(est.adc, _expected(senv, x, ("steel", "hard"))[10:],
                                   atol=2e-3)


@pytest.mark.parametrize(("first", "second"), [
    ({"type": "frame", "seq": 1, "samples": [[0.0] * 24]}, None),
    ({"type": "open", "surface": "steel", "tool": "hard"}, "not json"),
    ({"type": "open", "surface": "steel", "tool": "hard"}, {"type": "dance"}),
    ({"type": "open", "surface": "steel", "tool": "hard"}, b"XXXX" + bytes(20)),
    ({"type": "open", "surface": "steel", "tool": "hard"},
     {"type": "open", "surface": "steel", "tool": "hard"}),
])
def test_protocol_violations_close_with_code_and_reason(client: Client, first: Any,
                                                        second: Any) -> None:
    with client.websocket_connect(PATH) as ws:
        ws.send_json(first)
        if second is not None:
            assert ws.receive_json()["type"] == "opened"
            if isinstance(second, bytes):
                ws.send_bytes(second)
            elif isinstance(second, str):
                ws.send_text(second)
            else:
                ws.send_json(second)
        err = ws.receive_json()
        assert err["type"] == "error"
        assert err["code"] == "protocol"
        code, reason = ws.closed_with()
        assert code == CloseCode.PROTOCOL
        assert reason


def test_failed_open_keeps_the_socket_for_another_open(client: Client) -> None:
    with client.websocket_connect(PATH) as ws:
        ws.send_json({"type": "open", "surface": "ice", "tool": "hard", "strict": True})
        assert ws.receive_json()["code"] == "not_found"
        ws.send_json({"type": "open", "version": "7"})
        assert ws.receive_json()["code"] == "not_found"
        _open(ws, version="production")


def test_reset_context_switch_and_close(senv: StreamEnv, client: Client) -> None:
    x = raw_samples(senv.runtime, 10, seed=4)
    with client.websocket_connect(PATH) as ws:
        _open(ws)
        ws.send_bytes(encode_binary(1, x))
        decode_estimates(ws.receive_bytes())
        ws.send_json({"type": "reset"})
        assert ws.receive_json()["type"] == "reset"
        ws.send_json({"type": "context", "surface": "wood", "tool": "soft"})
        assert ws.receive_json()["context"]["tool"] == "soft"
        ws.send_bytes(encode_binary(2, x))
        est = decode_estimates(ws.receive_bytes())
        np.testing.assert_allclose(est.adc, _expected(senv, x, ("wood", "soft")), atol=2e-3)
        ws.send_json({"type": "close"})
        assert ws.receive_json()["type"] == "closed"
        assert ws.closed_with()[0] == CloseCode.NORMAL
    hub = senv.app.state.streams
    assert all(e.pool.in_use == 0 for e in hub.engines())
    assert hub.live.list() == []


def test_idle_stream_is_freed(senv: StreamEnv, client: Client) -> None:
    with client.websocket_connect(PATH) as ws:
        _open(ws)
        assert senv.app.state.streams.engines()[0].pool.in_use == 1
        code, reason = ws.closed_with()  # nothing sent for longer than the idle timeout
        assert code == CloseCode.IDLE
        assert "idle" in reason
    assert senv.app.state.streams.engines()[0].pool.in_use == 0


def test_window_mode_matches_the_window_graph(senv: StreamEnv, client: Client) -> None:
    rt = senv.runtime
    t = rt.spec.window
    windows = raw_samples(rt, 3 * t, seed=5).reshape(3, t, 24)
    with client.websocket_connect(PATH) as ws:
        info = _open(ws, mode="window")
        assert info["window_t"] == t
        ws.send_bytes(encode_binary(1, windows.reshape(-1, 24)))
        est = decode_estimates(ws.receive_bytes())
        ws.send_bytes(encode_binary(2, windows.reshape(-1, 24)[:t + 1]))
        assert ws.receive_json()["code"] == "bad_rows"
    ctx = context_params(rt.head, senv.zs[("steel", "hard")])
    np.testing.assert_allclose(est.adc, rt.predict(windows, ctx), atol=2e-3)


def test_interval_when_the_context_has_one(database: Database, tmp_path: Path,
                                           backbone_dir: Path) -> None:
    senv = build(database, tmp_path, backbone_dir, interval_adc=24.0)
    x = raw_samples(senv.runtime, 10)
    with serving(senv.app) as url, Client(url).websocket_connect(PATH) as ws:
        assert _open(ws)["interval"] is True
        ws.send_json({"type": "frame", "seq": 1, "samples": x.tolist()})
        est = ws.receive_json()
    np.testing.assert_allclose(np.subtract(est["high_n"], est["low_n"]), 48 / 120, atol=1e-3)


def test_reads_that_need_a_key_close_with_policy(database: Database, tmp_path: Path,
                                                 backbone_dir: Path) -> None:
    senv = build(database, tmp_path, backbone_dir, read_requires_key=True)
    with serving(senv.app) as url, Client(url).websocket_connect(PATH) as ws:
        ws.send_text(json.dumps({"type": "open"}))
        assert ws.receive_json()["code"] == "protocol"
        code, reason = ws.closed_with()
        assert code == CloseCode.POLICY
        assert "API key" in reason


def test_metrics_count_frames_errors_and_closes(senv: StreamEnv, client: Client) -> None:
    from prometheus_client import REGISTRY

    def value(name: str, **labels: str) -> float:
        return REGISTRY.get_sample_value(name, labels) or 0.0

    frames0 = value("tipforce_stream_frames_total", model="tiny@1")
    errors0 = value("tipforce_stream_frame_errors_total", code="bad_width")
    x = raw_samples(senv.runtime, 10)
    with client.websocket_connect(PATH) as ws:
        _open(ws)
        ws.send_bytes(encode_binary(1, x))
        ws.receive_bytes()
        ws.send_bytes(encode_binary(2, x[:, :3]))
        ws.receive_json()
    assert value("tipforce_stream_frames_total", model="tiny@1") == frames0 + 1
    assert value("tipforce_stream_frame_errors_total", code="bad_width") == errors0 + 1
