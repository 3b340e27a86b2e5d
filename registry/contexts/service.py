"""Services of the context bank: record revisions, look contexts up, retire them."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

from sqlalchemy import ColumnElement, Select, select, update
from sqlalchemy.orm import Session

from registry.base import check_sha256, utcnow
from registry.contexts.entities import Context, ContextRevision, NewRevision
from registry.contexts.orm import ContextRevisionRow, ContextRow, ContextTagRow
from registry.contexts.records import Readout, Validation
from registry.db import insert_ignore
from registry.errors import ConflictError, ContextModelMismatchError, InvalidError, NotFoundError
from registry.labels import check_context, label_clauses, label_filter, required_labels
from registry.models.orm import ModelVersionRow, RegisteredModelRow
from registry.models.service import version_schema
from registry.tagging import drop_tag, put_tag, tags_of

log = logging.getLogger(__name__)


def revision_entity(row: ContextRevisionRow, current_revision: int) -> ContextRevision:
    """Convert a revision row to an entity (``current_revision``: its context's pointer)."""
    return ContextRevision(
        id=row.id, context_id=row.context_id, revision=row.revision,
        is_current=row.revision == current_revision,
        source=row.source, z=tuple(row.z),  # type: ignore[arg-type]
        readout=None if row.readout is None else Readout.model_validate(row.readout),
        support_digests=tuple(row.support_digests), rmse_before=row.rmse_before,
        rmse_after=row.rmse_after, job_id=row.job_id,
        validation=None if row.validation is None else Validation.model_validate(row.validation),
        note=row.note,
        created_at=row.created_at, created_by=row.created_by)


def _query() -> Select[ContextRow, ContextRevisionRow, str, int]:
    # One round trip per lookup: the context, its current revision and its model's name.
    return (
        select(ContextRow, ContextRevisionRow, RegisteredModelRow.name, ModelVersionRow.version)
        .join(ContextRevisionRow, (ContextRevisionRow.context_id == ContextRow.id)
              & (ContextRevisionRow.revision == ContextRow.current_revision))
        .join(ModelVersionRow, ModelVersionRow.id == ContextRow.model_version_id)
        .join(RegisteredModelRow, RegisteredModelRow.id == ModelVersionRow.model_id))


def _entity(found: Any) -> Context:
    row: ContextRow
    current: ContextRevisionRow
    row, current, name, version = found
    return Context(
        id=row.id, model_version_id=row.model_version_id, model_name=name,
        model_version=version, labels=row.labels, context_key=row.context_key,
        status=row.status, current_revision=row.current_revision,  # type: ignore[arg-type]
        created_at=row.created_at, created_by=row.created_by, retired_at=row.retired_at,
        retired_by=row.retired_by,
        current=revision_entity(current, row.current_revision))


def _with_tags(session: Session, contexts: list[Context]) -> list[Context]:
    tags = tags_of(session, ContextTagRow.context_id, ContextTagRow, [c.id for c in contexts])
    return [c.model_copy(update={"tags": tags[c.id]}) if tags[c.id] else c for c in contexts]


def _one(session: Session, *where: ColumnElement[bool]) -> Context | None:
    found = session.execute(_query().where(*where)).one_or_none()
    return _with_tags(session, [_entity(found)])[0] if found else None


def _check_z(z: tuple[float, ...], d_z: int) -> None:
    if len(z) != d_z:
        raise InvalidError(f"z has {len(z)} values but the model version expects d_z={d_z}",
                           got=len(z), expected=d_z)
    if not all(math.isfinite(v) for v in z):
        raise InvalidError("z contains NaN or infinite values; refusing to store it")


def checked_context(*, session: Session, model_version_id: int,
                    labels: Mapping[str, Any]) -> tuple[dict[str, str], str]:
    """Return labels checked against the version's signal schema, and their key."""
    schema, ref = version_schema(session=session, model_version_id=model_version_id)
    return check_context(schema, labels, what=f"context of {ref}")


def add_revision(*, session: Session, model_version_id: int, new: NewRevision,
                 created_by: str, labels: Mapping[str, str] | None = None,
                 surface: str | None = None, tool: str | None = None) -> Context:
    """Record a new current revision of a context, creating (or reviving) the context.

    The context is named by ``labels`` (every context label of the version's schema) or,
    for swab versions, by ``surface`` and ``tool``.
    """
    wanted = required_labels(labels=labels, surface=surface, tool=tool)
    for digest in new.support_digests:
        check_sha256(digest, what="support trial digest")
    context, key = checked_context(session=session, model_version_id=model_version_id,
                                   labels=wanted)  # NotFoundError when there is no version
    _check_z(new.z, session.scalars(select(ModelVersionRow.d_z)
                                    .where(ModelVersionRow.id == model_version_id)).one())
    now = utcnow()
    where = (ContextRow.model_version_id == model_version_id, ContextRow.context_key == key)
    insert_ignore(session, ContextRow.__table__, {
        "model_version_id": model_version_id, "labels": context, "context_key": key,
        "status": "active", "current_revision": 0, "created_at": now, "created_by": created_by,
    }, ("model_version_id", "context_key"))
    # Moving the pointer locks the context row: a concurrent writer waits here and then
    # gets the next number, so both revisions are kept and the later one is current. The
    # pointer names a revision inserted just below; the foreign key is checked at commit.
    context_id, revision = session.execute(
        update(ContextRow).where(*where)
        .values(current_revision=ContextRow.current_revision + 1, status="active",
                retired_at=None, retired_by=None)
        .returning(ContextRow.id, ContextRow.current_revision)
        .execution_options(synchronize_session=False)).one()
    session.add(ContextRevisionRow(
        context_id=context_id, revision=revision, source=new.source,
        z=list(new.z), readout=None if new.readout is None else new.readout.to_json(),
        support_digests=list(new.support_digests), rmse_before=new.rmse_before,
        rmse_after=new.rmse_after,
        validation=None if new.validation is None else new.validation.to_json(),
        job_id=new.job_id, note=new.note, created_at=now, created_by=created_by))
    session.flush()
    session.expire_all()
    log.info("context %d (%s) revision %d from %s by %s", context_id, key, revision,
             new.source, created_by)
    return get_context_by_id(session=session, context_id=context_id)


def get_context_by_id(*, session: Session, context_id: int) -> Context:
    """Return a context by id."""
    ctx = _one(session, ContextRow.id == context_id)
    if ctx is None:
        raise NotFoundError(f"no context with id {context_id}", context_id=context_id)
    return ctx


def get_context(*, session: Session, model_version_id: int,
                labels: Mapping[str, str] | None = None, surface: str | None = None,
                tool: str | None = None) -> Context:
    """Return the context of one (model version, labels), whatever its status."""
    wanted = required_labels(labels=labels, surface=surface, tool=tool)
    schema, ref = version_schema(session=session, model_version_id=model_version_id)
    context, key = check_context(schema, wanted, what=f"context of {ref}")
    ctx = _one(session, ContextRow.model_version_id == model_version_id,
               ContextRow.context_key == key)
    if ctx is None:
        raise NotFoundError(
            f"{ref} (model version {model_version_id}) has no context {key}; adapt one from "
            "support trials first", model_version_id=model_version_id, labels=context,
            context_key=key)
    return ctx


def _name(ctx: Context) -> str:
    return f"{ctx.id} ({ctx.context_key})"


def context_for_inference(*, session: Session, model_version_id: int,
                          labels: Mapping[str, str] | None = None,
                          surface: str | None = None, tool: str | None = None,
                          context_id: int | None = None) -> Context:
    """Return the active context to run with a version; another version's is an error.

    Chosen by ``context_id``, else by ``labels`` (or the swab's ``surface`` and ``tool``).
    """
    if context_id is not None:
        ctx = get_context_by_id(session=session, context_id=context_id)
    else:
        if labels is None and surface is None and tool is None:
            raise InvalidError("choose a context by id, or by its labels (surface and tool "
                               "for the swab)")
        ctx = get_context(session=session, model_version_id=model_version_id, labels=labels,
                          surface=surface, tool=tool)
    if ctx.model_version_id != model_version_id:
        raise ContextModelMismatchError(
            f"context {_name(ctx)} belongs to {ctx.model_name}@{ctx.model_version}, not to "
            f"model version id {model_version_id}; a context only works with the backbone "
            "that produced it: adapt or re-adapt it for this version",
            context_id=ctx.id, context_model_version_id=ctx.model_version_id,
            requested_model_version_id=model_version_id)
    if ctx.status != "active":
        raise ConflictError(f"context {_name(ctx)} is retired; adapt a new revision to use "
                            "it again", context_id=ctx.id)
    return ctx


def list_contexts(*, session: Session, model_version_id: int | None = None,
                  include_retired: bool = False, labels: Mapping[str, str] | None = None,
                  surface: str | None = None, tool: str | None = None) -> list[Context]:
    """Return contexts (of one version, or all), ordered by version then label values.

    ``labels`` (or ``surface`` and/or ``tool``) keep the contexts with every given label.
    """
    wanted = label_filter(labels=labels, surface=surface, tool=tool)
    query = _query().where(*label_clauses(ContextRow.labels, wanted))
    if model_version_id is not None:
        query = query.where(ContextRow.model_version_id == model_version_id)
    if not include_retired:
        query = query.where(ContextRow.status == "active")
    found = _with_tags(session, [_entity(row) for row in session.execute(query).all()])
    # Sorted here, not in SQL: label values in schema order (surface, then tool), the same
    # on every backend whatever its collation.
    return sorted(found, key=lambda c: (c.model_version_id, tuple(c.labels.values()), c.id))


def active_context_keys(*, session: Session, model_id: int, version: int) -> list[str]:
    """Return the keys of the active contexts of one version (model id, version number)."""
    keys = session.scalars(
        select(ContextRow.context_key)
        .join(ModelVersionRow, ModelVersionRow.id == ContextRow.model_version_id)
        .where(ModelVersionRow.model_id == model_id, ModelVersionRow.version == version,
               ContextRow.status == "active"))
    return sorted(keys)


def context_history(*, session: Session, context_id: int) -> list[ContextRevision]:
    """Return every revision of a context, oldest first."""
    ctx = get_context_by_id(session=session, context_id=context_id)
    rows = session.scalars(select(ContextRevisionRow)
                           .where(ContextRevisionRow.context_id == context_id)
                           .order_by(ContextRevisionRow.revision))
    return [revision_entity(r, ctx.current_revision) for r in rows]


def retire_context(*, session: Session, context_id: int, retired_by: str) -> Context:
    """Mark a context retired: it keeps its history but is no longer served."""
    row = session.scalar(select(ContextRow).where(ContextRow.id == context_id).with_for_update())
    if row is None:
        raise NotFoundError(f"no context with id {context_id}", context_id=context_id)
    if row.status == "retired":
        raise ConflictError(f"context {context_id} is already retired", context_id=context_id)
    row.status, row.retired_at, row.retired_by = "retired", utcnow(), retired_by
    session.flush()
    return get_context_by_id(session=session, context_id=context_id)


def revert_context(*, session: Session, context_id: int, revision: int,
                   reverted_by: str) -> Context:
    """Make an earlier revision's z current again, as a new revision that copies it."""
    old = session.scalar(select(ContextRevisionRow).where(
        ContextRevisionRow.context_id == context_id, ContextRevisionRow.revision == revision))
    if old is None:
        raise NotFoundError(f"context {context_id} has no revision {revision}",
                            context_id=context_id, revision=revision)
    ctx = session.get(ContextRow, context_id)
    assert ctx is not None  # the revision's foreign key guarantees it
    return add_revision(
        session=session, model_version_id=ctx.model_version_id, labels=ctx.labels,
        created_by=reverted_by, new=NewRevision(
            z=tuple(old.z), source=old.source,  # type: ignore[arg-type]
            readout=None if old.readout is None else Readout.model_validate(old.readout),
            support_digests=tuple(old.support_digests), rmse_before=old.rmse_before,
            rmse_after=old.rmse_after, job_id=old.job_id,
            validation=(None if old.validation is None
                        else Validation.model_validate(old.validation)),
            note=f"reverted to revision {revision}"))


def set_context_tag(*, session: Session, context_id: int, key: str, value: str,
                    set_by: str) -> Context:
    """Set a tag on a context (retired ones too); return the context."""
    get_context_by_id(session=session, context_id=context_id)
    put_tag(session, ContextTagRow, "context_id", context_id, key, value, set_by)
    return get_context_by_id(session=session, context_id=context_id)


def delete_context_tag(*, session: Session, context_id: int, key: str) -> Context:
    """Delete a tag of a context; return the context."""
    get_context_by_id(session=session, context_id=context_id)
    drop_tag(session, ContextTagRow, "context_id", context_id, key, f"context {context_id}")
    return get_context_by_id(session=session, context_id=context_id)
