"""One WebSocket stream: open, frames, context switches, reset, close and the idle timeout.

The connection's coroutine is here; opening and context switches are in ``opening``,
the picows callback path in ``callbacks``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
import uuid
from typing import Any

from fastapi import WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from app.budgets import Client
from app.errors import RateLimitedError
from app.metrics import ACTIVE_STREAMS
from app.streaming.callbacks import FastCallbacks
from app.streaming.checks import check_frame
from app.streaming.engine import Result
from app.streaming.hub import StreamHub
from app.streaming.metrics import CLOSES, FRAME_ERRORS, FRAME_SECONDS
from app.streaming.opening import StreamOpening, _Open
from client.wire import (
    CLIENT_MESSAGE,
    CloseCode,
    CloseMsg,
    ContextMsg,
    Frame,
    FrameError,
    FrameMsg,
    OpenMsg,
    ProtocolViolation,
    ResetMsg,
    decode_binary,
    encode_estimates,
    estimates_json,
    frame_from_json,
)

log = logging.getLogger(__name__)
Message = OpenMsg | FrameMsg | ContextMsg | ResetMsg | CloseMsg
_VIOLATIONS = {"json_invalid", "json_type", "union_tag_invalid", "union_tag_not_found",
               "model_attributes_type", "dict_type"}


class _Disconnected(Exception):
    pass


class _Closed(Exception):
    pass


class StreamConnection(StreamOpening, FastCallbacks):
    """Serve one socket until it closes."""

    def __init__(self, ws: WebSocket, hub: StreamHub, name: str) -> None:
        self.ws, self.hub, self.name = ws, hub, name
        self.settings = hub.settings
        self.id = uuid.uuid4().hex[:12]
        self.s: _Open | None = None
        self.client = None  # whose stream budget an open stream holds (StreamOpening)
        self._pending: Client | None = None  # the address this socket is pending for
        # time.monotonic() of the latest message (the idle watchdog reads it); not
        # loop.time(): asyncio.get_running_loop() calls getpid() on every call.
        self._last_message = 0.0
        self._idle = False
        self._fast_s: _Open | None = None  # the open stream of the fast frame in flight

    async def serve(self) -> None:
        """Accept, open the stream, answer frames; always free the slot at the end."""
        await self.ws.accept()
        loop = asyncio.get_running_loop()
        self._last_message = time.monotonic()
        watchdog = loop.create_task(self._watch(asyncio.current_task()))
        peer = self.ws.client
        self._pending = Client(key=None, address=peer.host if peer else "unknown")
        try:
            self._admit_socket(self._pending)
            while self.s is None:
                try:
                    await self._await_open()
                except FrameError as err:
                    await self._report(err)
            self._opened_socket()
            while True:  # the hot path: one iteration per frame, no extra coroutine layers
                try:
                    await self._dispatch(await self._receive())
                except FrameError as err:
                    await self._report(err)
        except ProtocolViolation as v:
            await self._close(v.code, v.reason, error=True)
        except asyncio.CancelledError:
            if not self._idle:
                raise
            task = asyncio.current_task()
            if task is not None:
                task.uncancel()  # our own watchdog's cancel, handled here
            what = "stream" if self.s else "socket (no open message)"
            await self._close(CloseCode.IDLE, f"{what} idle for more than "
                              f"{self._timeout():g} s; its state was freed: open a new stream")
        except (_Disconnected, _Closed, WebSocketDisconnect):
            pass
        except Exception:
            log.exception("stream %s failed", self.id)
            await self._close(CloseCode.INTERNAL, "internal error; see the server log")
        finally:
            watchdog.cancel()
            self._free()

    async def _watch(self, task: asyncio.Task[Any] | None) -> None:
        """Cancel ``task`` once no message came for the timeout.

        One sleeping task per socket instead of ``asyncio.timeout`` around every receive:
        at 9,000 frames/s re-arming a timer per frame was a measurable share of the loop.
        """
        while task is not None:
            left = self._last_message + self._timeout() - time.monotonic()
            if left <= 0:
                self._idle = True
                task.cancel()
                return
            await asyncio.sleep(left)

    async def _await_open(self) -> None:
        msg = await self._receive()
        if not isinstance(msg, OpenMsg):
            raise ProtocolViolation("the first message must be {\"type\": \"open\", ...}")
        await self._open(msg)

    def _timeout(self) -> float:
        return self.settings.idle_timeout_s if self.s else self.settings.open_timeout_s

    async def _report(self, err: FrameError) -> None:
        """Answer a bad message with an error on the socket; the stream stays open."""
        FRAME_ERRORS.labels(code=err.code).inc()
        if self.s is not None:
            self.s.live.errors += 1
        await self.ws.send_text(json.dumps(err.to_message()))

    async def _receive(self) -> Message | Frame:
        message = await self.ws.receive()
        self._last_message = time.monotonic()
        if message["type"] == "websocket.disconnect":
            raise _Disconnected
        if message["type"] == "tipforce.failed":  # a fast-path frame's tick failed
            raise message["error"]
        data: bytes | None = message.get("bytes")
        text: str | None = message.get("text")
        size = len(data) if data is not None else len(text or "")
        if size > self.settings.max_message_bytes:
            raise ProtocolViolation(f"message of {size} bytes exceeds the limit of "
                                    f"{self.settings.max_message_bytes}", CloseCode.TOO_BIG)
        if data is not None:
            if self.s is None:
                raise ProtocolViolation("open the stream with a JSON open message before "
                                        "sending binary frames")
            return decode_binary(data)
        return self._parse(text or "")

    def _parse(self, text: str) -> Message:
        try:
            return CLIENT_MESSAGE.validate_json(text)
        except ValidationError as exc:
            errors = exc.errors(include_url=False)
            if any(e["type"] in _VIOLATIONS or not e["loc"] for e in errors):
                raise ProtocolViolation(
                    "not a message of this protocol (JSON object with type open, frame, "
                    f"context, reset or close): {errors[0]['msg']}") from None
            first = errors[0]
            where = ".".join(str(p) for p in first["loc"][1:])
            raise FrameError(f"bad_{first['loc'][0]}",
                             f"invalid {first['loc'][0]} message at {where}: {first['msg']}"
                             ) from None

    async def _dispatch(self, msg: Message | Frame) -> None:
        assert self.s is not None
        if isinstance(msg, Frame):
            await self._frame(msg)
        elif isinstance(msg, FrameMsg):
            await self._frame(frame_from_json(msg))
        elif isinstance(msg, ContextMsg):
            await self._switch(msg)
        elif isinstance(msg, ResetMsg):
            self.s.engine.reset(self.s.slot)
            await self.ws.send_text(json.dumps({"type": "reset", "seq": self.s.last_seq}))
        elif isinstance(msg, CloseMsg):
            await self.ws.send_text(json.dumps({"type": "closed", "seq": self.s.last_seq}))
            await self._close(CloseCode.NORMAL, "closed by the client")
            raise _Closed
        else:
            raise ProtocolViolation("the stream is already open; send frames, context, "
                                    "reset or close")


    # --- frames -------------------------------------------------------------------------
    def _check(self, f: Frame) -> None:
        assert self.s is not None
        s = self.s
        check_frame(f, last_seq=s.last_seq, features=s.model.version.features,
                    max_rows=self.settings.max_rows_per_frame,
                    window_t=s.window_t if s.mode == "window" else None)

    async def _frame(self, f: Frame) -> None:
        assert self.s is not None
        start = time.perf_counter()
        self._check(f)
        s = self.s
        if s.mode == "window":
            x = f.rows.reshape(-1, s.window_t, f.rows.shape[1])
            res = await s.engine.submit(s.slot, x, "window")
        else:
            res = await s.engine.submit(s.slot, f.rows, "step")
        s.last_seq = f.seq
        try:
            if f.binary:
                await self.ws.send_bytes(encode_estimates(f.seq, res.adc, res.newton,
                                                          res.interval))
            else:
                await self.ws.send_text(json.dumps(estimates_json(f.seq, res.adc, res.newton,
                                                                  res.interval)))
        except RuntimeError as exc:  # the peer closed while its frame ran: uvicorn refuses
            raise _Disconnected from exc  # the send after its close handshake; not an error
        self._answered(f, res, start)

    def _answered(self, f: Frame, res: Result, start: float) -> None:
        """Record an answered frame: the live board, the frame time and the counters."""
        assert self.s is not None
        s = self.s
        fsr = f.fsr
        if fsr is not None and s.mode == "window":
            fsr = fsr.reshape(-1, s.window_t)[:, -1]
        s.live.record(res.newton, None if fsr is None else s.model.to_newton(fsr))
        elapsed = time.perf_counter() - start
        self.hub.frame_seconds.append(elapsed)
        FRAME_SECONDS.observe(elapsed)
        s.frames.inc()


    # --- teardown -----------------------------------------------------------------------
    async def _close(self, code: int, reason: str, *, error: bool = False) -> None:
        CLOSES.labels(code=str(code)).inc()
        try:
            if error:
                await self.ws.send_text(json.dumps({"type": "error", "code": "protocol",
                                                    "message": reason, "seq": None}))
            await self.ws.close(code=code, reason=reason[:120])
        except Exception:  # the peer is gone already
            log.debug("stream %s: close after disconnect", self.id)

    def _admit_socket(self, address: Client) -> None:
        """Count the socket as pending for its address until it opens a stream (or closes)."""
        try:
            self.hub.services.budgets.pending.acquire(address)
        except RateLimitedError as exc:
            self._pending = None
            raise ProtocolViolation(exc.message, CloseCode.TRY_AGAIN) from None

    def _opened_socket(self) -> None:
        if self._pending is not None:
            self.hub.services.budgets.pending.release(self._pending)
            self._pending = None

    def _free(self) -> None:
        self._opened_socket()
        if self.client is not None:
            self.hub.services.budgets.streams.release(self.client)
            self.client = None
        if self.s is not None:
            self.s.engine.release(self.s.slot)
            self.hub.live.remove(self.id)
            ACTIVE_STREAMS.dec()
            self.s = None
