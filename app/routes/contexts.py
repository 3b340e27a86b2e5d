"""``/contexts``: list, show, history, retire, export and import context vectors."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from app.deps import ReadAccess, ReadSession, ServicesDep, WriteAccess, WriteSession
from app.schemas.resources import ContextPublic, RevisionPublic
from registry.contexts.service import (
    context_history,
    get_context_by_id,
    list_contexts,
    retire_context,
)
from registry.contexts.transfer import ContextExport, export_contexts, import_contexts
from registry.models.service import resolve_model

router = APIRouter(prefix="/contexts", tags=["contexts"])
ContextId = Annotated[int, Path(ge=1, le=2**31 - 1, description="A context's id.")]


@router.get("", response_model=list[ContextPublic], summary="List contexts")
def list_all(session: ReadSession, _: ReadAccess, model: str | None = None,
             include_retired: bool = False) -> list[ContextPublic]:
    """Return contexts of one model version (``model=name@v``) or of all."""
    version_id = resolve_model(session=session, ref=model).id if model else None
    return [ContextPublic.of(c) for c in list_contexts(
        session=session, model_version_id=version_id, include_retired=include_retired)]


@router.get("/export", response_model=ContextExport, summary="Export a version's contexts")
def export(model: str, session: ReadSession, _: ReadAccess, history: bool = False,
           include_retired: bool = False) -> ContextExport:
    """Return a version's contexts as a JSON document ``POST /contexts/import`` accepts."""
    version = resolve_model(session=session, ref=model)
    return export_contexts(session=session, model_version_id=version.id, history=history,
                           include_retired=include_retired)


@router.post("/import", response_model=list[ContextPublic], summary="Import contexts",
             description="Adds the document's revisions as `imported` revisions; the target "
                         "must be the same backbone (same ONNX sha256).")
def import_(document: ContextExport, services: ServicesDep, session: WriteSession,
            principal: WriteAccess, target: str | None = None) -> list[ContextPublic]:
    """Import an export document onto its own backbone."""
    imported = import_contexts(session=session, document=document, created_by=principal.name,
                               target_ref=target)
    services.inference.invalidate()
    return [ContextPublic.of(c) for c in imported]


@router.get("/{context_id}", response_model=ContextPublic, summary="Show a context")
def show(context_id: ContextId, session: ReadSession, _: ReadAccess) -> ContextPublic:
    """Return a context and its current revision."""
    return ContextPublic.of(get_context_by_id(session=session, context_id=context_id))


@router.get("/{context_id}/history", response_model=list[RevisionPublic],
            summary="A context's revisions")
def history(context_id: ContextId, session: ReadSession, _: ReadAccess) -> list[RevisionPublic]:
    """Return every revision of a context, oldest first."""
    return [RevisionPublic.of(r) for r in context_history(session=session,
                                                          context_id=context_id)]


@router.post("/{context_id}/retire", response_model=ContextPublic, summary="Retire a context")
def retire(context_id: ContextId, services: ServicesDep, session: WriteSession,
           principal: WriteAccess) -> ContextPublic:
    """Stop serving a context; its history is kept."""
    ctx = retire_context(session=session, context_id=context_id, retired_by=principal.name)
    services.inference.invalidate()
    return ContextPublic.of(ctx)
