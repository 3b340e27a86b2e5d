"""The service's errors and the one table that maps every error code to an HTTP status.

::

    registry.errors.RegistryError           code                    status
    ├── NotFoundError                       not_found               404
    ├── ConflictError                       conflict                409
    │   └── InvalidTransitionError          invalid_transition      409
    ├── InvalidError                        invalid                 422
    │   └── UploadError (here)              invalid_upload          422
    ├── ArtifactIntegrityError              integrity               500
    ├── ContextModelMismatchError           context_model_mismatch  422
    ├── AuthenticationError                 unauthorized            401
    ├── PermissionDeniedError               forbidden               403
    ├── PayloadTooLargeError (here)         payload_too_large       413
    ├── RateLimitedError (here)             rate_limited            429   retryable
    └── UnavailableError (here)             unavailable             503   retryable

``RegistryError`` derives from the project's root, ``signals.errors.TipforceError``; the two
``retryable`` ones may succeed when sent again later, unchanged.

The gRPC service maps the same codes to gRPC status codes (``GRPC_STATUS_BY_CODE``).
Open Inference Protocol routes (``/v2``) answer ``{"error": "<message>"}``; the
resource routes answer ``{"error": {"code", "message", "details"}}``.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy.exc import InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException

from registry.errors import InvalidError, RegistryError

log = logging.getLogger(__name__)
#: A database that cannot answer now: 503 / UNAVAILABLE, a temporary condition.
DATABASE_ERRORS = (OperationalError, InterfaceError, PoolTimeoutError)


class UploadError(InvalidError):
    """An uploaded trial file breaks the trial format; names the file, column and row."""

    code = "invalid_upload"


class PayloadTooLargeError(RegistryError):
    """The request body, a file or a trial exceeds a configured limit."""

    code = "payload_too_large"


class RateLimitedError(RegistryError):
    """The client sent more requests than the configured rate allows."""

    code = "rate_limited"
    retryable = True


class UnavailableError(RegistryError):
    """A dependency (the database) cannot be reached right now; retry later."""

    code = "unavailable"
    retryable = True


STATUS_BY_CODE: dict[str, int] = {
    "not_found": 404,
    "conflict": 409,
    "invalid_transition": 409,
    "invalid": 422,
    "invalid_upload": 422,
    "integrity": 500,
    "context_model_mismatch": 422,
    "unauthorized": 401,
    "forbidden": 403,
    "payload_too_large": 413,
    "rate_limited": 429,
    "unavailable": 503,
}


#: The same codes as gRPC status names (``grpc.StatusCode[...]``), for the OIP gRPC service
#: (``app/grpc``); kept as names so this module does not import grpc.
GRPC_STATUS_BY_CODE: dict[str, str] = {
    "not_found": "NOT_FOUND",
    "conflict": "ALREADY_EXISTS",
    "invalid_transition": "FAILED_PRECONDITION",
    "invalid": "INVALID_ARGUMENT",
    "invalid_upload": "INVALID_ARGUMENT",
    "integrity": "DATA_LOSS",
    "context_model_mismatch": "INVALID_ARGUMENT",
    "unauthorized": "UNAUTHENTICATED",
    "forbidden": "PERMISSION_DENIED",
    "payload_too_large": "RESOURCE_EXHAUSTED",
    "rate_limited": "RESOURCE_EXHAUSTED",
    "unavailable": "UNAVAILABLE",
}


def grpc_status_for(code: str) -> str:
    """Return the gRPC status name of an error code (INTERNAL for unknown codes)."""
    return GRPC_STATUS_BY_CODE.get(code, "INTERNAL")


class ErrorDetail(BaseModel):
    """What went wrong: a stable code, a message saying what to do, and details."""

    code: str = Field(examples=["not_found"])
    message: str = Field(examples=["no context with id 7"])
    details: dict[str, Any] = Field(default_factory=dict)


class ErrorBody(BaseModel):
    """The error body of the resource routes."""

    error: ErrorDetail


#: Documented on every resource route, so the OpenAPI schema names every status it answers.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorBody, "description": description} for status, description in (
        (400, "Malformed request body"), (401, "Missing or unknown API key"),
        (403, "The API key lacks the needed scope"), (404, "No such resource"),
        (409, "Conflicts with the current state"), (413, "Over a configured size limit"),
        (422, "Invalid request or upload"), (429, "Rate limited; see Retry-After"),
        (503, "The database is unreachable; retry shortly"))}

#: OIP clients expect 400 for every bad request (KServe V2 spec); other codes keep theirs.
OIP_STATUS_OVERRIDES: dict[str, int] = {"invalid": 400, "invalid_upload": 400,
                                        "context_model_mismatch": 400}


def is_oip(request: Request) -> bool:
    """Return whether a request is on the Open Inference Protocol routes."""
    return request.url.path.startswith("/v2")


def status_for(code: str, *, oip: bool = False) -> int:
    """Return the HTTP status of an error code."""
    if oip and code in OIP_STATUS_OVERRIDES:
        return OIP_STATUS_OVERRIDES[code]
    return STATUS_BY_CODE.get(code, 500)


def error_response(request: Request, *, code: str, message: str,
                   details: dict[str, Any] | None = None) -> JSONResponse:
    """Render an error in the shape the route family uses."""
    oip = is_oip(request)
    status = status_for(code, oip=oip)
    body: dict[str, Any] = ({"error": message} if oip else
                            {"error": {"code": code, "message": message,
                                       "details": details or {}}})
    headers = {"WWW-Authenticate": "Bearer"} if status == 401 else {}
    if code == "rate_limited" and details and "retry_after_s" in details:
        headers["Retry-After"] = str(max(1, round(float(details["retry_after_s"]))))
    if status == 413:
        # The rest of the body is not wanted: closing the connection spares the server
        # reading (and parsing) it only to keep the connection alive.
        headers["Connection"] = "close"
    return JSONResponse(body, status_code=status, headers=headers)


async def _registry_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RegistryError)
    if status_for(exc.code) >= 500:
        log.error("%s %s failed: [%s] %s", request.method, request.url.path, exc.code,
                  exc.message)
    return error_response(request, code=exc.code, message=exc.message,
                          details=_jsonable(exc.details))


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    problems = [f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()]
    return error_response(request, code="invalid",
                          message="invalid request: " + "; ".join(problems[:5]),
                          details={"problems": problems})


async def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    code = {401: "unauthorized", 403: "forbidden", 404: "not_found", 405: "invalid",
            413: "payload_too_large", 429: "rate_limited"}.get(exc.status_code, "invalid")
    response = error_response(request, code=code, message=str(exc.detail))
    response.status_code = exc.status_code
    return response


def database_error_response(request: Request, exc: Exception) -> JSONResponse:
    """Answer a database error: an unreachable or locked database is a temporary
    condition, not a server bug (503, also from middleware the handlers do not cover)."""
    log.warning("database error on %s %s: %s", request.method, request.url.path,
                type(exc).__name__)
    return error_response(request, code="unavailable",
                          message="the database is unreachable or busy; retry shortly")


async def _database_error(request: Request, exc: Exception) -> JSONResponse:
    return database_error_response(request, exc)


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    # A bug of ours: Starlette re-raises it after this answer, so the server logs the
    # traceback once; the client gets the route family's shape and no internals.
    body: dict[str, Any] = ({"error": "internal error; see the server log"} if is_oip(request)
                            else {"error": {"code": "internal", "details": {},
                                            "message": "internal error; see the server log"}})
    return JSONResponse(body, status_code=500)


def install_error_handlers(app: FastAPI) -> None:
    """Attach the one mapping from typed errors to responses."""
    app.add_exception_handler(Exception, _unexpected)
    app.add_exception_handler(RegistryError, _registry_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(OperationalError, _database_error)
    app.add_exception_handler(InterfaceError, _database_error)
    app.add_exception_handler(PoolTimeoutError, _database_error)


def _jsonable(details: dict[str, Any]) -> dict[str, Any]:
    import json

    out: dict[str, Any] = json.loads(json.dumps(details, default=str))
    return out
