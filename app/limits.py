"""Request-body size and request-rate limits as ASGI middleware (settings give the numbers)."""

from __future__ import annotations

import hashlib
import json
import threading
import time

from starlette.types import ASGIApp, Message, Receive, Scope, Send


def _too_large(path: str, limit: int) -> tuple[int, bytes]:
    message = f"request body exceeds the limit of {limit} bytes (TIPFORCE_MAX_REQUEST_BYTES)"
    return 413, _body(path, "payload_too_large", message)


def _body(path: str, code: str, message: str) -> bytes:
    doc: object = ({"error": message} if path.startswith("/v2") else
                   {"error": {"code": code, "message": message, "details": {}}})
    return json.dumps(doc).encode()


async def _answer(send: Send, status: int, body: bytes,
                  headers: list[tuple[bytes, bytes]] | None = None) -> None:
    await send({"type": "http.response.start", "status": status, "headers": [
        (b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
        *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


class _BodyTooLarge(Exception):
    pass


class BodyLimitMiddleware:
    """Refuse bodies over ``limit`` bytes: by Content-Length up front, else while reading."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        for name, value in scope.get("headers", []):
            if name == b"content-length" and value.isdigit() and int(value) > self.limit:
                await _answer(send, *_too_large(path, self.limit))
                return
        seen = 0
        started = False

        async def limited() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _BodyTooLarge
            return message

        async def tracking(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited, tracking)
        except _BodyTooLarge:
            if not started:
                await _answer(send, *_too_large(path, self.limit))


class RateLimitMiddleware:
    """A token bucket per client (its API key, or its address when anonymous)."""

    def __init__(self, app: ASGIApp, rate_per_s: float, burst: int) -> None:
        self.app, self.rate, self.burst = app, rate_per_s, float(burst)
        self._buckets: dict[str, tuple[float, float]] = {}
        self._lock = threading.Lock()

    def _client(self, scope: Scope) -> str:
        for name, value in scope.get("headers", []):
            if name == b"authorization":
                return "k:" + hashlib.sha256(value).hexdigest()[:16]
        client = scope.get("client")
        return "a:" + (client[0] if client else "unknown")

    def _take(self, client: str) -> float:
        """Take a token; return 0 when allowed, else the seconds until one is free."""
        now = time.monotonic()
        with self._lock:
            tokens, last = self._buckets.get(client, (self.burst, now))
            tokens = min(self.burst, tokens + (now - last) * self.rate)
            if tokens >= 1:
                self._buckets[client] = (tokens - 1, now)
                return 0.0
            self._buckets[client] = (tokens, now)
            if len(self._buckets) > 100_000:  # bound memory under address scans
                self._buckets.clear()
            return (1 - tokens) / self.rate

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self.rate <= 0:
            await self.app(scope, receive, send)
            return
        wait = self._take(self._client(scope))
        if wait > 0:
            path = scope.get("path", "")
            body = _body(path, "rate_limited", f"too many requests; retry in {wait:.2f} s "
                         "(TIPFORCE_RATE_LIMIT_PER_S)")
            await _answer(send, 429, body, [(b"retry-after", str(max(1, round(wait))).encode())])
            return
        await self.app(scope, receive, send)
