"""Stream samples to ``WS /v2/models/{name}/stream`` and get one estimate per sample back.

::

    from client.stream import open_stream

    with open_stream("http://127.0.0.1:8000", "tipforce-lstm", surface="steel",
                     tool="hard") as s:
        est = s.send(samples)            # (n, 24) raw inputs → Estimates
        est.newton                       # (n,) force in N, one per sample

    # A version of another signal schema: its context labels, its F inputs per sample.
    with open_stream(url, "mis-tool", context={"instrument": "Tool_4_Maryland", "jaw": "L",
                                               "condition": "Pitch_2"}) as s:
        est = s.send(samples)            # (n, 6) → est.value in the label's unit

``open_async_stream`` gives the same API as coroutines. Frames go binary (float32) by
default; ``binary=False`` sends JSON. An ``error`` answer raises ``StreamError`` (the
stream stays usable); a closed socket raises ``StreamClosed`` with the close code.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator, Iterator, Mapping
from contextlib import asynccontextmanager, contextmanager, suppress
from typing import Any
from urllib.parse import urlsplit, urlunsplit

import numpy as np
from numpy.typing import ArrayLike
from websockets.asyncio.client import ClientConnection as AsyncConnection
from websockets.asyncio.client import connect as async_connect
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from client.wire import (
    Estimates,
    decode_estimates,
    encode_binary,
    estimates_from_json,
)

__all__ = ["AsyncStream", "Estimates", "Stream", "StreamClosed", "StreamError",
           "open_async_stream", "open_stream", "stream_url"]


PROTOCOL = "protocol"  # the error code the server sends right before closing


class StreamError(Exception):
    """The server answered a frame or message with an error; the stream is still open."""

    def __init__(self, code: str, message: str, seq: int | None = None) -> None:
        super().__init__(f"[{code}] {message}")
        self.code, self.message, self.seq = code, message, seq


class StreamClosed(Exception):
    """The server closed the stream (``code``, ``reason``: see the protocol's close codes)."""

    def __init__(self, code: int | None, reason: str) -> None:
        super().__init__(f"stream closed ({code}): {reason}")
        self.code, self.reason = code, reason


def stream_url(base_url: str, model: str) -> str:
    """Return the ws:// URL of a model's stream endpoint from the server's http(s) URL."""
    parts = urlsplit(base_url)
    scheme = {"http": "ws", "https": "wss"}.get(parts.scheme, parts.scheme)
    path = parts.path.rstrip("/") + f"/v2/models/{model}/stream"
    return urlunsplit((scheme, parts.netloc, path, "", ""))


def _open_message(*, version: str | None, surface: str | None, tool: str | None,
                  context_id: int | None, mode: str, label: str,
                  window_t: int | None, context: Mapping[str, str] | None = None,
                  strict: bool = False) -> str:
    msg: dict[str, Any] = {"type": "open", "mode": mode, "label": label}
    if strict:
        msg["strict"] = True
    for key, value in (("version", version), ("surface", surface), ("tool", tool),
                       ("context_id", context_id), ("window_t", window_t)):
        if value is not None:
            msg[key] = value
    if context is not None:
        msg["context"] = dict(context)
    return json.dumps(msg)


def _context_message(surface: str | None, tool: str | None, context_id: int | None,
                     context: Mapping[str, str] | None, strict: bool = False
                     ) -> dict[str, Any]:
    msg: dict[str, Any] = {"type": "context", "surface": surface, "tool": tool,
                           "context_id": context_id}
    if context is not None:
        msg["context"] = dict(context)
    if strict:
        msg["strict"] = True
    return msg


def _reply(raw: str | bytes) -> dict[str, Any] | Estimates:
    if isinstance(raw, bytes):
        return decode_estimates(raw)
    msg: dict[str, Any] = json.loads(raw)
    if msg.get("type") == "error":
        raise StreamError(str(msg.get("code")), str(msg.get("message")), msg.get("seq"))
    if msg.get("type") == "estimates":
        return estimates_from_json(msg)
    return msg


def _frame(seq: int, samples: ArrayLike, fsr: ArrayLike | None, binary: bool) -> str | bytes:
    rows = np.asarray(samples, dtype=np.float32)
    if rows.ndim == 1:
        rows = rows[None]
    fsr_arr = None if fsr is None else np.asarray(fsr, dtype=np.float32).reshape(-1)
    if binary:
        return encode_binary(seq, rows, fsr_arr)
    msg: dict[str, Any] = {"type": "frame", "seq": seq, "samples": rows.tolist()}
    if fsr_arr is not None:
        msg["fsr"] = fsr_arr.tolist()
    return json.dumps(msg)


def _closed(exc: ConnectionClosed) -> StreamClosed:
    rcvd = exc.rcvd
    return StreamClosed(rcvd.code if rcvd else None, rcvd.reason if rcvd else "")


def _headers(api_key: str | None) -> dict[str, str]:
    return {"Authorization": f"Bearer {api_key}"} if api_key else {}


class Stream:
    """An open stream (synchronous)."""

    def __init__(self, ws: ClientConnection, info: dict[str, Any], binary: bool) -> None:
        self.ws, self.info, self.binary = ws, info, binary
        self.seq = 0

    def _recv(self) -> dict[str, Any] | Estimates:
        try:
            try:
                return _reply(self.ws.recv())
            except StreamError as err:
                if err.code != PROTOCOL:
                    raise
                self.ws.recv()  # a protocol error is followed by the close
                raise
        except ConnectionClosed as exc:
            raise _closed(exc) from None

    def send(self, samples: ArrayLike, fsr: ArrayLike | None = None,
             seq: int | None = None) -> Estimates:
        """Send one frame of samples (n, F) (or windows in window mode); return estimates."""
        self.seq = self.seq + 1 if seq is None else seq
        self.ws.send(_frame(self.seq, samples, fsr, self.binary))
        reply = self._recv()
        if not isinstance(reply, Estimates):
            raise StreamError("unexpected", f"expected estimates, got {reply}")
        return reply

    def _control(self, msg: dict[str, Any]) -> dict[str, Any]:
        self.ws.send(json.dumps(msg))
        reply = self._recv()
        assert isinstance(reply, dict)
        return reply

    def reset(self) -> None:
        """Zero the stream's recurrent state on the server."""
        self._control({"type": "reset"})

    def set_context(self, *, surface: str | None = None, tool: str | None = None,
                    context_id: int | None = None, context: Mapping[str, str] | None = None,
                    strict: bool = False) -> dict[str, Any]:
        """Switch to another context (None everywhere: the baseline); return its description.

        ``context``: the version's context labels, e.g. ``{"instrument": …, "jaw": …}``. A
        regime without a context switches to z₀ (the reply's ``parameters`` say why) unless
        ``strict``, which raises StreamError ``not_found`` and keeps the stream's context.
        """
        return self._control(_context_message(surface, tool, context_id, context, strict))

    def close(self) -> None:
        """Close the stream cleanly."""
        with suppress(StreamClosed, ConnectionClosed):
            self._control({"type": "close"})
        self.ws.close()


@contextmanager
def open_stream(base_url: str, model: str, *, version: str | None = None,
                surface: str | None = None, tool: str | None = None,
                context_id: int | None = None, mode: str = "stateful", binary: bool = True,
                api_key: str | None = None, label: str = "",
                window_t: int | None = None,
                context: Mapping[str, str] | None = None,
                strict: bool = False) -> Iterator[Stream]:
    """Open a stream on a model (version number or alias; default @production).

    The context is named by ``context`` (the version's context labels), by ``surface`` and
    ``tool`` (the swab's), or by ``context_id``; none of them: the baseline. A named
    regime without a context streams with z₀ (``info["parameters"]`` says so and why);
    ``strict`` makes that an error instead.
    """
    # No permessage-deflate: float32 samples barely compress and zlib costs both ends CPU.
    with connect(stream_url(base_url, model), additional_headers=_headers(api_key),
                 max_size=2**24, compression=None) as ws:
        ws.send(_open_message(version=version, surface=surface, tool=tool,
                              context_id=context_id, mode=mode, label=label,
                              window_t=window_t, context=context, strict=strict))
        stream = Stream(ws, {}, binary)
        info = stream._recv()
        assert isinstance(info, dict)
        stream.info = info
        try:
            yield stream
        finally:
            stream.close()


class AsyncStream:
    """An open stream (asyncio)."""

    def __init__(self, ws: AsyncConnection, info: dict[str, Any], binary: bool) -> None:
        self.ws, self.info, self.binary = ws, info, binary
        self.seq = 0

    async def _recv(self) -> dict[str, Any] | Estimates:
        try:
            try:
                return _reply(await self.ws.recv())
            except StreamError as err:
                if err.code != PROTOCOL:
                    raise
                await self.ws.recv()  # a protocol error is followed by the close
                raise
        except ConnectionClosed as exc:
            raise _closed(exc) from None

    async def send(self, samples: ArrayLike, fsr: ArrayLike | None = None,
                   seq: int | None = None) -> Estimates:
        """Send one frame of samples; return its estimates."""
        self.seq = self.seq + 1 if seq is None else seq
        await self.ws.send(_frame(self.seq, samples, fsr, self.binary))
        reply = await self._recv()
        if not isinstance(reply, Estimates):
            raise StreamError("unexpected", f"expected estimates, got {reply}")
        return reply

    async def _control(self, msg: dict[str, Any]) -> dict[str, Any]:
        await self.ws.send(json.dumps(msg))
        reply = await self._recv()
        assert isinstance(reply, dict)
        return reply

    async def reset(self) -> None:
        """Zero the stream's recurrent state on the server."""
        await self._control({"type": "reset"})

    async def set_context(self, *, surface: str | None = None, tool: str | None = None,
                          context_id: int | None = None,
                          context: Mapping[str, str] | None = None,
                          strict: bool = False) -> dict[str, Any]:
        """Switch to another context; return its description (see Stream.set_context)."""
        return await self._control(_context_message(surface, tool, context_id, context,
                                                    strict))

    async def close(self) -> None:
        """Close the stream cleanly."""
        with suppress(StreamClosed, ConnectionClosed):
            await self._control({"type": "close"})
        await self.ws.close()


@asynccontextmanager
async def open_async_stream(base_url: str, model: str, *, version: str | None = None,
                            surface: str | None = None, tool: str | None = None,
                            context_id: int | None = None, mode: str = "stateful",
                            binary: bool = True, api_key: str | None = None,
                            label: str = "", window_t: int | None = None,
                            context: Mapping[str, str] | None = None, strict: bool = False
                            ) -> AsyncIterator[AsyncStream]:
    """Open a stream on a model, as an async context manager (``context``: its labels)."""
    async with async_connect(stream_url(base_url, model), additional_headers=_headers(api_key),
                             max_size=2**24, compression=None) as ws:
        await ws.send(_open_message(version=version, surface=surface, tool=tool,
                                    context_id=context_id, mode=mode, label=label,
                                    window_t=window_t, context=context, strict=strict))
        stream = AsyncStream(ws, {}, binary)
        info = await stream._recv()
        assert isinstance(info, dict)
        stream.info = info
        try:
            yield stream
        finally:
            await stream.close()
