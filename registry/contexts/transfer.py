"""Export a version's contexts as JSON and import them back, onto the same backbone only.

Format version 2 names each context by its ``labels``; version 1 documents (written before
signal schemas, with ``surface`` and ``tool``) are still read, as swab contexts.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from datetime import datetime
from typing import Any, Literal

from pydantic import model_validator
from sqlalchemy import select
from sqlalchemy.orm import Session

from registry.base import utcnow
from registry.contexts.entities import Context, NewRevision, RevisionSource
from registry.contexts.orm import ContextRow
from registry.contexts.service import (
    add_revision,
    checked_context,
    context_history,
    list_contexts,
    retire_context,
)
from registry.errors import ConflictError, ContextModelMismatchError, InvalidError
from registry.labels import label_filter
from registry.models.entities import Entity, ModelVersion
from registry.models.service import get_model_version_by_id, resolve_model

log = logging.getLogger(__name__)
FORMAT: Literal["tipforce.contexts"] = "tipforce.contexts"
FORMAT_VERSION: Literal[2] = 2


class ExportedRevision(Entity):
    """A revision as written in an export file."""

    revision: int
    source: RevisionSource
    z: tuple[float, ...]
    readout: dict[str, Any] | None = None
    support_digests: tuple[str, ...] = ()
    rmse_before: float | None = None
    rmse_after: float | None = None
    validation: dict[str, Any] | None = None  # the gate's cross-validated figures, if any
    note: str = ""
    created_at: datetime
    created_by: str


class ExportedContext(Entity):
    """A context in an export file: its labels, status, and its revisions (current last)."""

    labels: dict[str, str]
    status: Literal["active", "retired"]
    revisions: tuple[ExportedRevision, ...]

    @model_validator(mode="before")
    @classmethod
    def _legacy_key(cls, data: Any) -> Any:
        # Format 1 keyed a context by the swab's surface and tool.
        if isinstance(data, dict) and "labels" not in data and ("surface" in data
                                                                 or "tool" in data):
            data = dict(data)
            data["labels"] = {k: data.pop(k) for k in ("surface", "tool") if k in data}
        return data


class ExportedModel(Entity):
    """Which backbone the contexts belong to."""

    name: str
    version: int
    sha256: str
    d_z: int


class ContextExport(Entity):
    """The JSON document ``tipforce contexts export`` writes."""

    format: Literal["tipforce.contexts"] = FORMAT
    format_version: Literal[1, 2] = FORMAT_VERSION
    exported_at: datetime
    model: ExportedModel
    contexts: tuple[ExportedContext, ...]


def export_contexts(*, session: Session, model_version_id: int, history: bool = False,
                    include_retired: bool = False,
                    labels: Mapping[str, str] | None = None) -> ContextExport:
    """Return a version's contexts (current revisions, or every revision) as a document.

    ``labels`` keep only the contexts with every given label.
    """
    version = get_model_version_by_id(session=session, model_version_id=model_version_id)
    exported = []
    for ctx in list_contexts(session=session, model_version_id=model_version_id,
                             include_retired=include_retired, labels=labels):
        revisions = (context_history(session=session, context_id=ctx.id) if history
                     else [ctx.current])
        # Keep the current revision last, so an import makes the same one current.
        revisions = sorted(revisions, key=lambda r: (r.is_current, r.revision))
        exported.append(ExportedContext(
            labels=ctx.labels, status=ctx.status, revisions=tuple(
                ExportedRevision(
                    revision=r.revision, source=r.source, z=r.z,
                    readout=None if r.readout is None else r.readout.to_json(),
                    support_digests=r.support_digests, rmse_before=r.rmse_before,
                    rmse_after=r.rmse_after, note=r.note,
                    validation=None if r.validation is None else r.validation.to_json(),
                    created_at=r.created_at,
                    created_by=r.created_by) for r in revisions)))
    return ContextExport(
        exported_at=utcnow(),
        model=ExportedModel(name=version.name, version=version.version,
                            sha256=version.artifact("model").sha256, d_z=version.d_z),
        contexts=tuple(exported))


def parse_export(data: str | bytes | dict[str, Any]) -> ContextExport:
    """Validate an export document, saying what is wrong with it."""
    from pydantic import ValidationError

    try:
        if isinstance(data, dict):
            return ContextExport.model_validate(data)
        return ContextExport.model_validate_json(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise InvalidError(f"not a valid context export: {where}: {first['msg']} "
                           f"({exc.error_count()} problem(s))") from exc


def _check_backbone(doc: ContextExport, target: ModelVersion) -> None:
    if doc.model.sha256 != target.artifact("model").sha256 or doc.model.d_z != target.d_z:
        raise ContextModelMismatchError(
            f"these contexts were made for {doc.model.name}@{doc.model.version} (ONNX sha256 "
            f"{doc.model.sha256[:12]}…, d_z={doc.model.d_z}), but the target is {target.ref} "
            f"(sha256 {target.artifact('model').sha256[:12]}…, d_z={target.d_z}); a context "
            "works only with its own backbone: re-adapt from the support trials instead",
            exported_model=doc.model.model_dump(), target=target.ref)


def _refuse_revivals(session: Session, target: ModelVersion,
                     contexts: list[ExportedContext]) -> None:
    """Refuse, before anything is written, to bring back contexts retired in the target."""
    retired = []
    for ctx in contexts:
        _, key = checked_context(session=session, model_version_id=target.id,
                                 labels=ctx.labels)
        status = session.scalar(select(ContextRow.status).where(
            ContextRow.model_version_id == target.id, ContextRow.context_key == key))
        if status == "retired":
            retired.append(key)
    if retired:
        raise ConflictError(
            f"{len(retired)} of these contexts are retired in {target.ref}: "
            f"{', '.join(retired)}; importing would serve them again. Import with revive "
            "(--revive) to do that, or leave them out (--context)", retired=retired)


def import_contexts(*, session: Session, document: ContextExport, created_by: str,
                    target_ref: str | None = None, labels: Mapping[str, str] | None = None,
                    revive: bool = False) -> list[Context]:
    """Add the document's revisions as ``imported`` revisions of the same backbone's contexts.

    The target defaults to the exported name@version; another target is accepted only if
    its ONNX graph has the same sha256 (the same backbone registered again). Each context's
    labels are checked against the target's schema. ``labels`` keep only the document's
    contexts with every given label. A context retired in the target is a conflict (nothing
    is imported) unless ``revive``; one retired in the document is imported retired.
    """
    ref = target_ref or f"{document.model.name}@{document.model.version}"
    target = resolve_model(session=session, ref=ref)
    _check_backbone(document, target)
    wanted = label_filter(labels=labels)
    chosen = [ctx for ctx in document.contexts
              if all(ctx.labels.get(k) == v for k, v in wanted.items())]
    if not revive:
        _refuse_revivals(session, target, chosen)
    imported = []
    for ctx in chosen:
        result = None
        for rev in ctx.revisions:
            note = (f"imported from {document.model.name}@{document.model.version} revision "
                    f"{rev.revision} ({rev.source} by {rev.created_by} at "
                    f"{rev.created_at.isoformat()})" + (f"; {rev.note}" if rev.note else ""))
            result = add_revision(
                session=session, model_version_id=target.id, labels=ctx.labels,
                new=NewRevision(z=rev.z, source="imported", readout=rev.readout,
                                support_digests=rev.support_digests, rmse_before=rev.rmse_before,
                                rmse_after=rev.rmse_after, validation=rev.validation,
                                note=note),
                created_by=created_by)
        if result is not None and ctx.status == "retired":
            result = retire_context(session=session, context_id=result.id,
                                    retired_by=created_by)
        if result is not None:
            imported.append(result)
    log.info("imported %d context(s) into %s", len(imported), target.ref)
    return imported
