"""The stream endpoint on picows inside uvicorn: same port, same app, callbacks per frame.

uvicorn hands a WebSocket upgrade to its ``ws`` protocol class (``uvicorn.run(...,
ws=StreamProtocol)`` or ``--ws app.streaming.fastws:StreamProtocol``): this one is a
picows protocol (WebSocket framing, masking and the handshake in Cython), so plain HTTP
still goes through FastAPI while ``/v2/models/{name}/stream`` sockets skip ASGI.

Why: with ASGI every frame costs a queue put, two task wake-ups of the socket's
coroutine (receive, then the engine's future), Starlette's receive/send wrappers and
websockets' Python frame parser — about 80 % of the server's CPU per sample at 300
robots (docs/results/streaming.md, the flame graph). Here a binary frame of an open
stream is checked and queued for the next engine tick from picows' callback, and the
tick writes the estimates; no coroutine and no Python runs per frame: both are compiled
(``FastListener`` and ``fast_answer`` in app/streaming/_fastlane.pyx).

Everything else (open, auth, JSON frames, context switches, reset, close, errors, idle
timeout, close codes, limits) is the same ``StreamConnection`` coroutine as on the ASGI
path, fed by ``PicowsSocket`` (app/streaming/picows_socket.py: the subset of Starlette's
WebSocket it uses). A message goes the coroutine's way whenever the fast path cannot
take it (not open yet, a text message, the coroutine busy, a frame that fails a check):
order is kept, and the slow path gives exactly the same errors. The app's services
(registry, auth, metrics, the stream hub and its engines) are the ones of the FastAPI app
uvicorn serves.
"""

from __future__ import annotations

import asyncio
import logging
import re
from typing import TYPE_CHECKING, Any

from picows import (
    WSAutoPingStrategy,
    WSCloseCode,
    WSFrame,
    WSMsgType,
    WSTransport,
    WSUpgradeRequest,
)
from picows.picows import WSProtocol  # type: ignore[attr-defined]  # not in the stubs

from app.streaming._fastlane import FastListener
from app.streaming.picows_socket import PicowsSocket

if TYPE_CHECKING:
    from fastapi import FastAPI

__all__ = ["STREAM_PATH", "STREAM_WS", "PicowsSocket", "StreamListener", "StreamProtocol"]

log = logging.getLogger(__name__)


class _ClientMistakes(logging.LoggerAdapter):  # type: ignore[type-arg]
    """picows' logger, a level down: a peer's malformed or oversized frame (picows' "WS
    parser error", at ERROR) is the client's mistake, not the server's (INFO), and a
    socket's accept and disconnect lines are per-connection chatter (DEBUG)."""

    def log(self, level: int, msg: object, *args: Any, **kwargs: Any) -> None:
        """Log one level lower than picows asks: ERROR → INFO, INFO → DEBUG."""
        demoted = {logging.ERROR: logging.INFO, logging.INFO: logging.DEBUG}.get(level, level)
        super().log(demoted, msg, *args, **kwargs)


_PICOWS_LOG = _ClientMistakes(logging.getLogger(f"{__name__}.picows"), {})
STREAM_WS = "app.streaming.fastws:StreamProtocol"  # uvicorn's ``ws`` setting for this path
STREAM_PATH = re.compile(r"^/v2/models/([^/]+)/stream/?$")


class StreamListener(FastListener):  # type: ignore[misc]
    """One stream socket: reassembles messages and feeds its ``PicowsSocket``."""

    def __init__(self, app: FastAPI, name: str, request: WSUpgradeRequest,
                 max_message_bytes: int, max_queued: int = 256) -> None:
        super().__init__()
        self.app, self.name, self.request = app, name, request
        self.max_message_bytes, self.max_queued = max_message_bytes, max_queued
        self.sock: PicowsSocket | None = None  # FastListener's field
        self.task: asyncio.Task[None] | None = None
        self._parts: list[bytes] = []
        self._parts_kind: WSMsgType | None = None
        self._parts_size = 0
        self._skip_rest = False  # the rest of an oversized fragmented message

    def on_ws_connected(self, transport: WSTransport) -> None:
        """Start the stream's coroutine (open, control messages, teardown)."""
        from app.streaming.hub import hub_of
        from app.streaming.session import StreamConnection

        self.sock = PicowsSocket(transport, self.request, self.max_queued)
        conn = StreamConnection(self.sock, hub_of(self.app), self.name)  # type: ignore[arg-type]
        self.sock.conn = conn
        self.task = asyncio.get_running_loop().create_task(conn.serve())

    def on_other_frame(self, transport: WSTransport, frame: WSFrame) -> None:
        """Turn frames into whole messages (fragments joined) and route them.

        The plain binary frame of an open stream never gets here: ``FastListener``
        (compiled, app/streaming/_fastlane.pyx) takes it to the next tick, or hands it
        to the socket's coroutine.
        """
        kind = frame.msg_type
        if kind is WSMsgType.CLOSE:
            transport.send_close(frame.get_close_code())
            transport.disconnect()
            return
        if kind not in (WSMsgType.BINARY, WSMsgType.TEXT, WSMsgType.CONTINUATION):
            return  # ping (picows answers it) and pong
        if kind is not WSMsgType.CONTINUATION:
            self._parts, self._parts_kind, self._parts_size = [], kind, 0
            self._skip_rest = False
        elif self._skip_rest:
            self._skip_rest = not frame.fin
            return
        elif self._parts_kind is None:
            self._fail(transport, "continuation frame without a first fragment")
            return
        if frame.fin and kind is not WSMsgType.CONTINUATION:  # one frame, one message
            self._parts_kind = None
            self._route(transport, kind, frame.get_payload_as_bytes())
            return
        self._parts.append(frame.get_payload_as_bytes())
        self._parts_size += frame.payload_size
        # Past the limit the size alone decides (the coroutine closes with 1009), so
        # an endless fragmented message never grows beyond the limit and one frame.
        if frame.fin or self._parts_size > self.max_message_bytes:
            assert self._parts_kind is not None
            whole, kind_ = b"".join(self._parts), self._parts_kind
            self._parts, self._parts_kind, self._skip_rest = [], None, not frame.fin
            self._route(transport, kind_, whole)

    def _route(self, transport: WSTransport, kind: WSMsgType, payload: bytes) -> None:
        assert self.sock is not None
        if kind is WSMsgType.TEXT:
            try:
                text = payload.decode()
            except UnicodeDecodeError:
                transport.send_close(WSCloseCode.INVALID_TEXT, b"text message is not UTF-8")
                transport.disconnect()
                return
            self.sock.deliver({"type": "websocket.receive", "text": text})
        else:
            self.sock.deliver({"type": "websocket.receive", "bytes": payload})

    def _fail(self, transport: WSTransport, reason: str) -> None:
        transport.send_close(WSCloseCode.PROTOCOL_ERROR, reason.encode())
        transport.disconnect()

    def on_ws_disconnected(self, transport: WSTransport) -> None:
        """Tell the coroutine; it frees the stream's slot."""
        if self.sock is not None:
            self.sock.fast_busy = False
            self.sock.backlog.clear()
            self.sock.inbox.clear()
            self.sock._to_coroutine({"type": "websocket.disconnect", "code": 1006})


def _fastapi_app(app: Any) -> FastAPI:
    """Return the FastAPI app under uvicorn's wrappers (proxy headers, message logger)."""
    from fastapi import FastAPI

    seen = 0
    while not isinstance(app, FastAPI) and seen < 16:
        app = getattr(app, "app", None)
        seen += 1
    if not isinstance(app, FastAPI):
        raise RuntimeError("app.streaming.fastws needs uvicorn to serve the tipforce app")
    return app


class StreamProtocol(WSProtocol):  # type: ignore[misc]
    """uvicorn's WebSocket protocol class: picows for the stream route, 404 elsewhere."""

    def __init__(self, config: Any, server_state: Any, app_state: Any = None,
                 on_connection_lost: Any = None) -> None:
        from app.streaming.hub import hub_of

        self._app = _fastapi_app(config.loaded_app)
        self._server_state = server_state
        settings = hub_of(self._app).settings
        self._max_message, self._max_queued = settings.max_message_bytes, settings.max_queued
        super().__init__(
            None, None, False, self._listener, _PICOWS_LOG, True,  # disconnect on exception
            config.ws_ping_timeout or 20.0,  # handshake timeout
            False, 20.0, 20.0, WSAutoPingStrategy.PING_WHEN_IDLE,  # no server pings
            True,  # answer pings
            2 * self._max_message + 1024,  # frame size limit; the message limit is ours
            None, 16 * 1024)

    def _listener(self, request: WSUpgradeRequest) -> StreamListener | None:
        match = STREAM_PATH.match(request.path.decode("latin-1").split("?", 1)[0])
        if match is None:
            return None
        return StreamListener(self._app, match.group(1), request, self._max_message,
                              self._max_queued)

    def connection_made(self, transport: asyncio.Transport) -> None:
        """Register with uvicorn (so its shutdown reaches this socket), then picows."""
        self._server_state.connections.add(self)
        super().connection_made(transport)

    def connection_lost(self, exc: Exception | None) -> None:
        """Unregister, then picows."""
        self._server_state.connections.discard(self)
        super().connection_lost(exc)

    def data_received(self, data: bytes) -> None:
        """Take the upgrade request uvicorn already read (picows is a buffered protocol)."""
        view = memoryview(data)
        while view:
            buf = self.get_buffer(len(view))
            n = min(len(buf), len(view))
            buf[:n] = view[:n]
            self.buffer_updated(n)
            view = view[n:]

    def shutdown(self) -> None:
        """Server shutdown: close with 1012 (service restart), as uvicorn's own does."""
        transport = self.transport
        if transport is not None and not transport.is_disconnected:
            transport.send_close(WSCloseCode.SERVICE_RESTART, b"server shutting down")
            transport.disconnect()
