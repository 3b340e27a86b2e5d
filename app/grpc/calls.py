"""What every OIP gRPC call goes through: typed errors → status codes, metrics, its key.

``rpc`` is the one place a handler's errors become gRPC status codes (through
``app.errors.GRPC_STATUS_BY_CODE``) and its count and latency are recorded;
``credentials_of`` and ``address_of`` read the caller's key and address the way the REST
routes see them.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

import grpc
from fastapi.security import HTTPAuthorizationCredentials

from app.budgets import Client
from app.deps import bearer_token
from app.errors import DATABASE_ERRORS, grpc_status_for
from app.metrics import GRPC_LATENCY, GRPC_REQUESTS
from app.streaming.coalesce import TRAFFIC
from registry.errors import AuthenticationError, RegistryError

log = logging.getLogger("app.grpc.server")  # the name the server logged under before the split
Req = TypeVar("Req")
Resp = TypeVar("Resp")
Handler = Callable[[Any, Req, grpc.aio.ServicerContext], Awaitable[Resp]]


def rpc(fn: Handler[Req, Resp]) -> Handler[Req, Resp]:
    """Count and time a call, and turn typed errors into gRPC status codes (one place)."""
    method = fn.__name__

    @functools.wraps(fn)
    async def wrapper(self: Any, request: Req, context: grpc.aio.ServicerContext) -> Resp:
        start = time.perf_counter()
        code = "OK"
        held: Client | None = None
        try:
            with TRAFFIC.serving():  # no stream read coalescing while a call runs
                held = await self.charge(context, hold=True)
                return await fn(self, request, context)
        except RegistryError as exc:
            code = grpc_status_for(exc.code)
            if code == "INTERNAL":
                log.error("gRPC %s failed: [%s] %s", method, exc.code, exc.message)
            await context.abort(grpc.StatusCode[code], exc.message)
            raise  # abort raises; this line only satisfies the type checker
        except DATABASE_ERRORS as exc:
            code = "UNAVAILABLE"
            log.warning("database error on gRPC %s: %s", method, type(exc).__name__)
            await context.abort(grpc.StatusCode.UNAVAILABLE,
                                "the database is unreachable or busy; retry shortly")
            raise
        except grpc.aio.AbortError:
            raise
        except Exception:
            # A bug of ours: its text stays in the server log, the client gets no internals.
            code = "INTERNAL"
            log.exception("gRPC %s failed", method)
            await context.abort(grpc.StatusCode.INTERNAL, "internal error; see the server log")
            raise
        finally:
            if held is not None:
                self.services.budgets.in_flight.release(held)
            GRPC_REQUESTS.labels(method, code).inc()
            GRPC_LATENCY.labels(method).observe(time.perf_counter() - start)

    return wrapper


def credentials_of(metadata: Any) -> HTTPAuthorizationCredentials | None:
    """Return the bearer key in the call's ``authorization`` metadata, if any."""
    for key, value in metadata or ():
        if key.lower() != "authorization":
            continue
        text = value.decode() if isinstance(value, bytes) else str(value)
        scheme, _, token = text.strip().partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            raise AuthenticationError("the authorization metadata must be "
                                      "'Bearer tfk_…'")
        return HTTPAuthorizationCredentials(scheme="Bearer", credentials=token.strip())
    return None


def address_of(context: grpc.aio.ServicerContext) -> str:
    """Return the peer's address as REST sees it (``ipv4:127.0.0.1:53412`` → ``127.0.0.1``)."""
    peer = str(context.peer() or "unknown")
    _, _, rest = peer.partition(":")  # "ipv4:" / "ipv6:" / "unix:"
    host = rest.rsplit(":", 1)[0] if rest.count(":") and not rest.endswith("]") else rest
    return host.strip("[]") or peer


def token_of(context: grpc.aio.ServicerContext) -> str | None:
    for key, value in context.invocation_metadata() or ():
        if key.lower() == "authorization":
            return bearer_token(value.decode() if isinstance(value, bytes) else str(value))
    return None
