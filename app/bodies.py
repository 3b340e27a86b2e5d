"""Reading a request body as it streams in, inflating it and refusing it at the first limit.

A body is bounded while it arrives, never after: its decompressed size (a gzip or deflate
``Content-Encoding``, as tritonclient compresses requests) and, for a JSON body, its
comma count (each JSON value of a tensor but the last is followed by one), so a 61 KiB
gzip of 61 MiB of ``0,`` is refused at the value limit after inflating a few MiB, and
never becomes Python floats. Inflating runs in bounded steps on the event loop, which
yields between them.
"""

from __future__ import annotations

import asyncio
import zlib
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass

from starlette.requests import Request

from app.errors import PayloadTooLargeError
from registry.errors import InvalidError

__all__ = ["BodyLimits", "read_body"]

_STEP = 256 * 1024  # bytes inflated per step, between two yields to the event loop
_GZIP_MAGIC = b"\x1f\x8b"


@dataclass(frozen=True)
class BodyLimits:
    """The limits a body is read under: bytes after decoding, and commas when counted
    (``values``: the value limit the comma count stands for, named in the error)."""

    max_bytes: int
    max_commas: int | None = None
    values: int = 0
    setting: str = "TIPFORCE_MAX_REQUEST_BYTES"  # what sets max_bytes, named in the error


class _Inflater:
    """Undo a gzip or deflate stream in steps of at most ``_STEP`` output bytes."""

    def __init__(self, encoding: str) -> None:
        if encoding not in ("gzip", "deflate"):
            raise InvalidError(f"Content-Encoding {encoding!r} is not supported (gzip, "
                               "deflate)")
        self.encoding = encoding
        self._z = zlib.decompressobj(wbits=31 if encoding == "gzip" else 15)

    def feed(self, data: bytes) -> Iterator[bytes]:
        """Yield the inflated bytes of ``data``, one bounded step at a time."""
        try:
            out = self._z.decompress(data, _STEP)
            while True:
                yield out
                if not self._z.unconsumed_tail:
                    return
                out = self._z.decompress(self._z.unconsumed_tail, _STEP)
        except zlib.error as exc:
            raise InvalidError(f"the {self.encoding} request body is corrupt: {exc}") from exc

    def finish(self) -> None:
        """Refuse a stream that is truncated, or followed by anything (a second member)."""
        if not self._z.eof:
            raise InvalidError(f"the {self.encoding} request body is truncated")
        rest = self._z.unused_data
        if rest[:2] == _GZIP_MAGIC and self.encoding == "gzip":
            raise InvalidError("the gzip request body has several members; send one gzip "
                               "stream")
        if rest:
            raise InvalidError(f"{len(rest)} bytes follow the end of the {self.encoding} "
                               "stream; send the compressed body alone")


async def read_body(request: Request, limits: BodyLimits) -> bytes:
    """Return the request's body, decoded; raise PayloadTooLargeError at the first limit."""
    encoding = request.headers.get("content-encoding")
    inflater = None if encoding in (None, "", "identity") else _Inflater(str(encoding))
    parts: list[bytes] = []
    size = commas = 0
    async for piece in _pieces(request.stream(), inflater):
        size += len(piece)
        if size > limits.max_bytes:
            what = "decompressed request body" if inflater else "request body"
            raise PayloadTooLargeError(f"{what} exceeds the limit of {limits.max_bytes} "
                                       f"bytes ({limits.setting})")
        if limits.max_commas is not None:
            commas += piece.count(b",")
            if commas > limits.max_commas:
                raise PayloadTooLargeError(f"the request holds more than {limits.values} "
                                           "values (TIPFORCE_MAX_INFER_VALUES)")
        parts.append(piece)
    if inflater is not None:
        inflater.finish()
    return b"".join(parts)


async def _pieces(chunks: AsyncIterator[bytes], inflater: _Inflater | None
                  ) -> AsyncIterator[bytes]:
    async for chunk in chunks:
        if inflater is None:
            yield chunk
            continue
        for piece in inflater.feed(chunk):
            yield piece
            await asyncio.sleep(0)  # a bomb inflates in many steps: others run between
