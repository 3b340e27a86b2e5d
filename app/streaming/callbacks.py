"""The callback path of a stream: binary frames from the picows socket straight to a tick.

``FastCallbacks`` is the part of ``StreamConnection`` (app/streaming/session.py) that
app/streaming/fastws.py calls without the connection's coroutine: ``fast_frame`` takes
the plain case of a binary frame and queues it on the engine, and the engine's tick
answers through ``fast_answer``, ``fast_rejected`` or ``fast_failed`` (the ``FastOwner``
protocol of app/streaming/frames.py).
"""

from __future__ import annotations

from typing import Any

from fastapi import WebSocket

from app.streaming import _fastlane
from app.streaming.opening import _Open
from app.streaming.settings import StreamSettings


class FastCallbacks(_fastlane.FastConn):
    """Take binary frames from picows' callback and answer them from the tick.

    Its fields (``ws``, ``settings``, ``s``, ``_fast_s``, ``_last_message``) are
    ``FastConn``'s, compiled: the frame path reads them on every frame.
    """

    ws: WebSocket
    settings: StreamSettings
    s: _Open | None
    _fast_s: _Open | None

    # Queue a binary frame for the next tick without the coroutine (False: not taken),
    # and write its estimates from the tick: compiled, as is the picows callback that
    # takes most frames (``FastListener``, app/streaming/_fastlane.pyx).
    fast_frame = _fastlane.fast_frame
    fast_answer = _fastlane.fast_answer

    def fast_rejected(self, data: bytes) -> None:
        """A NaN or inf in a fast frame: the coroutine's exact check answers it."""
        ws: Any = self.ws
        ws._to_coroutine({"type": "websocket.receive", "bytes": data})
        ws.fast_done()

    def fast_failed(self, exc: BaseException) -> None:
        """The tick of a fast frame failed: the coroutine closes the stream (1011)."""
        ws: Any = self.ws
        ws._to_coroutine({"type": "tipforce.failed", "error": exc})
