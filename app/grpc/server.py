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

import logging
import math
import time
from collections.abc import Awaitable, Callable
from contextvars import ContextVar
from typing import Any

import grpc
from starlette.concurrency import run_in_threadpool
from tritonclient.grpc import service_pb2 as pb
from tritonclient.grpc import service_pb2_grpc as pb_grpc

from app.budgets import Client
from app.deps import admit, identify
from app.errors import RateLimitedError
from app.grpc.calls import address_of, credentials_of, rpc, token_of
from app.grpc.messages import (
    index_message,
    infer_response,
    parameters_of,
    statistics_message,
    window_of,
)
from app.metrics import GRPC_REQUESTS
from app.serving import oip as core
from app.serving.dataplane import Call, DataPlane
from app.serving.infer import ContextChoice
from app.serving.triton import config_message, model_config, repository_index
from app.state import Services
from registry.services import Scope

log = logging.getLogger(__name__)


#: The client the current call was charged to (each gRPC call runs in its own task).
_CLIENT: ContextVar[Client | None] = ContextVar("tipforce_grpc_client", default=None)


class InferenceServicer(pb_grpc.GRPCInferenceServiceServicer):  # type: ignore[misc]
    """The OIP gRPC methods this server offers; the others answer a clean UNIMPLEMENTED."""

    def __init__(self, services: Services, plane: DataPlane) -> None:
        self.services, self.plane = services, plane

    async def charge(self, context: grpc.aio.ServicerContext, *, hold: bool = False
                     ) -> Client | None:
        """Charge the call to its client (verified key, else address), as REST charges:
        one budget per client over REST, gRPC and streams (raise RateLimitedError); with
        ``hold``, count it in flight too and return the client to release."""
        client = await identify(self.services, token_of(context), address_of(context))
        _CLIENT.set(client)
        self.services.budgets.charge(client)
        if not hold:
            return None
        self.services.budgets.in_flight.acquire(client)
        return client

    async def _authorise(self, context: grpc.aio.ServicerContext, scope: Scope) -> None:
        await admit(self.services, _CLIENT.get(),
                    credentials_of(context.invocation_metadata()), scope)

    @rpc
    async def ServerLive(self, request: pb.ServerLiveRequest,
                         context: grpc.aio.ServicerContext) -> pb.ServerLiveResponse:
        """Live as long as the process serves."""
        return pb.ServerLiveResponse(live=True)

    @rpc
    async def ServerReady(self, request: pb.ServerReadyRequest,
                          context: grpc.aio.ServicerContext) -> pb.ServerReadyResponse:
        """Ready when the database answers and is migrated (as ``/v2/health/ready``)."""
        ok = await run_in_threadpool(core.database_ready, self.plane)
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
        meta = await run_in_threadpool(core.model_metadata, self.plane, request.name,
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
        """Load the version if needed and say whether it can serve (unknown: not ready)."""
        await self._authorise(context, "read")
        _, ok = await run_in_threadpool(self.plane.ready, request.name,
                                        request.version or None)
        return pb.ModelReadyResponse(ready=ok)

    @rpc
    async def ModelConfig(self, request: pb.ModelConfigRequest,
                          context: grpc.aio.ServicerContext) -> pb.ModelConfigResponse:
        """The version's model configuration (Triton's), as ``GET .../config``."""
        await self._authorise(context, "read")
        version = await run_in_threadpool(self.plane.version, request.name,
                                          request.version or None)
        return pb.ModelConfigResponse(config=config_message(model_config(version)))

    @rpc
    async def RepositoryIndex(self, request: pb.RepositoryIndexRequest,
                              context: grpc.aio.ServicerContext
                              ) -> pb.RepositoryIndexResponse:
        """Every version of every model with its state (``ready``: only those that serve)."""
        await self._authorise(context, "read")
        entries = await run_in_threadpool(
            lambda: repository_index(self.plane.registry, ready_only=request.ready))
        return index_message(entries)

    @rpc
    async def ModelStatistics(self, request: pb.ModelStatisticsRequest,
                              context: grpc.aio.ServicerContext
                              ) -> pb.ModelStatisticsResponse:
        """Counts and durations per model version (all models when the name is empty)."""
        await self._authorise(context, "read")
        docs = await run_in_threadpool(self.plane.statistics, request.name or None,
                                       request.version or None)
        return statistics_message(docs)

    @rpc
    async def ModelInfer(self, request: pb.ModelInferRequest,
                         context: grpc.aio.ServicerContext) -> pb.ModelInferResponse:
        """Force at the last sample of each window, under the context ``parameters`` choose."""
        await self._authorise(context, "read")
        name, ref = request.model_name, request.model_version or None
        with self.plane.counting(name) as call:  # every failure below, counted once
            choice = core.choose_context(parameters_of(request.parameters))
            size = math.prod(request.inputs[0].shape) if len(request.inputs) == 1 else 0
            if self.plane.is_warm(name, ref, size, choice):
                return self._infer(request, call, ref, choice)
            return await run_in_threadpool(self._infer, request, call, ref, choice)

    def _infer(self, request: pb.ModelInferRequest, call: Call, ref: str | None,
               choice: ContextChoice) -> pb.ModelInferResponse:
        """Read the request with its version's schema, run it and encode the answer."""
        version = call.version = self.plane.version(call.name, ref)
        x = window_of(request, version)
        names = core.output_names(version, [o.name for o in request.outputs])
        read_s = time.perf_counter() - call.start
        out = self.plane.infer(call, ref, x, choice)
        response = infer_response(request, out, names)
        self.plane.answered(call, len(x), read_s=read_s, infer_s=out.infer_s)
        return response


def _unimplemented(method: str) -> Callable[..., Awaitable[Any]]:
    """Return a handler that answers UNIMPLEMENTED, counted, without a traceback."""

    async def handler(self: InferenceServicer, request: Any,
                      context: grpc.aio.ServicerContext) -> Any:
        try:
            await self.charge(context)  # under the same budget as every other call
        except RateLimitedError as exc:
            GRPC_REQUESTS.labels(method, "RESOURCE_EXHAUSTED").inc()
            await context.abort(grpc.StatusCode.RESOURCE_EXHAUSTED, exc.message)
        GRPC_REQUESTS.labels(method, "UNIMPLEMENTED").inc()
        await context.abort(grpc.StatusCode.UNIMPLEMENTED,
                            f"{method} is not offered by this server (tipforce serves "
                            f"{', '.join(OFFERED)}); models are loaded from the registry, "
                            "not from a repository on disk")

    handler.__name__ = handler.__qualname__ = method
    return handler


OFFERED = ("ServerLive", "ServerReady", "ServerMetadata", "ModelMetadata", "ModelReady",
           "ModelConfig", "RepositoryIndex", "ModelStatistics", "ModelInfer")
# The base class's stubs raise NotImplementedError, which grpc logs as an error with a
# traceback and answers as UNKNOWN: every method not offered gets a clean answer instead.
for _method in dir(pb_grpc.GRPCInferenceServiceServicer):
    if _method[0].isupper() and _method not in OFFERED:
        setattr(InferenceServicer, _method, _unimplemented(_method))


class GrpcServer:
    """The gRPC server of one process: started and stopped with the HTTP app's lifespan."""

    def __init__(self, services: Services, *, host: str, port: int,
                 plane: DataPlane | None = None) -> None:
        self.services, self.host, self.port = services, host, port
        self.plane = plane = plane or services.dataplane
        limit = services.settings.max_request_bytes
        # The body limit of REST holds for gRPC messages too (RESOURCE_EXHAUSTED above it).
        self._server = grpc.aio.server(options=[("grpc.max_receive_message_length", limit),
                                                ("grpc.max_send_message_length", limit)])
        pb_grpc.add_GRPCInferenceServiceServicer_to_server(InferenceServicer(services, plane),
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
