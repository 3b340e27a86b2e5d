"""Open Inference Protocol (KServe V2 REST): health, metadata, readiness and inference.

The input is ``window`` [B, T, F] (F: the version's channel count); request
``parameters`` name the context by the version's context labels or ``context_id``, and
the outputs are the version's (``force_adc``, ``force_n`` for the swab; the label's
otherwise): ``GET /v2/models/{name}`` lists them with their units.

Inference takes JSON tensors or the binary tensor extension (Triton's and KServe's):
an ``Inference-Header-Content-Length`` header gives the size of the JSON header, and the
input's raw little-endian bytes follow it (``parameters.binary_data_size``). Outputs are
answered as bytes after the JSON header when the request asks (``binary_data_output``,
or an output's ``binary_data``). The logic shared with gRPC is in ``app.serving.oip``.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse
from pydantic import ValidationError
from pydantic_core import to_json
from starlette.concurrency import run_in_threadpool

from app.bodies import BodyLimits, read_body
from app.deps import DataPlaneDep, ReadAccess, ServicesDep
from app.errors import PayloadTooLargeError
from app.schemas.oip import (
    InferenceRequest,
    InferenceResponse,
    ModelMetadataResponse,
    OipError,
    ReadyResponse,
    ServerMetadata,
)
from app.serving import oip as core
from app.serving.dataplane import Call, DataPlane
from app.serving.infer import F32, ContextChoice, InferOutcome
from app.serving.numbers import parse_count
from app.settings import Settings
from registry.errors import InvalidError
from registry.services import ModelVersion

router = APIRouter(prefix="/v2", tags=["inference (Open Inference Protocol)"],
                   responses={400: {"model": OipError}, 401: {"model": OipError},
                              404: {"model": OipError}, 503: {"model": OipError}})
HEADER_LENGTH = "Inference-Header-Content-Length"
BINARY_TYPE = "application/octet-stream"
#: Bodies up to this size (decoded) are parsed on the event loop; larger ones in a worker
#: thread, at most two at once (memory stays bounded).
INLINE_BODY_BYTES = 256 * 1024
_LARGE_PARSES = threading.BoundedSemaphore(2)
MAX_OTHER_COMMAS = 4096  # commas a request may hold besides those between tensor values


@router.get("/health/live", response_model=ReadyResponse, summary="Liveness probe")
def live() -> ReadyResponse:
    """Answer as long as the process serves HTTP."""
    return ReadyResponse(ready=True)


@router.get("/health/ready", response_model=ReadyResponse, summary="Readiness probe",
            responses={503: {"model": ReadyResponse}})
def ready(plane: DataPlaneDep) -> Any:
    """Answer 200 when the database is reachable and migrated, else 503."""
    if core.database_ready(plane):
        return ReadyResponse(ready=True)
    return JSONResponse({"ready": False}, status_code=503)


@router.get("", response_model=ServerMetadata, summary="Server metadata")
def server_metadata() -> ServerMetadata:
    """Return the server's name, version and protocol extensions."""
    return ServerMetadata(name=core.SERVER_NAME, version=core.server_version(),
                          extensions=core.EXTENSIONS)


@router.get("/models/{name}", response_model=ModelMetadataResponse,
            summary="Model metadata (@production, else the newest ready; or name@alias)")
def model_metadata(name: str, plane: DataPlaneDep, _: ReadAccess) -> ModelMetadataResponse:
    """Describe the model's input and outputs."""
    return core.model_metadata(plane, name, None)


@router.get("/models/{name}/versions/{version}", response_model=ModelMetadataResponse,
            summary="Model version metadata (version number or alias)")
def version_metadata(name: str, version: str, plane: DataPlaneDep,
                     _: ReadAccess) -> ModelMetadataResponse:
    """Describe one version's input and outputs."""
    return core.model_metadata(plane, name, version)


def _ready(plane: DataPlane, name: str, ref: str | None) -> Any:
    # An unknown model or version is "not ready" (404), as gRPC's ModelReady says ready=false.
    model, ok = plane.ready(name, ref)
    if ok:
        return ReadyResponse(name=model, ready=True)
    if not plane.known(name, ref):
        return JSONResponse({"name": model, "ready": False}, status_code=404)
    # Clients (tritonclient's is_model_ready) read readiness from the status code.
    return JSONResponse({"name": model, "ready": False}, status_code=503)


@router.get("/models/{name}/ready", response_model=ReadyResponse, summary="Model readiness",
            responses={503: {"model": ReadyResponse}, 404: {"model": ReadyResponse}})
def model_ready(name: str, plane: DataPlaneDep, _: ReadAccess) -> Any:
    """Load the model if needed and say whether it can serve (503 when it cannot)."""
    return _ready(plane, name, None)


@router.get("/models/{name}/versions/{version}/ready", response_model=ReadyResponse,
            summary="Model version readiness",
            responses={503: {"model": ReadyResponse}, 404: {"model": ReadyResponse}})
def version_ready(name: str, version: str, plane: DataPlaneDep, _: ReadAccess) -> Any:
    """Load the version if needed and say whether it can serve (503 when it cannot)."""
    return _ready(plane, name, version)


def _window(body: InferenceRequest, binary: memoryview | None, version: ModelVersion) -> F32:
    """Return the window from the JSON data or the bytes after the JSON header."""
    tensor = body.inputs[0]
    size = tensor.binary_size()
    if size is None:
        if binary is not None and len(binary):
            raise InvalidError(f"{len(binary)} bytes follow the JSON header but input "
                               f"{tensor.name!r} has no parameters.binary_data_size")
        if tensor.data is None:
            raise InvalidError(f"input {tensor.name!r} has neither data nor "
                               "parameters.binary_data_size")
        return core.window_from_values(tensor.name, tensor.shape, tensor.data, version)
    if tensor.data is not None:
        raise InvalidError(f"input {tensor.name!r} has both data and binary_data_size")
    if binary is None:
        raise InvalidError(f"input {tensor.name!r} has binary_data_size but the request has "
                           f"no {HEADER_LENGTH} header")
    if len(binary) != size:
        raise InvalidError(f"input {tensor.name!r} declares binary_data_size {size} but "
                           f"{len(binary)} bytes follow the JSON header")
    return core.window_from_bytes(tensor.name, tensor.shape, tensor.datatype, binary, version)


def _flag(params: dict[str, Any] | None, key: str, where: str) -> bool | None:
    value = (params or {}).get(key)
    if value is not None and not isinstance(value, bool):
        raise InvalidError(f"{where} parameter {key!r} must be true or false, got {value!r}")
    return value


def _binary_outputs(body: InferenceRequest, names: list[str]) -> dict[str, bool]:
    """Return, per answered output, whether it goes as binary tensor data."""
    default = _flag(body.parameters, "binary_data_output", "request") or False
    own: dict[str, bool | None] = {o.name: _flag(o.parameters, "binary_data",
                                                  f"output {o.name!r}")
                                    for o in body.outputs or []}
    return {n: default if own.get(n) is None else bool(own[n]) for n in names}


def _infer(plane: DataPlane, call: Call, ref: str | None, body: InferenceRequest,
           binary: memoryview | None, choice: ContextChoice) -> Response:
    # The version is cached when the request runs inline (is_warm), else read off the loop.
    version = call.version = plane.version(call.name, ref)
    x = _window(body, binary, version)
    names = core.output_names(version, [o.name for o in body.outputs] if body.outputs else None)
    as_binary = _binary_outputs(body, names)
    read_s = time.perf_counter() - call.start
    out = plane.infer(call, ref, x, choice)
    response = _answer(body, out, names, as_binary)
    plane.answered(call, len(x), read_s=read_s, infer_s=out.infer_s)
    return response


def _answer(body: InferenceRequest, out: InferOutcome, names: list[str],
            as_binary: dict[str, bool]) -> Response:
    """Encode the outcome: JSON, or a JSON header followed by the binary outputs."""
    values = core.outcome_values(out)
    outputs: list[dict[str, Any]] = []
    blobs: list[bytes] = []
    for n in names:
        entry: dict[str, Any] = {"name": n, "shape": [len(values[n])], "datatype": "FP32"}
        if as_binary[n]:
            blob = values[n].astype("<f4").tobytes()
            entry["parameters"] = {"binary_data_size": len(blob)}
            blobs.append(blob)
        else:
            entry["data"] = values[n].astype(float).tolist()
        outputs.append(entry)
    doc = {"model_name": out.version.name, "model_version": str(out.version.version),
           "id": body.id, "parameters": core.outcome_parameters(out), "outputs": outputs}
    header = to_json(doc)
    if not blobs:
        return Response(header, media_type="application/json")
    return Response(b"".join([header, *blobs]), media_type=BINARY_TYPE,
                    headers={HEADER_LENGTH: str(len(header))})


def _split(raw: bytes, header: str | None) -> tuple[bytes, memoryview | None]:
    """Split a body into its JSON header and the binary tensor data after it."""
    if header is None:
        return raw, None
    n = parse_count(header, what=HEADER_LENGTH, maximum=len(raw))  # the JSON header's size
    return raw[:n], memoryview(raw)[n:]


def _parse_raw(raw: bytes, header: str | None, settings: Settings
               ) -> tuple[InferenceRequest, memoryview | None]:
    """Split and parse a decoded request body, within the value limit."""
    text, binary = _split(raw, header)
    if binary is not None and text.count(b",") > _max_commas(settings):  # read uncounted
        raise PayloadTooLargeError(f"the request holds more than {settings.max_infer_values} "
                                   "values (TIPFORCE_MAX_INFER_VALUES)")
    # One pass of pydantic-core's JSON parser: several times faster than FastAPI's
    # json.loads + validation for a window of a few thousand floats.
    try:
        return InferenceRequest.model_validate_json(text), binary
    except ValidationError as exc:
        problems = [f"{'.'.join(str(p) for p in e['loc']) or 'body'}: {e['msg']}"
                    for e in exc.errors()[:5]]
        raise InvalidError("invalid inference request: " + "; ".join(problems)) from exc


def _max_commas(settings: Settings) -> int:
    # Each JSON value of a tensor but the last is followed by a comma: a body with far more
    # commas than values allowed is refused before it becomes Python floats.
    return settings.max_infer_values + MAX_OTHER_COMMAS


def _parse_large(raw: bytes, header: str | None, settings: Settings
                 ) -> tuple[InferenceRequest, memoryview | None]:
    with _LARGE_PARSES:  # in a worker thread: the event loop serves others meanwhile
        return _parse_raw(raw, header, settings)


async def _parse(settings: Settings, request: Request
                 ) -> tuple[InferenceRequest, memoryview | None]:
    header = request.headers.get(HEADER_LENGTH)
    # Bounded while it streams in (app/bodies.py): decompressed size and, for JSON, the
    # comma count; the binary extension's tensor bytes are no JSON, so they go uncounted,
    # but can be no more than the value limit's FP64 bytes after the JSON header.
    limits = BodyLimits(max_bytes=settings.max_request_bytes,
                        values=settings.max_infer_values, max_commas=_max_commas(settings))
    if header is not None:
        json_bytes = parse_count(header, what=HEADER_LENGTH, maximum=limits.max_bytes)
        tensor_bytes = json_bytes + settings.max_infer_values * core.ITEM_BYTES["FP64"]
        limits = BodyLimits(max_bytes=min(limits.max_bytes, tensor_bytes), max_commas=None,
                            setting="TIPFORCE_MAX_REQUEST_BYTES, or the JSON header and "
                                    "TIPFORCE_MAX_INFER_VALUES FP64 values")
    raw = await read_body(request, limits)
    if len(raw) <= INLINE_BODY_BYTES:
        return _parse_raw(raw, header, settings)
    return await run_in_threadpool(_parse_large, raw, header, settings)


def _size(body: InferenceRequest) -> int:
    shape = body.inputs[0].shape
    return math.prod(shape) if all(isinstance(d, int) and d > 0 for d in shape) else 0


async def _infer_async(plane: DataPlane, settings: Settings, name: str, ref: str | None,
                       request: Request) -> Response:
    # Every failure from here on, of the body, the tensor, the parameters, the version or
    # the context, is counted once (plane.counting).
    with plane.counting(name) as call:
        body, binary = await _parse(settings, request)
        choice = core.choose_context(body.parameters)
        if plane.is_warm(name, ref, _size(body), choice):
            return _infer(plane, call, ref, body, binary, choice)
        return await run_in_threadpool(_infer, plane, call, ref, body, binary, choice)


#: The request body is parsed by hand (see ``_parse``); this documents it in OpenAPI.
BODY_DOC: dict[str, Any] = {"requestBody": {"required": True, "content": {
    "application/json": {"schema": {"$ref": "#/components/schemas/InferenceRequest"}},
    BINARY_TYPE: {"schema": {"type": "string", "format": "binary",
                             "description": f"binary tensor extension: {HEADER_LENGTH} "
                                            "bytes of JSON header, then the raw tensor"}}}}}


@router.post("/models/{name}/infer", response_model=InferenceResponse,
             summary="Infer tip force (@production, else the newest ready; or name@alias)",
             openapi_extra=BODY_DOC)
async def infer(name: str, request: Request, services: ServicesDep, plane: DataPlaneDep,
                _: ReadAccess) -> Response:
    """Estimate the force at the last sample of each raw window under the chosen context."""
    return await _infer_async(plane, services.settings, name, None, request)


@router.post("/models/{name}/versions/{version}/infer", response_model=InferenceResponse,
             summary="Infer tip force with one version (number or alias)",
             openapi_extra=BODY_DOC)
async def infer_version(name: str, version: str, request: Request, services: ServicesDep,
                        plane: DataPlaneDep, _: ReadAccess) -> Response:
    """Estimate the force with a given version (number or alias)."""
    return await _infer_async(plane, services.settings, name, version, request)
