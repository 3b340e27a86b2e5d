"""Request-body size, per-client budgets and keys before bodies, as ASGI middleware."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import TYPE_CHECKING

from fastapi import FastAPI, Request
from fastapi.routing import APIRoute
from fastapi.security import HTTPAuthorizationCredentials
from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.routing import BaseRoute, Match
from starlette.types import ASGIApp, Message, Receive, Send
from starlette.types import Scope as ASGIScope

from app.deps import CLIENT_STATE, admit, bearer_token, identify, needed_scope
from app.errors import DATABASE_ERRORS, database_error_response, error_response
from registry.errors import RegistryError
from registry.services import Scope

if TYPE_CHECKING:
    from app.state import Services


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
        (b"connection", b"close"), *(headers or [])]})  # the unread body is not wanted
    await send({"type": "http.response.body", "body": body})


class _BodyTooLarge(HTTPException):
    """Raised from ``receive``: FastAPI passes an HTTPException out of its body reading
    (any other exception there becomes a 400), so the error handlers answer 413."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body exceeds the limit of {limit} bytes "
                              "(TIPFORCE_MAX_REQUEST_BYTES)")


class BodyLimitMiddleware:
    """Refuse bodies over ``limit`` bytes: by Content-Length up front, else while reading."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: ASGIScope, receive: Receive, send: Send) -> None:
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
                    raise _BodyTooLarge(self.limit)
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


#: Methods whose requests carry a body worth refusing before it is read.
_BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
_SEEN_PATHS = 4096  # (method, path) pairs whose route scope is remembered


class ClientGate:
    """Charge each request to its client's budget; refuse one that lacks the key its route
    needs before its body is read (FastAPI reads a form before running dependencies).

    The client is the verified key, else the peer address (``app.deps.identify``); the
    route's scope is what its dependencies check (``app.deps.needed_scope``), looked up
    for requests with a body only. The identified client is left in the scope's state
    (``CLIENT_STATE``), so the route's own check costs no second key look-up.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        self._scoped: list[tuple[BaseRoute, Scope]] | None = None
        self._seen: dict[tuple[str, str], Scope | None] = {}  # (method, path) → its scope

    def _needed(self, fastapi: FastAPI, scope: ASGIScope) -> Scope | None:
        if self._scoped is None:  # built on first use: every route is added by then
            self._scoped = [(r, s) for r in _leaves(fastapi.router.routes)
                            if isinstance(r, APIRoute) and (r.methods or set()) & _BODY_METHODS
                            and (s := needed_scope(r.dependant)) is not None]
        seen = (scope["method"], scope["path"])
        if seen in self._seen:
            return self._seen[seen]
        needed = next((s for r, s in self._scoped if r.matches(scope)[0] is Match.FULL), None)
        if len(self._seen) >= _SEEN_PATHS:  # paths name models: bound what clients can add
            self._seen.clear()
        self._seen[seen] = needed
        return needed

    async def __call__(self, scope: ASGIScope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        fastapi: FastAPI = scope["app"]
        services: Services = fastapi.state.services
        token = bearer_token(Headers(scope=scope).get("authorization"))
        peer = scope.get("client")
        client = await identify(services, token, peer[0] if peer else "unknown")
        try:
            services.budgets.charge(client)
            needed = self._needed(fastapi, scope) if scope["method"] in _BODY_METHODS else None
            if needed is not None:
                credentials = (HTTPAuthorizationCredentials(scheme="Bearer", credentials=token)
                               if token else None)
                await admit(services, client, credentials, needed)
            services.budgets.in_flight.acquire(client)
        except (RegistryError, *DATABASE_ERRORS) as exc:
            # Middleware runs outside the app's exception handlers: map the errors here.
            response = (error_response(Request(scope), code=exc.code, message=exc.message,
                                       details=exc.details)
                        if isinstance(exc, RegistryError)
                        else database_error_response(Request(scope), exc))
            if scope["method"] in _BODY_METHODS:  # its body stays unread: close after this
                response.headers["Connection"] = "close"
            await response(scope, receive, send)
            return
        scope.setdefault("state", {})[CLIENT_STATE] = client
        try:
            await self.app(scope, receive, send)
        finally:
            services.budgets.in_flight.release(client)


def _leaves(routes: list[BaseRoute]) -> Iterator[BaseRoute]:
    """Yield the routes of the app and of its included routers (which keep their own)."""
    for route in routes:
        inner = getattr(route, "original_router", None)
        yield from _leaves(inner.routes) if inner is not None else (route,)
