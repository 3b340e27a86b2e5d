"""OIP gRPC: ``inference.GRPCInferenceService`` on its own port, in the HTTP server's loop.

The messages and the servicer base are the generated stubs that ``tritonclient[grpc]``
ships (``tritonclient.grpc.service_pb2``), so the wire format is the one KServe's and
Triton's clients speak, not a hand-copied proto. Every rule (context parameters, window
checks, limits, metrics, auth) is the REST route's: both call ``app.serving.oip`` and
``app.deps``; errors map to gRPC status codes through ``app.errors.GRPC_STATUS_BY_CODE``.

The server runs on the same asyncio loop as uvicorn (started in the app's lifespan):
small warm requests run inline, others in the same thread pool the REST routes use.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import math
import time
from collections.abc import Awaitable, Callable, Mapping
from typing import Any, TypeVar

import grpc
from fastapi.security import HTTPAuthorizationCredentials
from sqlalchemy.exc import InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeoutError
from starlette.concurrency import run_in_threadpool
from tritonclient.grpc import service_pb2 as pb
from tritonclient.grpc import service_pb2_grpc as pb_grpc

from app.deps import authorise_async
from app.errors import RateLimitedError, grpc_status_for
from app.limits import RateLimitMiddleware
from app.metrics import GRPC_LATENCY, GRPC_REQUESTS
from app.schemas.oip import INPUT_NAME
from app.serving import oip as core
from app.serving.infer import F32, ContextChoice, InferOutcome
from app.state import Services
from app.streaming.coalesce import TRAFFIC
from registry.errors import AuthenticationError, InvalidError, RegistryError
from registry.services import ModelVersion, Scope

log = logging.getLogger(__name__)
Req = TypeVar("Req")
Resp = TypeVar("Resp")
Handler = Callable[[Any, Req, grpc.aio.ServicerContext], Awaitable[Resp]]
_DATABASE_ERRORS = (OperationalError, InterfaceError, PoolTimeoutError)


def rpc(fn: Handler[Req, Resp]) -> Handler[Req, Resp]:
    """Count and time a call, and turn typed errors into gRPC status codes (one place)."""
    method = fn.__name__

    @functools.wraps(fn)
    async def wrapper(self: Any, request: Req, context: grpc.aio.ServicerContext) -> Resp:
        start = time.perf_counter()
        code = "OK"
        try:
            with TRAFFIC.serving():  # no stream read coalescing while a call runs
                self.check_rate(context)
                return await fn(self, request, context)
        except RegistryError as exc:
            code = grpc_status_for(exc.code)
            if code == "INTERNAL":
                log.error("gRPC %s failed: [%s] %s", method, exc.code, exc.message)
            await context.abort(grpc.StatusCode[code], exc.message)
            raise  # abort raises; this line only satisfies the type checker
        except _DATABASE_ERRORS as exc:
            code = "UNAVAILABLE"
            log.warning("database error on gRPC %s: %s", method, type(exc).__name__)
            await context.abort(grpc.StatusCode.UNAVAILABLE,
                                "the database is unreachable or busy; retry shortly")
            raise
        finally:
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


def client_of(context: grpc.aio.ServicerContext) -> str:
    """Return the rate-limit identity of a call, derived as the REST limiter derives it."""
    for key, value in context.invocation_metadata() or ():
        if key.lower() == "authorization":
            raw = value if isinstance(value, bytes) else str(value).encode()
            return "k:" + hashlib.sha256(raw).hexdigest()[:16]
    peer = str(context.peer() or "unknown")  # "ipv4:127.0.0.1:53412"
    return "a:" + peer.rsplit(":", 1)[0]


async def _no_app(scope: Any, receive: Any, send: Any) -> None:
    raise RuntimeError("the gRPC server uses only the rate limiter's buckets")


def parameters_of(params: Mapping[str, pb.InferParameter]) -> dict[str, Any]:
    """Return a request's ``parameters`` map as plain values (as the JSON route sees them)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        which = value.WhichOneof("parameter_choice")
        if which is not None:
            out[key] = getattr(value, which)
    return out


def _parameter(value: str | int | bool | float) -> pb.InferParameter:
    if isinstance(value, bool):
        return pb.InferParameter(bool_param=value)
    if isinstance(value, int):
        return pb.InferParameter(int64_param=value)
    if isinstance(value, float):
        return pb.InferParameter(double_param=value)
    return pb.InferParameter(string_param=value)


def window_of(request: pb.ModelInferRequest, version: ModelVersion) -> F32:
    """Return the window from ``raw_input_contents`` or the typed ``contents``."""
    if len(request.inputs) != 1:
        raise InvalidError(f"the model takes one input ({INPUT_NAME!r} [B, T, "
                           f"{len(version.features)}]), got {len(request.inputs)}")
    tensor = request.inputs[0]
    shape = list(tensor.shape)
    if request.raw_input_contents:
        if len(request.raw_input_contents) != 1:
            raise InvalidError(f"raw_input_contents has {len(request.raw_input_contents)} "
                               "entries for 1 input")
        return core.window_from_bytes(tensor.name, shape, tensor.datatype,
                                      request.raw_input_contents[0], version)
    if tensor.datatype not in core.ITEM_BYTES:
        raise InvalidError(f"input {tensor.name!r} has datatype {tensor.datatype!r}; send "
                           "FP32 (FP64 is converted)")
    contents = (tensor.contents.fp32_contents if tensor.datatype == "FP32"
                else tensor.contents.fp64_contents)
    return core.window_from_values(tensor.name, shape, contents, version)


def infer_response(request: pb.ModelInferRequest, out: InferOutcome,
                   names: list[str]) -> pb.ModelInferResponse:
    """Encode an outcome with raw little-endian outputs (as Triton answers)."""
    values = core.outcome_values(out)
    response = pb.ModelInferResponse(model_name=out.version.name,
                                     model_version=str(out.version.version), id=request.id)
    for key, value in core.outcome_parameters(out).items():
        response.parameters[key].CopyFrom(_parameter(value))
    for n in names:
        response.outputs.add(name=n, datatype="FP32", shape=[len(values[n])])
        response.raw_output_contents.append(values[n].astype("<f4").tobytes())
    return response


class InferenceServicer(pb_grpc.GRPCInferenceServiceServicer):  # type: ignore[misc]
    """The OIP gRPC methods this server offers (the others answer UNIMPLEMENTED)."""

    def __init__(self, services: Services) -> None:
        self.services = services
        settings = services.settings
        # The REST limiter's token buckets, with the same rate and burst per client (a
        # separate instance: a key's budget is per protocol). Its ASGI side is unused.
        self._limiter = RateLimitMiddleware(_no_app, rate_per_s=settings.rate_limit_per_s,
                                            burst=settings.rate_limit_burst)

    def check_rate(self, context: grpc.aio.ServicerContext) -> None:
        """Raise RateLimitedError when the caller (its key, else its address) is over the rate."""
        if self._limiter.rate <= 0:
            return
        wait = self._limiter._take(client_of(context))
        if wait > 0:
            raise RateLimitedError(f"too many requests; retry in {wait:.2f} s "
                                   "(TIPFORCE_RATE_LIMIT_PER_S)", retry_after_s=wait)

    async def _authorise(self, context: grpc.aio.ServicerContext, scope: Scope) -> None:
        await authorise_async(self.services, credentials_of(context.invocation_metadata()),
                              scope)

    @rpc
    async def ServerLive(self, request: pb.ServerLiveRequest,
                         context: grpc.aio.ServicerContext) -> pb.ServerLiveResponse:
        """Live as long as the process serves."""
        return pb.ServerLiveResponse(live=True)

    @rpc
    async def ServerReady(self, request: pb.ServerReadyRequest,
                          context: grpc.aio.ServicerContext) -> pb.ServerReadyResponse:
        """Ready when the database answers and is migrated (as ``/v2/health/ready``)."""
        ok = await run_in_threadpool(core.database_ready, self.services)
        return pb.ServerReadyResponse(ready=ok)

    @rpc
    async def ServerMetadata(self, request: pb.ServerMetadataRequest,
                             context: grpc.aio.ServicerContext) -> pb.ServerMetadataResponse:
        """Name, version and extensions."""
        return pb.ServerMetadataResponse(name=core.SERVER_NAME, version=core.server_version(),
                                         extensions=core.EXTENSIONS)

    @rpc
    async def ModelMetadata(self, request: pb.ModelMetadataRequest,
                            context: grpc.aio.ServicerContext) -> pb.ModelMetadataResponse:
        """The model's input and outputs (``name@alias`` or version number/alias)."""
        await self._authorise(context, "read")
        meta = await run_in_threadpool(core.model_metadata, self.services, request.name,
                                       request.version or None)
        tensors = pb.ModelMetadataResponse.TensorMetadata
        return pb.ModelMetadataResponse(
            name=meta.name, versions=meta.versions, platform=meta.platform,
            inputs=[tensors(name=t.name, datatype=t.datatype, shape=t.shape)
                    for t in meta.inputs],
            outputs=[tensors(name=t.name, datatype=t.datatype, shape=t.shape)
                     for t in meta.outputs])

    @rpc
    async def ModelReady(self, request: pb.ModelReadyRequest,
                         context: grpc.aio.ServicerContext) -> pb.ModelReadyResponse:
        """Load the version if needed and say whether it can serve."""
        await self._authorise(context, "read")
        _, ok = await run_in_threadpool(core.model_ready, self.services, request.name,
                                        request.version or None)
        return pb.ModelReadyResponse(ready=ok)

    @rpc
    async def ModelInfer(self, request: pb.ModelInferRequest,
                         context: grpc.aio.ServicerContext) -> pb.ModelInferResponse:
        """Force at the last sample of each window, under the context ``parameters`` choose."""
        await self._authorise(context, "read")
        name, ref = request.model_name, request.model_version or None
        try:
            choice = core.choose_context(parameters_of(request.parameters))
        except RegistryError as exc:
            core.count_failure(name, exc)
            raise
        size = math.prod(request.inputs[0].shape) if len(request.inputs) == 1 else 0
        if core.can_run_inline(self.services, name, ref, size, choice):
            return self._infer(request, name, ref, choice)
        return await run_in_threadpool(self._infer, request, name, ref, choice)

    def _infer(self, request: pb.ModelInferRequest, name: str, ref: str | None,
               choice: ContextChoice) -> pb.ModelInferResponse:
        """Read the request with its version's schema, run it and encode the answer."""
        try:
            version = self.services.inference.version(name, ref)
            x = window_of(request, version)
            names = core.output_names(version, [o.name for o in request.outputs])
        except RegistryError as exc:
            core.count_failure(name, exc)
            raise
        out = core.run(self.services, name, ref, x, choice, version)
        return infer_response(request, out, names)


class GrpcServer:
    """The gRPC server of one process: started and stopped with the HTTP app's lifespan."""

    def __init__(self, services: Services, *, host: str, port: int) -> None:
        self.services, self.host, self.port = services, host, port
        limit = services.settings.max_request_bytes
        # The body limit of REST holds for gRPC messages too (RESOURCE_EXHAUSTED above it).
        self._server = grpc.aio.server(options=[("grpc.max_receive_message_length", limit),
                                                ("grpc.max_send_message_length", limit)])
        pb_grpc.add_GRPCInferenceServiceServicer_to_server(InferenceServicer(services),
                                                           self._server)

    async def start(self) -> int:
        """Bind and start; return the bound port (useful when ``port`` is 0 in tests)."""
        address = f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"
        try:
            bound = self._server.add_insecure_port(address)
        except RuntimeError as exc:
            raise RuntimeError(f"gRPC could not listen on {address} (port in use?)") from exc
        await self._server.start()
        self.port = int(bound)
        log.info("OIP gRPC serving on %s:%d", self.host, bound)
        return self.port

    async def stop(self, grace_s: float = 2.0) -> None:
        """Stop taking calls; let running ones finish for ``grace_s``."""
        await self._server.stop(grace_s)
