"""The compiled frame path (app/streaming/_fastlane.pyx) against the protocol's own rules.

``fast_frame`` must take exactly the frames that the coroutine's path would step without
an error (``client.wire.decode_binary`` + the stream's checks), minus the cases it leaves
to the coroutine on purpose (an FSR column, a NaN is found later by the tick): anything
it takes wrongly would skip a check, anything it refuses only costs speed, so both are
checked here frame by frame. End-to-end behaviour over real sockets (order with context
switches and resets, errors, close codes) is in test_stream_fastws.py.
"""

from __future__ import annotations

import logging
import struct
import time
from collections import deque
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from picows import WSMsgType
from picows.picows import _make_test_ws_frame  # type: ignore[attr-defined]

from app.streaming import _fastlane
from app.streaming.frames import FrameRejected
from client.wire import _FRAME_HEAD, FRAME_MAGIC, KIND_SAMPLES, decode_binary, encode_binary

WIDTH, MAX_ROWS, MAX_BYTES = 24, 50, 64 * 1024


class _Engine:
    def __init__(self) -> None:
        self._raw: list[Any] = []
        self.kicks = 0

    def _kick(self) -> None:
        self.kicks += 1


class _Sock(_fastlane.FastSocket):  # type: ignore[misc]
    """A socket with the fields picows' callback reads, and the two calls it makes."""

    def __init__(self, waiter: Any = None) -> None:
        self.fast_busy, self.inbox, self.backlog, self._waiter = False, deque(), deque(), waiter
        self.conn: Any = None
        self.delivered: list[bytes] = []

    def _to_coroutine(self, message: dict[str, Any]) -> None:
        self.inbox.append(message)

    def deliver_bytes(self, data: bytes) -> None:
        self.delivered.append(data)


def _conn(mode: str = "stateful", last_seq: int = 4) -> Any:
    s = _fastlane.FastStream(model=None, engine=_Engine(), slot=7, mode=mode, window_t=64,
                             live=None, frames=None, n_features=WIDTH, last_seq=last_seq)
    conn = _fastlane.FastConn()
    conn.s, conn.ws, conn._last_message, conn._fast_s = s, _Sock(), 0.0, None
    conn.settings = SimpleNamespace(max_message_bytes=MAX_BYTES, max_rows_per_frame=MAX_ROWS)
    conn.ws.conn = conn
    return conn


def _frame(seq: int = 5, rows: int = 3, width: int = WIDTH, *, magic: bytes = FRAME_MAGIC,
           kind: int = KIND_SAMPLES, flags: int = 0, extra: int = 0) -> bytes:
    body = np.zeros((rows, width), "<f4").tobytes() + b"\0" * extra
    return _FRAME_HEAD.pack(magic, kind, flags, width, seq, rows) + body


def _reference(conn: Any, data: bytes) -> bool:
    """The plain case, from the protocol's definition (docs/results/streaming.md)."""
    s = conn.s
    if s is None or s.mode != "stateful" or not 20 <= len(data) <= MAX_BYTES:
        return False
    magic, kind, flags, width, seq, rows = _FRAME_HEAD.unpack_from(data)
    return (magic == FRAME_MAGIC and kind == KIND_SAMPLES and flags == 0 and width == WIDTH
            and 0 < rows <= MAX_ROWS and seq > s.last_seq and len(data) == 20 + 4 * rows * width)


CASES = {
    "plain": _frame(),
    "one row": _frame(rows=1),
    "most rows": _frame(rows=MAX_ROWS),
    "too many rows": _frame(rows=MAX_ROWS + 1),
    "no rows": _frame(rows=0),
    "seq equal to the last": _frame(seq=4),
    "seq before the last": _frame(seq=1),
    "huge seq": _frame(seq=2**64 - 1),
    "wrong width": _frame(width=WIDTH + 1),
    "FSR column flag": _frame(flags=1),
    "kind 2": _frame(kind=2),
    "bad magic": _frame(magic=b"TFS2"),
    "a byte too many": _frame(extra=1),
    "a byte short": _frame()[:-1],
    "header only": _frame()[:20],
    "shorter than the header": _frame()[:19],
    "empty": b"",
    "too large": _frame(rows=700),
    "from encode_binary": encode_binary(9, np.ones((10, WIDTH), np.float32)),
}


@pytest.mark.parametrize("name", CASES)
def test_fast_frame_takes_exactly_the_plain_frames(name: str) -> None:
    conn = _conn()
    data = CASES[name]
    before = time.monotonic()
    taken = _fastlane.fast_frame(conn, data)
    assert taken == _reference(conn, data), name
    engine = conn.s.engine
    if taken:
        ((slot, queued, seq, owner, t0),) = engine._raw
        assert (slot, queued, owner) == (7, data, conn)
        assert queued is data
        assert seq == struct.unpack_from("<Q", data, 8)[0]
        assert conn.ws.fast_busy
        assert conn._fast_s is conn.s
        assert before <= conn._last_message == t0 <= time.monotonic()
        assert engine.kicks == 1
    else:  # nothing touched
        assert not engine._raw
        assert not conn.ws.fast_busy
        assert conn._fast_s is None
        assert conn._last_message == 0.0
        assert engine.kicks == 0


@pytest.mark.parametrize("mode", ["window", None])
def test_fast_frame_leaves_window_streams_and_unopened_sockets_to_the_coroutine(
        mode: str | None) -> None:
    conn = _conn(mode or "stateful")
    if mode is None:
        conn.s = None
        assert not _fastlane.fast_frame(conn, _frame())
    else:
        assert not _fastlane.fast_frame(conn, _frame())
        assert not conn.s.engine._raw


def test_the_tick_is_woken_once_per_queue_not_per_frame() -> None:
    conn = _conn(last_seq=-1)
    engine = conn.s.engine
    for k in range(3):
        conn.ws.fast_busy = False
        assert _fastlane.fast_frame(conn, _frame(seq=k))
    assert len(engine._raw) == 3
    assert engine.kicks == 1
    engine._raw.clear()  # the tick took the queue: the next frame wakes it again
    assert _fastlane.fast_frame(conn, _frame(seq=10))
    assert engine.kicks == 2


def test_objects_of_other_types_are_refused_not_read_as_c_structs() -> None:
    conn = _conn()
    with pytest.raises(TypeError):
        _fastlane.fast_frame(SimpleNamespace(**{k: getattr(conn, k) for k in (
            "s", "ws", "settings", "_fast_s", "_last_message")}), _frame())
    conn.s = SimpleNamespace(mode="stateful")  # not a FastStream
    with pytest.raises(TypeError):
        _fastlane.fast_frame(conn, _frame())


def test_python_code_sees_the_compiled_fields() -> None:
    conn = _conn(last_seq=-1)
    s = conn.s
    assert _fastlane.fast_frame(conn, _frame(seq=2**64 - 1))
    assert conn._fast_s is s
    assert conn.ws.fast_busy
    assert conn._last_message > 0
    s.last_seq = 2**64 - 1  # an unbounded Python int, as the coroutine's path sets it
    conn.ws.fast_busy = False
    assert not _fastlane.fast_frame(conn, _frame(seq=2**64 - 1))
    assert (s.slot, s.n_features, s.mode, s.window_t) == (7, WIDTH, "stateful", 64)


def test_now_is_the_clock_of_monotonic_and_perf_counter() -> None:
    a, b, c = time.monotonic(), _fastlane.now(), time.perf_counter()
    assert abs(b - a) < 0.01
    assert abs(b - c) < 0.01


class _Listener(_fastlane.FastListener):  # type: ignore[misc]
    def __init__(self, sock: Any) -> None:
        super().__init__()
        self.sock = sock
        self._parts_kind: Any = None
        self.other: list[Any] = []

    def on_other_frame(self, transport: Any, frame: Any) -> None:
        self.other.append((frame.msg_type, frame.get_payload_as_bytes()))


def _listener(waiting: bool = True) -> tuple[_Listener, Any]:
    conn = _conn()
    sock = _Sock(SimpleNamespace(done=lambda: not waiting))
    sock.conn, conn.ws = conn, sock
    return _Listener(sock), conn


def test_the_listener_routes_frames_as_the_python_listener_did() -> None:
    lis, conn = _listener()
    plain, bad = _frame(), _frame(width=3)
    lis.on_ws_frame(None, _make_test_ws_frame(WSMsgType.BINARY, plain, True, False))
    assert [r[1] for r in conn.s.engine._raw] == [plain]  # taken, copied out of the buffer
    # busy with that frame: the next one waits in order (the socket's backlog)
    lis.on_ws_frame(None, _make_test_ws_frame(WSMsgType.BINARY, _frame(seq=6), True, False))
    assert lis.sock.delivered == [_frame(seq=6)]
    conn.ws.fast_busy = False
    lis.on_ws_frame(None, _make_test_ws_frame(WSMsgType.BINARY, bad, True, False))
    assert list(lis.sock.inbox) == [{"type": "websocket.receive", "bytes": bad}]  # its error
    for kind, payload, fin in ((WSMsgType.TEXT, b"{}", True), (WSMsgType.BINARY, plain, False),
                               (WSMsgType.PING, b"", True)):
        lis.on_ws_frame(None, _make_test_ws_frame(kind, payload, fin, False))
    assert [k for k, _ in lis.other] == [WSMsgType.TEXT, WSMsgType.BINARY, WSMsgType.PING]
    lis._parts_kind = WSMsgType.BINARY  # a fragmented message is being joined
    lis.on_ws_frame(None, _make_test_ws_frame(WSMsgType.BINARY, plain, True, False))
    assert len(lis.other) == 4
    assert len(conn.s.engine._raw) == 1


def test_a_socket_whose_coroutine_is_not_waiting_gets_its_frames_in_order() -> None:
    lis, conn = _listener(waiting=False)
    lis.on_ws_frame(None, _make_test_ws_frame(WSMsgType.BINARY, _frame(), True, False))
    assert lis.sock.delivered == [_frame()]
    assert not conn.s.engine._raw


class _Owner:
    def __init__(self, sent: bool = True, fail: bool = False) -> None:
        self.calls: list[Any] = []
        self.sent, self.fail = sent, fail

    def fast_answer(self, seq: int, msg: Any) -> bool:
        if self.fail:
            raise RuntimeError("socket broke")
        self.calls.append(("answer", seq, msg))
        return self.sent

    def fast_rejected(self, data: bytes) -> None:
        self.calls.append(("rejected", data))

    def fast_failed(self, exc: BaseException) -> None:
        self.calls.append(("failed", exc))


def test_answer_frames_hands_each_frame_its_answer(caplog: pytest.LogCaptureFixture) -> None:
    owners = [_Owner(), _Owner(sent=False), _Owner(), _Owner(), _Owner(fail=True)]
    raw = [(i, b"frame%d" % i, 10 + i, o, 100.0 + i) for i, o in enumerate(owners)]
    failed = ValueError("tick")
    buf = np.frombuffer(b"..m0..m1m4", np.uint8).copy()
    messages = [(buf, np.array([[2, 4], [8, 10]])), (buf, np.array([[6, 8]]))]
    where = np.array([[0, 0], [1, 0], [-1, 0], [-1, 0], [0, 1]])
    errors: dict[int, BaseException] = {2: FrameRejected(), 3: failed}
    with caplog.at_level(logging.ERROR):
        t0s = _fastlane.answer_frames(raw, messages, where, errors, FrameRejected,
                                      logging.getLogger("test"))
    assert t0s == [100.0]  # answered and sent: frame 0 only
    assert [(c[0], c[1], bytes(c[2])) for c in owners[0].calls] == [("answer", 10, b"m0")]
    assert [(c[0], c[1], bytes(c[2])) for c in owners[1].calls] == [("answer", 11, b"m1")]
    assert owners[2].calls == [("rejected", b"frame2")]
    assert owners[3].calls == [("failed", failed)]
    assert "stream frame callback failed" in caplog.text  # frame 4's, logged, not raised


def test_group_raw_groups_by_length_in_order_with_slots_and_seqs() -> None:
    rng = np.random.default_rng(0)
    a, b, c = (encode_binary(seq, rng.standard_normal((rows, WIDTH)).astype(np.float32))
               for seq, rows in ((1, 2), (2, 3), (2**63 + 5, 2)))
    raw = [(3, a, 1, None, 0.0), (1, b, 2, None, 0.0), (9, c, 2**63 + 5, None, 0.0)]
    groups = {x.shape[1]: (members, x, slots, seqs)
              for members, x, slots, seqs in _fastlane.group_raw(raw)}
    assert sorted(groups) == [2, 3]  # rows per frame
    members, x, slots, seqs = groups[2]
    assert members.tolist() == [0, 2]
    assert x.dtype == np.float32
    assert x.flags.c_contiguous
    np.testing.assert_array_equal(x, np.stack([decode_binary(a).rows,
                                               decode_binary(c).rows]))
    assert slots.dtype == np.int64
    assert slots.tolist() == [3, 9]
    assert seqs.dtype == np.uint64
    assert seqs.tolist() == [1, 2**63 + 5]
    assert groups[3][0].tolist() == [1]
    np.testing.assert_array_equal(groups[3][1][0], decode_binary(b).rows)
