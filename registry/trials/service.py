"""Services for support trials: store (deduplicated), look up, load verified bytes."""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from pathlib import PurePath
from typing import Any, Literal

from sqlalchemy import select
from sqlalchemy.orm import Session

from registry.artifacts import ArtifactStore
from registry.base import check_key, check_sha256, utcnow
from registry.db import insert_ignore
from registry.errors import InvalidError, NotFoundError
from registry.models.entities import Entity
from registry.trials.orm import SupportTrialRow

TrialFormat = Literal["parquet", "csv"]


class SupportTrial(Entity):
    """A stored support trial's record (its bytes are in the artifact store)."""

    digest: str
    filename: str
    file_format: TrialFormat
    size_bytes: int
    surface: str
    tool: str
    n_rows: int | None
    meta: dict[str, Any]
    uploaded_at: datetime
    uploaded_by: str


def _entity(row: SupportTrialRow) -> SupportTrial:
    return SupportTrial(
        digest=row.digest, filename=row.filename, file_format=row.file_format,  # type: ignore[arg-type]
        size_bytes=row.size_bytes, surface=row.surface, tool=row.tool, n_rows=row.n_rows,
        meta=row.meta, uploaded_at=row.uploaded_at, uploaded_by=row.uploaded_by)


def store_support_trial(*, session: Session, store: ArtifactStore, data: bytes, filename: str,
                        surface: str, tool: str, uploaded_by: str, n_rows: int | None = None,
                        meta: dict[str, Any] | None = None) -> SupportTrial:
    """Store an uploaded trial file once by digest; a re-upload returns the first record."""
    check_key(surface, what="surface")
    check_key(tool, what="tool")
    if not data:
        raise InvalidError(f"support trial {filename!r} is empty", filename=filename)
    suffix = PurePath(filename).suffix.lower().lstrip(".")
    if suffix not in ("parquet", "csv"):
        raise InvalidError(
            f"support trial {filename!r} must end in .parquet or .csv", filename=filename)
    digest = store.put(data)
    insert_ignore(session, SupportTrialRow.__table__, {
        "digest": digest, "filename": PurePath(filename).name[:255], "file_format": suffix,
        "size_bytes": len(data), "surface": surface, "tool": tool, "n_rows": n_rows,
        "meta": meta or {}, "uploaded_at": utcnow(), "uploaded_by": uploaded_by,
    }, ("digest",))
    return get_support_trial(session=session, digest=digest)


def get_support_trial(*, session: Session, digest: str) -> SupportTrial:
    """Return a stored trial's record by digest."""
    check_sha256(digest, what="support trial digest")
    row = session.get(SupportTrialRow, digest)
    if row is None:
        raise NotFoundError(f"no support trial with digest {digest}", digest=digest)
    return _entity(row)


def find_support_trials(*, session: Session, digests: Iterable[str]) -> dict[str, SupportTrial]:
    """Return the stored records among these digests, keyed by digest (missing ones absent)."""
    wanted = list(dict.fromkeys(digests))
    rows = session.scalars(select(SupportTrialRow).where(SupportTrialRow.digest.in_(wanted)))
    return {r.digest: _entity(r) for r in rows}


def list_support_trials(*, session: Session, surface: str | None = None,
                        tool: str | None = None) -> list[SupportTrial]:
    """Return stored trials, optionally of one surface and/or tool, newest first."""
    query = select(SupportTrialRow)
    if surface is not None:
        query = query.where(SupportTrialRow.surface == surface)
    if tool is not None:
        query = query.where(SupportTrialRow.tool == tool)
    rows = session.scalars(query.order_by(SupportTrialRow.uploaded_at.desc(),
                                          SupportTrialRow.digest))
    return [_entity(r) for r in rows]


def load_support_trial(*, session: Session, store: ArtifactStore, digest: str) -> bytes:
    """Return a stored trial's bytes, verified against its digest."""
    get_support_trial(session=session, digest=digest)
    return store.get(digest)
