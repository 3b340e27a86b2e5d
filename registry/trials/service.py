"""Services for support trials: store (deduplicated), look up, load verified bytes."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from datetime import datetime
from pathlib import PurePath
from typing import Any, Literal

from sqlalchemy import select
from sqlalchemy.orm import Session

from registry.artifacts import ArtifactStore
from registry.base import check_sha256, utcnow
from registry.db import insert_ignore
from registry.errors import InvalidError, NotFoundError
from registry.labels import (
    Labelled,
    check_label_syntax,
    label_clauses,
    label_filter,
    required_labels,
)
from registry.trials.orm import SupportTrialRow

TrialFormat = Literal["parquet", "csv"]


class SupportTrial(Labelled):
    """A stored support trial's record (its bytes are in the artifact store)."""

    digest: str
    filename: str
    file_format: TrialFormat
    size_bytes: int
    n_rows: int | None
    meta: dict[str, Any]
    uploaded_at: datetime
    uploaded_by: str


def _entity(row: SupportTrialRow) -> SupportTrial:
    return SupportTrial(
        digest=row.digest, filename=row.filename, file_format=row.file_format,  # type: ignore[arg-type]
        size_bytes=row.size_bytes, labels=row.labels, context_key=row.context_key,
        n_rows=row.n_rows,
        meta=row.meta, uploaded_at=row.uploaded_at, uploaded_by=row.uploaded_by)


def store_support_trial(*, session: Session, store: ArtifactStore, data: bytes, filename: str,
                        uploaded_by: str, labels: Mapping[str, str] | None = None,
                        surface: str | None = None, tool: str | None = None,
                        n_rows: int | None = None,
                        meta: dict[str, Any] | None = None) -> SupportTrial:
    """Store an uploaded trial file once by digest; a re-upload returns the first record.

    ``labels`` (or the swab's ``surface`` and ``tool``) name the regime it was recorded in;
    a trial belongs to no version, so they are checked for syntax only, in the given order.
    """
    context, key = check_label_syntax(required_labels(labels=labels, surface=surface,
                                                      tool=tool), what="support trial")
    if not data:
        raise InvalidError(f"support trial {filename!r} is empty", filename=filename)
    suffix = PurePath(filename).suffix.lower().lstrip(".")
    if suffix not in ("parquet", "csv"):
        raise InvalidError(
            f"support trial {filename!r} must end in .parquet or .csv", filename=filename)
    digest = store.put(data)
    insert_ignore(session, SupportTrialRow.__table__, {
        "digest": digest, "filename": PurePath(filename).name[:255], "file_format": suffix,
        "size_bytes": len(data), "labels": context, "context_key": key, "n_rows": n_rows,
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


def list_support_trials(*, session: Session, labels: Mapping[str, str] | None = None,
                        surface: str | None = None,
                        tool: str | None = None) -> list[SupportTrial]:
    """Return stored trials, newest first, optionally with some labels (e.g. one surface)."""
    wanted = label_filter(labels=labels, surface=surface, tool=tool)
    query = select(SupportTrialRow).where(*label_clauses(SupportTrialRow.labels, wanted))
    rows = session.scalars(query.order_by(SupportTrialRow.uploaded_at.desc(),
                                          SupportTrialRow.digest))
    return [_entity(r) for r in rows]


def load_support_trial(*, session: Session, store: ArtifactStore, digest: str) -> bytes:
    """Return a stored trial's bytes, verified against its digest."""
    get_support_trial(session=session, digest=digest)
    return store.get(digest)
