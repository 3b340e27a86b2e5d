"""``/contexts``: list, show, history, retire, export and import context vectors."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from app.deps import ReadAccess, RegistryDep, WriteAccess
from app.schemas.resources import ContextPublic, RevisionPublic, TagValue
from registry.services import ContextExport

router = APIRouter(prefix="/contexts", tags=["contexts"])
ContextId = Annotated[int, Path(ge=1, le=2**31 - 1, description="A context's id.")]


@router.get("", response_model=list[ContextPublic], summary="List contexts")
def list_all(registry: RegistryDep, _: ReadAccess, model: str | None = None,
             include_retired: bool = False) -> list[ContextPublic]:
    """Return contexts of one model version (``model=name@v``) or of all."""
    return [ContextPublic.of(c) for c in registry.list_contexts(
        model_ref=model or None, include_retired=include_retired)]


@router.get("/export", response_model=ContextExport, summary="Export a version's contexts")
def export(model: str, registry: RegistryDep, _: ReadAccess, history: bool = False,
           include_retired: bool = False) -> ContextExport:
    """Return a version's contexts as a JSON document ``POST /contexts/import`` accepts."""
    return registry.export_contexts(model_ref=model, history=history,
                                    include_retired=include_retired)


@router.post("/import", response_model=list[ContextPublic], summary="Import contexts",
             description="Adds the document's revisions as `imported` revisions; the target "
                         "must be the same backbone (same ONNX sha256). A context retired in "
                         "the target is a 409 unless `revive=true`.")
def import_(document: ContextExport, registry: RegistryDep, principal: WriteAccess,
            target: str | None = None, revive: bool = False) -> list[ContextPublic]:
    """Import an export document onto its own backbone (caches drop after the commit)."""
    imported = registry.import_contexts(document=document, created_by=principal.name,
                                        target_ref=target, revive=revive)
    return [ContextPublic.of(c) for c in imported]


@router.get("/{context_id}", response_model=ContextPublic, summary="Show a context")
def show(context_id: ContextId, registry: RegistryDep, _: ReadAccess) -> ContextPublic:
    """Return a context and its current revision."""
    return ContextPublic.of(registry.get_context_by_id(context_id))


@router.get("/{context_id}/history", response_model=list[RevisionPublic],
            summary="A context's revisions")
def history(context_id: ContextId, registry: RegistryDep,
            _: ReadAccess) -> list[RevisionPublic]:
    """Return every revision of a context, oldest first."""
    return [RevisionPublic.of(r) for r in registry.context_history(context_id)]


@router.post("/{context_id}/retire", response_model=ContextPublic, summary="Retire a context")
def retire(context_id: ContextId, registry: RegistryDep,
           principal: WriteAccess) -> ContextPublic:
    """Stop serving a context; its history is kept (caches drop after the commit)."""
    return ContextPublic.of(registry.retire_context(context_id=context_id,
                                                    retired_by=principal.name))


@router.put("/{context_id}/tags/{key}", response_model=ContextPublic,
            summary="Set a tag on a context")
def set_tag(context_id: ContextId, key: str, body: TagValue, registry: RegistryDep,
            principal: WriteAccess) -> ContextPublic:
    """Set (or replace) a tag; tags describe a context, they change nothing served."""
    return ContextPublic.of(registry.set_context_tag(context_id=context_id, key=key,
                                                     value=body.value, set_by=principal.name))


@router.delete("/{context_id}/tags/{key}", response_model=ContextPublic,
               summary="Delete a tag of a context")
def delete_tag(context_id: ContextId, key: str, registry: RegistryDep,
               _: WriteAccess) -> ContextPublic:
    """Delete a tag (404 when the context has none with that key)."""
    return ContextPublic.of(registry.delete_context_tag(context_id=context_id, key=key))
