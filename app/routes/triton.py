"""Triton's REST extensions: model configuration, repository index and model statistics.

What ``tritonclient.http``'s ``get_model_config``, ``get_model_repository_index`` and
``get_inference_statistics`` call; the gRPC service answers the same documents
(``app.grpc``). There is no load or unload: versions are registered and load on first
use, from the registry rather than a repository on disk (gRPC answers UNIMPLEMENTED).
"""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from app.deps import DataPlaneDep, ReadAccess
from app.schemas.oip import OipError
from app.serving.triton import model_config, repository_index
from registry.errors import InvalidError

router = APIRouter(prefix="/v2", tags=["inference (Open Inference Protocol)"],
                   responses={400: {"model": OipError}, 401: {"model": OipError},
                              404: {"model": OipError}})


@router.get("/models/stats", summary="Statistics of every model version (Triton)")
def all_statistics(plane: DataPlaneDep, _: ReadAccess) -> dict[str, Any]:
    """Return per version counts and durations of this process's inference requests."""
    return {"model_stats": plane.statistics(None, None)}


@router.get("/models/{name}/stats", summary="Statistics of a model's versions (Triton)")
def model_statistics(name: str, plane: DataPlaneDep, _: ReadAccess) -> dict[str, Any]:
    """Return the model's per version counts and durations (``name@alias``: one version)."""
    return {"model_stats": plane.statistics(name, None)}


@router.get("/models/{name}/versions/{version}/stats",
            summary="Statistics of one version (Triton)")
def version_statistics(name: str, version: str, plane: DataPlaneDep,
                       _: ReadAccess) -> dict[str, Any]:
    """Return one version's counts and durations (version number or alias)."""
    return {"model_stats": plane.statistics(name, version)}


@router.get("/models/{name}/config", summary="Model configuration (Triton)")
def config(name: str, plane: DataPlaneDep, _: ReadAccess) -> dict[str, Any]:
    """Return the configuration of the version unversioned requests get (@production)."""
    return model_config(plane.version(name, None))


@router.get("/models/{name}/versions/{version}/config",
            summary="Model version configuration (Triton)")
def version_config(name: str, version: str, plane: DataPlaneDep,
                   _: ReadAccess) -> dict[str, Any]:
    """Return one version's configuration (version number or alias)."""
    return model_config(plane.version(name, version))


@router.post("/repository/index", summary="Repository index (Triton)")
async def index(request: Request, plane: DataPlaneDep, _: ReadAccess) -> list[dict[str, str]]:
    """List every version of every model with its state (body ``{"ready": true}``: ready only)."""
    raw = await request.body()
    try:
        body = json.loads(raw) if raw.strip() else {}
    except ValueError as exc:
        raise InvalidError(f"the index request body is not JSON: {exc}") from exc
    ready = body.get("ready", False) if isinstance(body, dict) else None
    if not isinstance(ready, bool):
        raise InvalidError('the index request body is {"ready": true|false}')
    return await run_in_threadpool(lambda: repository_index(plane.registry, ready_only=ready))
