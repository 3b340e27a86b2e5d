"""Deleting a version with its contexts and jobs (MLflow's delete_model_version).

Refused while an alias points at the version. The version's number is never reused (the
model's counter stays), its alias history stays (alias_events has no foreign key on the
versions), and ``model_version_deletions`` records who deleted it and when. Its support
trials stay too: they belong to no version and may serve a re-adaptation of another.
"""

from __future__ import annotations

import logging

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from registry.base import utcnow
from registry.contexts.orm import ContextRevisionRow, ContextRow
from registry.errors import ConflictError, NotFoundError
from registry.jobs.orm import AdaptationJobRow
from registry.models.entities import VersionDeletion
from registry.models.orm import (
    ModelAliasRow,
    ModelVersionDeletionRow,
    ModelVersionRow,
    RegisteredModelRow,
)

log = logging.getLogger(__name__)


def delete_version(*, session: Session, name: str, version: int, deleted_by: str,
                   note: str = "") -> VersionDeletion:
    """Delete a version, its contexts (with their revisions and tags) and its jobs."""
    # The model row's lock orders this against alias moves (registry.models.aliases).
    model = session.scalar(select(RegisteredModelRow).where(RegisteredModelRow.name == name)
                           .with_for_update())
    if model is None:
        raise NotFoundError(f"no model named {name!r}", name=name)
    row = session.scalar(select(ModelVersionRow).where(
        ModelVersionRow.model_id == model.id, ModelVersionRow.version == version))
    if row is None:
        raise NotFoundError(f"model {name!r} has no version {version}", name=name,
                            version=version)
    aliases = sorted(session.scalars(select(ModelAliasRow.alias).where(
        ModelAliasRow.model_id == model.id, ModelAliasRow.version == version)))
    if aliases:
        shown = ", ".join(f"@{a}" for a in aliases)
        raise ConflictError(
            f"{name}@{version} is what {shown} point(s) at; move or delete those aliases "
            f"first (`tipforce models alias {name} ALIAS VERSION` or `--delete`)",
            aliases=aliases, name=name, version=version)
    context_ids = list(session.scalars(select(ContextRow.id)
                                       .where(ContextRow.model_version_id == row.id)))
    jobs = int(session.scalar(select(func.count()).select_from(AdaptationJobRow)
                              .where(AdaptationJobRow.model_version_id == row.id)) or 0)
    now = utcnow()
    # Written first: the append-only trigger of context_revisions lets a revision go only
    # while this record of its version's deletion exists.
    session.add(ModelVersionDeletionRow(model_id=model.id, version=version,
                                        contexts=len(context_ids), jobs=jobs, deleted_at=now,
                                        deleted_by=deleted_by, note=note))
    session.flush()
    if context_ids:
        session.execute(delete(ContextRevisionRow)
                        .where(ContextRevisionRow.context_id.in_(context_ids))
                        .execution_options(synchronize_session=False))
        session.execute(delete(ContextRow).where(ContextRow.id.in_(context_ids))
                        .execution_options(synchronize_session=False))
    session.execute(delete(AdaptationJobRow).where(AdaptationJobRow.model_version_id == row.id)
                    .execution_options(synchronize_session=False))
    session.delete(row)  # its artifacts (ORM cascade) and tags (ON DELETE CASCADE) with it
    session.flush()
    log.info("deleted %s@%d with %d context(s) and %d job(s) by %s", name, version,
             len(context_ids), jobs, deleted_by)
    return VersionDeletion(name=name, version=version, contexts=len(context_ids), jobs=jobs,
                           deleted_at=now, deleted_by=deleted_by, note=note)
