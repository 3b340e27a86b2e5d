"""Open Inference Protocol (KServe V2 REST): health, metadata, readiness and inference."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from fastapi import APIRouter, Request, Response
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from app.deps import ReadAccess, ServicesDep
from app.metrics import INFER, INFER_COMPUTE, INFER_FAILURES
from app.schemas.oip import (
    INPUT_ALIASES,
    INPUT_NAME,
    OUTPUTS,
    InferenceRequest,
    InferenceResponse,
    ModelMetadataResponse,
    OipError,
    ReadyResponse,
    ResponseOutput,
    ServerMetadata,
    TensorMetadata,
)
from app.serving.infer import ContextChoice
from app.state import Services
from registry import migrate
from registry.errors import InvalidError, RegistryError

router = APIRouter(prefix="/v2", tags=["inference (Open Inference Protocol)"],
                   responses={400: {"model": OipError}, 401: {"model": OipError},
                              404: {"model": OipError}, 503: {"model": OipError}})
PLATFORM = "onnx_onnxv1"
KNOWN_PARAMETERS = ("surface", "tool", "context_id")
MAX_ID = 2**31 - 1  # database integer ids; larger values cannot name anything
INLINE_VALUES = 16_384  # inputs up to this many values are inferred on the event loop


def _server_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tipforce")
    except PackageNotFoundError:
        return "0+unknown"


@router.get("/health/live", response_model=ReadyResponse, summary="Liveness probe")
def live() -> ReadyResponse:
    """Answer as long as the process serves HTTP."""
    return ReadyResponse(ready=True)


def database_ready(services: Services) -> bool:
    """Return whether the database answers and its schema is current."""
    try:
        return migrate.is_up_to_date(services.db.engine)
    except Exception:  # any failure to reach the database means "not ready"
        return False


@router.get("/health/ready", response_model=ReadyResponse, summary="Readiness probe",
            responses={503: {"model": ReadyResponse}})
def ready(services: ServicesDep) -> Any:
    """Answer 200 when the database is reachable and migrated, else 503."""
    ok = database_ready(services)
    if ok:
        return ReadyResponse(ready=True)
    from fastapi.responses import JSONResponse

    return JSONResponse({"ready": False}, status_code=503)


@router.get("", response_model=ServerMetadata, summary="Server metadata")
def server_metadata() -> ServerMetadata:
    """Return the server's name, version and protocol extensions."""
    return ServerMetadata(name="tipforce", version=_server_version(),
                          extensions=["tipforce_context_parameters"])


def _metadata(services: Services, name: str, ref: str | None) -> ModelMetadataResponse:
    version = services.inference.version(name, ref)
    n = len(version.features)
    return ModelMetadataResponse(
        name=version.name, versions=[str(version.version)], platform=PLATFORM,
        inputs=[TensorMetadata(name=INPUT_NAME, datatype="FP32", shape=[-1, -1, n])],
        outputs=[TensorMetadata(name=o, datatype="FP32", shape=[-1]) for o in OUTPUTS],
        parameters={"window_t": version.window_t, "sample_rate_hz": version.sample_rate_hz,
                    "features": [f.name for f in version.features],
                    "aliases": list(version.aliases), "d_z": version.d_z})


@router.get("/models/{name}", response_model=ModelMetadataResponse,
            summary="Model metadata (latest ready version, or name@alias)")
def model_metadata(name: str, services: ServicesDep, _: ReadAccess) -> ModelMetadataResponse:
    """Describe the model's input and outputs."""
    return _metadata(services, name, None)


@router.get("/models/{name}/versions/{version}", response_model=ModelMetadataResponse,
            summary="Model version metadata (version number or alias)")
def version_metadata(name: str, version: str, services: ServicesDep,
                     _: ReadAccess) -> ModelMetadataResponse:
    """Describe one version's input and outputs."""
    return _metadata(services, name, version)


def _ready(services: Services, name: str, ref: str | None) -> ReadyResponse:
    version = services.inference.version(name, ref)
    try:
        services.models.get(version)
    except RegistryError:
        return ReadyResponse(name=version.name, ready=False)
    return ReadyResponse(name=version.name, ready=version.status == "ready")


@router.get("/models/{name}/ready", response_model=ReadyResponse, summary="Model readiness")
def model_ready(name: str, services: ServicesDep, _: ReadAccess) -> ReadyResponse:
    """Load the model if needed and say whether it can serve."""
    return _ready(services, name, None)


@router.get("/models/{name}/versions/{version}/ready", response_model=ReadyResponse,
            summary="Model version readiness")
def version_ready(name: str, version: str, services: ServicesDep,
                  _: ReadAccess) -> ReadyResponse:
    """Load the version if needed and say whether it can serve."""
    return _ready(services, name, version)


def _choice(parameters: dict[str, Any] | None) -> ContextChoice:
    params = dict(parameters or {})
    unknown = sorted(set(params) - set(KNOWN_PARAMETERS))
    if unknown:
        raise InvalidError(f"unknown request parameter(s) {unknown}; this server reads "
                           f"{', '.join(KNOWN_PARAMETERS)}")
    cid = params.get("context_id")
    if cid is not None and (isinstance(cid, bool) or not isinstance(cid, int | str)
                            or not str(cid).isdigit()):
        raise InvalidError(f"context_id must be an integer id, got {cid!r}")
    for key in ("surface", "tool"):
        if key in params and not isinstance(params[key], str):
            raise InvalidError(f"parameter {key!r} must be a string")
    if cid is not None and not 1 <= int(cid) <= MAX_ID:
        raise InvalidError(f"context_id {cid} is out of range (1 to {MAX_ID})")
    return ContextChoice(surface=params.get("surface"), tool=params.get("tool"),
                         context_id=int(cid) if cid is not None else None)


def _window(body: InferenceRequest) -> np.ndarray:
    tensor = body.inputs[0]
    if tensor.name not in INPUT_ALIASES:
        raise InvalidError(f"unknown input {tensor.name!r}; the model's input is "
                           f"{INPUT_NAME!r} with shape [B, T, 24]")
    if len(tensor.shape) != 3 or any(d < 1 for d in tensor.shape):
        raise InvalidError(f"input shape {tensor.shape} is not [B, T, 24] with B, T ≥ 1")
    try:
        flat = np.asarray(tensor.data, dtype=np.float32).reshape(-1)
    except (ValueError, TypeError) as exc:
        raise InvalidError("input data must be numbers (flat row-major, or nested like the "
                           "shape)") from exc
    expected = math.prod(tensor.shape)  # exact: a huge shape must not overflow int64
    if flat.size != expected:
        raise InvalidError(f"input has {flat.size} values but shape {tensor.shape} needs "
                           f"{expected}")
    return flat.reshape(tensor.shape)


def _infer(services: Services, name: str, ref: str | None,
           body: InferenceRequest) -> InferenceResponse:
    try:
        x = _window(body)
        choice = _choice(body.parameters)
        start = time.perf_counter()
        out = services.inference.run(name=name, ref=ref, x=x, choice=choice)
    except RegistryError as exc:
        INFER_FAILURES.labels(name.partition("@")[0][:64], exc.code).inc()
        raise
    INFER_COMPUTE.labels(out.version.name).observe(time.perf_counter() - start)
    INFER.labels(out.version.name, str(out.version.version)).inc(len(x))
    wanted = [o.name for o in body.outputs] if body.outputs else list(OUTPUTS)
    values = {"force_adc": out.force_adc, "force_n": out.force_n}
    params: dict[str, Any] = {"context": "baseline"}
    if out.context is not None and out.context.current is not None:
        params = {"context": "adapted", "context_id": out.context.id,
                  "context_revision": out.context.current.revision,
                  "surface": out.context.surface, "tool": out.context.tool}
    return InferenceResponse(
        model_name=out.version.name, model_version=str(out.version.version), id=body.id,
        parameters=params, outputs=[
            ResponseOutput(name=n, shape=[len(x)], datatype="FP32",
                           data=values[n].astype(float).tolist()) for n in wanted])


async def _parse(request: Request) -> InferenceRequest:
    # One pass of pydantic-core's JSON parser: several times faster than FastAPI's
    # json.loads + validation for a window of a few thousand floats.
    try:
        return InferenceRequest.model_validate_json(await request.body())
    except ValidationError as exc:
        problems = [f"{'.'.join(str(p) for p in e['loc']) or 'body'}: {e['msg']}"
                    for e in exc.errors()[:5]]
        raise InvalidError("invalid inference request: " + "; ".join(problems)) from exc


async def _infer_async(services: Services, name: str, ref: str | None,
                       request: Request) -> Response:
    body = await _parse(request)
    # Small requests run on the event loop (no thread hop, a few hundred µs of ONNX
    # Runtime); large ones go to the thread pool so they do not hold up other requests.
    values = sum(len(t.data) for t in body.inputs)
    if values <= INLINE_VALUES and services.inference.is_warm(name, ref,
                                                              _choice(body.parameters)):
        out = _infer(services, name, ref, body)
    else:
        out = await run_in_threadpool(_infer, services, name, ref, body)
    return Response(out.model_dump_json(), media_type="application/json")


#: The request body is parsed by hand (see ``_parse``); this documents it in OpenAPI.
BODY_DOC: dict[str, Any] = {"requestBody": {"required": True, "content": {
    "application/json": {"schema": {"$ref": "#/components/schemas/InferenceRequest"}}}}}


@router.post("/models/{name}/infer", response_model=InferenceResponse,
             summary="Infer tip force (latest ready version, or name@alias)",
             openapi_extra=BODY_DOC)
async def infer(name: str, request: Request, services: ServicesDep,
                _: ReadAccess) -> Response:
    """Estimate the force at the last sample of each raw window under the chosen context."""
    return await _infer_async(services, name, None, request)


@router.post("/models/{name}/versions/{version}/infer", response_model=InferenceResponse,
             summary="Infer tip force with one version (number or alias)",
             openapi_extra=BODY_DOC)
async def infer_version(name: str, version: str, request: Request, services: ServicesDep,
                        _: ReadAccess) -> Response:
    """Estimate the force with a given version (number or alias)."""
    return await _infer_async(services, name, version, request)
