"""``/models``: list, show, register (upload an exported artifact set), move aliases."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, UploadFile, status
from starlette.concurrency import run_in_threadpool

from app.deps import AdminAccess, ReadAccess, RegistryDep, ServicesDep, WriteAccess
from app.jobs.adapter import readapt_adapter
from app.schemas.resources import (
    AliasEventPublic,
    AliasMove,
    ModelPublic,
    ModelVersionPublic,
    ReadaptPublic,
    TagsPublic,
    TagValue,
    VersionDeletionPublic,
)
from app.uploads import read_uploads
from registry.errors import InvalidError
from registry.services import Bundle, ModelVersion

router = APIRouter(prefix="/models", tags=["models"])


@router.get("", response_model=list[ModelPublic], summary="List models")
def list_all(registry: RegistryDep, _: ReadAccess) -> list[ModelPublic]:
    """Return every registered model with its latest version and aliases."""
    return [ModelPublic.of(m) for m in registry.list_models()]


@router.get("/{ref}", response_model=ModelVersionPublic, summary="Show a version",
            description="`ref` is `name` (@production, else the newest ready), `name@3` or "
                        "`name@alias`.")
def show(ref: str, registry: RegistryDep, _: ReadAccess) -> ModelVersionPublic:
    """Return one version's metadata."""
    return ModelVersionPublic.of(registry.resolve_model(ref))


@router.get("/{name}/versions", response_model=list[ModelVersionPublic],
            summary="List a model's versions")
def versions(name: str, registry: RegistryDep, _: ReadAccess) -> list[ModelVersionPublic]:
    """Return every version of a model, oldest first."""
    return [ModelVersionPublic.of(v) for v in registry.list_versions(name)]


@router.post("/{name}/versions", response_model=ModelVersionPublic,
             status_code=status.HTTP_201_CREATED, summary="Register a version",
             description="Upload every file `tipforce export` wrote (`artifacts.json`, the "
                         "`.onnx` graphs, `film_head.npz`) as `files`; `metadata` is JSON "
                         "with at least `data_digest`, optionally `fsr_coeffs`, `metrics`, "
                         "`description`.")
async def register(
    name: str, services: ServicesDep, principal: AdminAccess,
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
    by_name = {u.filename: u.data for u in uploads}

    def register_bundle() -> ModelVersion:
        # Off the event loop: checking the digests and storing the files takes a while.
        return services.registry.register_version(
            name=name, bundle=Bundle.from_uploads(by_name), metadata=meta, alias=alias,
            created_by=principal.name)

    return ModelVersionPublic.of(await run_in_threadpool(register_bundle))


@router.put("/{name}/aliases/{alias}", response_model=AliasEventPublic,
            summary="Point an alias at a version, or roll it back")
async def move_alias(name: str, alias: str, body: AliasMove, services: ServicesDep,
                     principal: AdminAccess) -> AliasEventPublic:
    """Move an alias (every move is kept in its history); see the body for the guard."""
    if (body.version is None) == (not body.rollback):
        raise InvalidError("give exactly one of version or rollback=true")
    registry = services.registry
    if body.rollback:
        if body.readapt:
            raise InvalidError("readapt goes with a version, not with rollback")
        event = registry.rollback_alias(name=name, alias=alias, moved_by=principal.name,
                                        note=body.note, force=body.force)
        return AliasEventPublic.of(event)
    assert body.version is not None
    version = body.version
    if not body.readapt:
        return AliasEventPublic.of(registry.set_alias(
            name=name, alias=alias, version=version, moved_by=principal.name, note=body.note,
            force=body.force))
    settings = services.settings
    adapt = readapt_adapter(services.models, margin=settings.adapt_margin,
                            gate=settings.adapt_gate)

    def promote() -> AliasEventPublic:
        # Off the event loop: each context's gated re-adaptation takes a while.
        event, results = registry.promote(name=name, alias=alias, version=version,
                                          moved_by=principal.name, note=body.note,
                                          force=body.force, adapt=adapt)
        return AliasEventPublic.of(event, [ReadaptPublic(
            context_key=r.context_key, labels=r.labels, status=r.status, reason=r.reason)
            for r in results])

    return await run_in_threadpool(promote)


@router.delete("/{name}/versions/{version}", response_model=VersionDeletionPublic,
               summary="Delete a version with its contexts and jobs")
def delete_version(name: str, version: int, registry: RegistryDep,
                   principal: AdminAccess) -> VersionDeletionPublic:
    """Delete a version (refused, 409, while an alias points at it); its number stays used."""
    done = registry.delete_version(name=name, version=version, deleted_by=principal.name)
    return VersionDeletionPublic(**done.model_dump(exclude={"note"}))


@router.put("/{name}/versions/{version}/tags/{key}", response_model=TagsPublic,
            summary="Set a tag on a version")
def set_tag(name: str, version: int, key: str, body: TagValue, registry: RegistryDep,
            principal: WriteAccess) -> TagsPublic:
    """Set (or replace) a tag; tags describe a version, they change nothing served."""
    return TagsPublic(tags=registry.set_version_tag(name=name, version=version, key=key,
                                                    value=body.value, set_by=principal.name))


@router.delete("/{name}/versions/{version}/tags/{key}", response_model=TagsPublic,
               summary="Delete a tag of a version")
def delete_tag(name: str, version: int, key: str, registry: RegistryDep,
               _: WriteAccess) -> TagsPublic:
    """Delete a tag (404 when the version has none with that key)."""
    return TagsPublic(tags=registry.delete_version_tag(name=name, version=version, key=key))


@router.delete("/{name}/aliases/{alias}", response_model=AliasEventPublic,
               summary="Remove an alias")
def remove_alias(name: str, alias: str, registry: RegistryDep,
                 principal: AdminAccess) -> AliasEventPublic:
    """Delete an alias; the history keeps the removal."""
    return AliasEventPublic.of(registry.delete_alias(name=name, alias=alias,
                                                     moved_by=principal.name))


@router.get("/{name}/aliases", response_model=list[AliasEventPublic],
            summary="Alias history: which version held which alias when")
def aliases(name: str, registry: RegistryDep, _: ReadAccess,
            alias: str | None = None) -> list[AliasEventPublic]:
    """Return every recorded move of the model's aliases, oldest first."""
    return [AliasEventPublic.of(e) for e in registry.alias_history(name, alias)]
