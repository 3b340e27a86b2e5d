"""The socket a stream's coroutine sees on the picows path: Starlette's WebSocket, in part.

``PicowsSocket`` gives ``StreamConnection`` the calls it makes on a Starlette WebSocket
(accept, receive, send, close) over a picows transport, and routes each message that
picows' callback reassembled: a binary frame the fast path can take goes straight to
the engine (``StreamConnection.fast_frame``), anything else waits in order for the
coroutine. The listener and uvicorn's protocol class are in app/streaming/fastws.py.
"""

from __future__ import annotations

import asyncio
from collections import deque
from typing import TYPE_CHECKING, Any

from picows import WSCloseCode, WSMsgType, WSTransport, WSUpgradeRequest
from starlette.datastructures import Address

from app.streaming._fastlane import FastSocket

if TYPE_CHECKING:
    from app.streaming.session import StreamConnection

_CLOSE_GRACE_S = 2.0  # how long a socket closed by the server waits for the peer's reply


class PicowsSocket(FastSocket):
    """The part of Starlette's ``WebSocket`` that ``StreamConnection`` uses, over picows.

    Messages wait in ``inbox`` for the coroutine; ``backlog`` holds those that arrived
    while a fast-path frame was in flight (one frame per stream is stepped at a time).
    Those fields, ``fast_busy``, ``conn`` and ``_waiter`` are ``FastSocket``'s, compiled:
    picows' callback reads them on every frame.
    """

    def __init__(self, transport: WSTransport, request: WSUpgradeRequest,
                 max_queued: int = 256) -> None:
        self.transport = transport
        # Messages that may wait unanswered (inbox + backlog): a peer that sends without
        # reading the estimates is closed instead of queueing without bound.
        self.max_queued = max_queued
        self._closing = False  # closed for queueing too much: later messages are dropped
        self.headers = request.headers
        peer = transport.underlying_transport.get_extra_info("peername")
        # As Starlette's ``WebSocket.client``: the address a stream's budget is charged to.
        self.client = Address(str(peer[0]), int(peer[1])) if peer else None
        self.inbox: deque[dict[str, Any]] = deque()
        self.backlog: deque[dict[str, Any]] = deque()
        self.fast_busy = False
        self.conn: StreamConnection | None = None
        self._waiter: asyncio.Future[None] | None = None

    # --- the coroutine's side -----------------------------------------------------------
    async def accept(self) -> None:
        """Nothing to do: picows answered the upgrade before the listener ran."""

    async def receive(self) -> dict[str, Any]:
        """Return the next message for the coroutine (ASGI-shaped)."""
        while not self.inbox:
            self._waiter = asyncio.get_running_loop().create_future()
            try:
                await self._waiter
            finally:
                self._waiter = None
        return self.inbox.popleft()

    async def send_text(self, text: str) -> None:
        """Send a text message."""
        self.send_now(WSMsgType.TEXT, text.encode())

    async def send_bytes(self, data: bytes) -> None:
        """Send a binary message."""
        self.send_now(WSMsgType.BINARY, data)

    async def close(self, code: int = 1000, reason: str = "") -> None:
        """Send the close frame and drop the connection."""
        if not self.transport.is_disconnected:
            self.transport.send_close(WSCloseCode(code), reason.encode())
            self.transport.disconnect()

    def send_now(self, kind: WSMsgType, data: bytes | memoryview) -> None:
        """Write a message now (loop thread); refused like Starlette's after a close."""
        if self.transport.is_disconnected or self.transport.is_close_frame_sent:
            raise RuntimeError("the socket is closed")
        self.transport.send(kind, data)

    # --- picows' side -------------------------------------------------------------------
    def _coroutine_waiting(self) -> bool:
        return self._waiter is not None and not self._waiter.done() and not self.inbox

    def deliver(self, message: dict[str, Any]) -> None:
        """Route one message: the fast path when it can take it, else the coroutine."""
        if self.fast_busy:
            if not self._overflowing():
                self.backlog.append(message)
            return
        data = message.get("bytes")
        if (data is not None and self.conn is not None and self._coroutine_waiting()
                and self.conn.fast_frame(data)):
            return
        self._to_coroutine(message)

    def deliver_bytes(self, data: bytes) -> None:
        """Route one binary message (the hot path: no message dict unless it must wait)."""
        if (not self.fast_busy and self.conn is not None and self._coroutine_waiting()
                and self.conn.fast_frame(data)):
            return
        self.deliver({"type": "websocket.receive", "bytes": data})

    def fast_done(self) -> None:
        """The in-flight fast frame was answered: take what arrived meanwhile."""
        self.fast_busy = False
        while self.backlog and not self.fast_busy:
            message = self.backlog.popleft()
            data = message.get("bytes")
            if (data is not None and self.conn is not None and self._coroutine_waiting()
                    and self.conn.fast_frame(data)):
                continue
            self._to_coroutine(message)
            while self.backlog:  # the rest follows it, in order
                self._to_coroutine(self.backlog.popleft())

    def _overflowing(self) -> bool:
        """Close the socket when ``max_queued`` messages wait already; True when closed
        (what arrives after the close frame is dropped)."""
        if self._closing:
            return True
        if len(self.inbox) + len(self.backlog) < self.max_queued:
            return False
        self._closing = True
        self.inbox.clear()
        self.backlog.clear()
        if not self.transport.is_disconnected:
            self.transport.send_close(WSCloseCode.POLICY_VIOLATION,
                                      f"more than {self.max_queued} messages wait "
                                      "unanswered; read the answers before sending more"
                                      .encode())
            # Not at once: with the peer's frames still unread the kernel would answer a
            # reset, and the peer would never read why. Its close reply ends it sooner.
            asyncio.get_running_loop().call_later(_CLOSE_GRACE_S, self._disconnect)
        return True

    def _disconnect(self) -> None:
        if not self.transport.is_disconnected:
            self.transport.disconnect()

    def _to_coroutine(self, message: dict[str, Any]) -> None:
        if message["type"] != "websocket.disconnect" and self._overflowing():
            return
        self.inbox.append(message)
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(None)
