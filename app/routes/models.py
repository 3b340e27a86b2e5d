"""``/models``: list, show, register (upload an exported artifact set), move aliases."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, UploadFile, status
from starlette.concurrency import run_in_threadpool

from app.deps import AdminAccess, ReadAccess, ReadSession, ServicesDep, WriteSession
from app.schemas.resources import AliasEventPublic, AliasMove, ModelPublic, ModelVersionPublic
from app.serving.bundle import register_uploaded
from app.uploads import read_uploads
from registry.errors import InvalidError
from registry.models.aliases import alias_history, delete_alias, rollback_alias, set_alias
from registry.models.service import list_models, list_versions, resolve_model

router = APIRouter(prefix="/models", tags=["models"])


@router.get("", response_model=list[ModelPublic], summary="List models")
def list_all(session: ReadSession, _: ReadAccess) -> list[ModelPublic]:
    """Return every registered model with its latest version and aliases."""
    return [ModelPublic.of(m) for m in list_models(session=session)]


@router.get("/{ref}", response_model=ModelVersionPublic, summary="Show a version",
            description="`ref` is `name` (latest ready), `name@3` or `name@alias`.")
def show(ref: str, session: ReadSession, _: ReadAccess) -> ModelVersionPublic:
    """Return one version's metadata."""
    return ModelVersionPublic.of(resolve_model(session=session, ref=ref))


@router.get("/{name}/versions", response_model=list[ModelVersionPublic],
            summary="List a model's versions")
def versions(name: str, session: ReadSession, _: ReadAccess) -> list[ModelVersionPublic]:
    """Return every version of a model, oldest first."""
    return [ModelVersionPublic.of(v) for v in list_versions(session=session, name=name)]


@router.post("/{name}/versions", response_model=ModelVersionPublic,
             status_code=status.HTTP_201_CREATED, summary="Register a version",
             description="Upload every file `tipforce export` wrote (`artifacts.json`, the "
                         "`.onnx` graphs, `film_head.npz`) as `files`; `metadata` is JSON "
                         "with at least `data_digest`, optionally `fsr_coeffs`, `metrics`, "
                         "`description`.")
async def register(
    name: str, services: ServicesDep, session: WriteSession, principal: AdminAccess,
    files: Annotated[list[UploadFile], File(description="The exported artifact set.")],
    metadata: Annotated[str, Form(description="JSON object of version metadata.",
                                  examples=['{"data_digest": "ab12…", "description": "demo"}'])],
    alias: Annotated[str | None, Form(description="Point this alias at the new version.")]
    = None,
) -> ModelVersionPublic:
    """Register an uploaded artifact set as the model's next version."""
    uploads = await read_uploads(files, services.settings)
    try:
        meta: Any = json.loads(metadata)
    except ValueError as exc:
        raise InvalidError(f"metadata is not JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise InvalidError("metadata must be a JSON object")
    version = await run_in_threadpool(
        register_uploaded, session=session, store=services.store, name=name,
        files={u.filename: u.data for u in uploads}, metadata=meta, alias=alias,
        created_by=principal.name)
    services.inference.invalidate()
    return ModelVersionPublic.of(version)


@router.put("/{name}/aliases/{alias}", response_model=AliasEventPublic,
            summary="Point an alias at a version, or roll it back")
def move_alias(name: str, alias: str, body: AliasMove, services: ServicesDep,
               session: WriteSession, principal: AdminAccess) -> AliasEventPublic:
    """Move an alias (every move is kept in its history)."""
    if (body.version is None) == (not body.rollback):
        raise InvalidError("give exactly one of version or rollback=true")
    if body.rollback:
        event = rollback_alias(session=session, name=name, alias=alias,
                               moved_by=principal.name, note=body.note)
    else:
        assert body.version is not None
        event = set_alias(session=session, name=name, alias=alias, version=body.version,
                          moved_by=principal.name, note=body.note)
    services.inference.invalidate()
    return AliasEventPublic.of(event)


@router.delete("/{name}/aliases/{alias}", response_model=AliasEventPublic,
               summary="Remove an alias")
def remove_alias(name: str, alias: str, services: ServicesDep, session: WriteSession,
                 principal: AdminAccess) -> AliasEventPublic:
    """Delete an alias; the history keeps the removal."""
    event = delete_alias(session=session, name=name, alias=alias, moved_by=principal.name)
    services.inference.invalidate()
    return AliasEventPublic.of(event)


@router.get("/{name}/aliases", response_model=list[AliasEventPublic],
            summary="Alias history: which version held which alias when")
def aliases(name: str, session: ReadSession, _: ReadAccess,
            alias: str | None = None) -> list[AliasEventPublic]:
    """Return every recorded move of the model's aliases, oldest first."""
    return [AliasEventPublic.of(e) for e in alias_history(session=session, name=name,
                                                           alias=alias)]
