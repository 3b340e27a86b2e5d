"""The callback path of a stream: binary frames from the picows socket straight to a tick.

``FastCallbacks`` is the part of ``StreamConnection`` (app/streaming/session.py) that
app/streaming/fastws.py calls without the connection's coroutine: ``fast_frame`` takes
the plain case of a binary frame and queues it on the engine, and the engine's tick
answers through ``fast_answer``, ``fast_rejected`` or ``fast_failed`` (the ``FastOwner``
protocol of app/streaming/frames.py).
"""

from __future__ import annotations

import time
from typing import Any

from fastapi import WebSocket

from app.streaming.opening import _Open
from app.streaming.settings import StreamSettings
from client.wire import _FRAME_HEAD, FRAME_MAGIC, HEADER_BYTES, KIND_SAMPLES


class FastCallbacks:
    """Take binary frames from picows' callback and answer them from the tick."""

    ws: WebSocket
    settings: StreamSettings
    s: _Open | None
    _last_message: float
    _fast_s: _Open | None

    def fast_frame(self, data: bytes) -> bool:
        """Queue a binary frame for the next tick without this coroutine; False: not taken.

        Called by the picows socket while this coroutine waits for a message. Only the
        plain case is taken: an open stateful stream, a well-formed header without the
        FSR flag, the model's width, rows within the limit, seq after the last one; the
        tick decodes the rows and checks them for NaN/inf for all frames at once.
        Anything else goes to the coroutine, which gives the same answer or error as on
        the ASGI path (``decode_binary``, ``check_frame``).
        """
        s = self.s
        if s is None or s.mode != "stateful" or len(data) > self.settings.max_message_bytes:
            return False
        if len(data) < HEADER_BYTES:
            return False
        magic, kind, flags, width, seq, rows = _FRAME_HEAD.unpack_from(data)
        if (magic != FRAME_MAGIC or kind != KIND_SAMPLES or flags or width != s.n_features
                or not 0 < rows <= self.settings.max_rows_per_frame or seq <= s.last_seq
                or len(data) != HEADER_BYTES + 4 * rows * width):
            return False
        self._last_message = time.monotonic()
        self.ws.fast_busy = True  # type: ignore[attr-defined]
        self._fast_s = s
        s.engine.submit_raw(s.slot, data, seq, self)
        return True

    def fast_answer(self, seq: int, message: Any, newton: Any, wall: float) -> bool:
        """Write a fast frame's estimates (the engine's tick, once per frame)."""
        ws: Any = self.ws
        s = self.s
        if s is self._fast_s and s is not None:  # still the same open stream
            s.last_seq = seq
            if not ws.send_binary_fast(message):
                return False  # the peer left while its frame ran
            s.live.record(newton, None, wall)
            sent = True
        else:
            sent = False
        if ws.backlog:
            ws.fast_done()
        else:
            ws.fast_busy = False
        return sent

    def fast_rejected(self, data: bytes) -> None:
        """A NaN or inf in a fast frame: the coroutine's exact check answers it."""
        ws: Any = self.ws
        ws._to_coroutine({"type": "websocket.receive", "bytes": data})
        ws.fast_done()

    def fast_failed(self, exc: BaseException) -> None:
        """The tick of a fast frame failed: the coroutine closes the stream (1011)."""
        ws: Any = self.ws
        ws._to_coroutine({"type": "tipforce.failed", "error": exc})
