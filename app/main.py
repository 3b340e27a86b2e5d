"""The FastAPI application factory: ``create_app(settings)``."""

from __future__ import annotations

import gc
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.responses import Response
from fastapi_offline import FastAPIOffline

from app.dashboard import routes as dashboard
from app.deps import ReadAccess
from app.errors import ERROR_RESPONSES, install_error_handlers
from app.limits import BodyLimitMiddleware, ClientGate
from app.metrics import MetricsMiddleware, render
from app.routes import adaptations, contexts, models, oip, triton
from app.settings import Settings
from app.state import Services
from app.streaming import routes as streaming
from app.streaming.coalesce import MarkTraffic
from app.streaming.cpu_latency import cpu_latency
from app.streaming.hub import StreamHub
from registry.services import Database

log = logging.getLogger(__name__)

DESCRIPTION = """\
Tip-force estimation for a deformable swab tool on a UR5e, with a bank of FiLM contexts.

* **Inference** follows the Open Inference Protocol (KServe V2): `POST /v2/models/{name}/infer`
  with a `window` input `[B, T, F]` in raw units (F: the version's channels, 24 for the
  swab); request `parameters` choose the context by the version's context labels
  (`surface` + `tool` for the swab), or `context_id`; outputs `force_adc` and `force_n`
  for the swab, one output named after the label for other signal schemas
  (`GET /v2/models/{name}` lists them with their units).
* **Adaptation**: `POST /adaptations` with K support trials and the context (`context`:
  `label=value,...`, or `surface` and `tool`) → 202 and a durable job.
* **Auth**: `Authorization: Bearer tfk_…` API keys with scopes read < write < admin; writes
  always need a key, reads only when `TIPFORCE_READ_REQUIRES_KEY=true`.

All accuracy figures of this project are measured on **simulated** data.
"""


def create_app(settings: Settings | None = None, *, db: Database | None = None,
               start_jobs: bool = True) -> FastAPI:
    """Build the application; the database and job executor start with its lifespan."""
    settings = settings or Settings()
    services = Services.build(settings, db=db)

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        with cpu_latency(settings.stream.cpu_latency_us):
            async with _serving():
                yield

    @asynccontextmanager
    async def _serving() -> AsyncIterator[None]:
        if start_jobs:
            services.jobs.start()
        # One data plane, built with the services, for every front end: the stream hub
        # (made here, in the serving process) and the gRPC server get it on construction.
        if getattr(app.state, "streams", None) is None:
            app.state.streams = StreamHub(services, settings.stream, plane=services.dataplane)
        grpc_server = None
        if settings.grpc_port:  # imported only when on: grpc is not needed otherwise
            from app.grpc.server import GrpcServer

            grpc_server = GrpcServer(services, host=settings.grpc_host, port=settings.grpc_port,
                                     plane=services.dataplane)
            await grpc_server.start()
        app.state.grpc = grpc_server
        gc.freeze()  # start-up objects live for good; see app/streaming/hub.py _freeze_heap
        try:
            yield
        finally:
            if grpc_server is not None:
                await grpc_server.stop()
            if start_jobs:
                services.jobs.stop()

    # Swagger UI (/docs) and ReDoc (/redoc) from the assets fastapi-offline ships, not a CDN:
    # the docs render on a network without internet access.
    app = FastAPIOffline(title="tipforce", version=_version(), description=DESCRIPTION,
                         lifespan=lifespan, static_url="/docs-assets")
    app.state.services = services
    install_error_handlers(app)
    app.include_router(triton.router)  # first: /v2/models/stats before /v2/models/{name}
    app.include_router(oip.router)
    for module in (models, contexts, adaptations):
        app.include_router(module.router, responses=ERROR_RESPONSES)
    app.include_router(streaming.router)
    app.include_router(dashboard.router)

    _document_manual_bodies(app)

    @app.get("/metrics", include_in_schema=False)
    def metrics(_: ReadAccess) -> Response:  # behind a key when reads need one
        body, content_type = render()
        return Response(body, media_type=content_type)

    app.add_middleware(ClientGate)  # budgets (Services.budgets), and keys before bodies
    if settings.cors_origins:  # outside the gate: its refusals carry the CORS headers too
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins,
                           allow_methods=["GET", "POST", "PUT", "DELETE"],
                           allow_headers=["Authorization", "Content-Type"])
    app.add_middleware(BodyLimitMiddleware, limit=settings.max_request_bytes)
    app.add_middleware(MetricsMiddleware)
    app.add_middleware(MarkTraffic)  # HTTP keeps stream read coalescing off while it runs
    return app


def _document_manual_bodies(app: FastAPI) -> None:
    """Add the bodies that routes parse by hand (OIP infer) to the OpenAPI components."""
    from fastapi.openapi.utils import get_openapi

    from app.schemas.oip import InferenceRequest

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            doc = get_openapi(title=app.title, version=app.version,
                              description=app.description, routes=app.routes)
            schema = InferenceRequest.model_json_schema(
                ref_template="#/components/schemas/{model}")
            components = doc.setdefault("components", {}).setdefault("schemas", {})
            components.update(schema.pop("$defs", {}))
            components["InferenceRequest"] = schema
            app.openapi_schema = doc
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tipforce")
    except PackageNotFoundError:
        return "0+unknown"
