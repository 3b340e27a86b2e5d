"""Tables of contexts and their revisions."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    CheckConstraint,
    ForeignKey,
    ForeignKeyConstraint,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column

from registry.base import Base

# Tables this module's foreign keys name must be on the metadata before mappers configure.
from registry.jobs import orm as _jobs_orm  # noqa: F401
from registry.models import orm as _models_orm  # noqa: F401

CONTEXT_STATUSES = ("active", "retired")
REVISION_SOURCES = ("pretrained", "adapted", "imported")


def _in(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN (" + ", ".join(f"'{v}'" for v in values) + ")"


class ContextRow(Base):
    """A context key: one (model version, context labels); its z lives in revisions.

    ``labels`` is the context checked against the version's signal schema, in the schema's
    label order; ``context_key`` its canonical string (``surface=wood,tool=standard``), on
    which the key is unique.

    ``current_revision`` points at exactly one revision of this context (a composite
    foreign key, checked at commit so a revision and the pointer can be written in one
    transaction). The current revision is always the latest: going back to an older z is
    a new revision that copies it, so the history stays append-only.
    """

    __tablename__ = "contexts"
    __table_args__ = (
        UniqueConstraint("model_version_id", "context_key"),
        CheckConstraint(_in("status", CONTEXT_STATUSES), name="status_valid"),
        CheckConstraint("(status = 'retired') = (retired_at IS NOT NULL)",
                        name="retired_has_time"),
        ForeignKeyConstraint(
            ["id", "current_revision"],
            ["context_revisions.context_id", "context_revisions.revision"],
            deferrable=True, initially="DEFERRED", use_alter=True),
    )

    # Explicit: as part of the pointer's composite foreign key it is no longer "auto".
    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    model_version_id: Mapped[int] = mapped_column(
        ForeignKey("model_versions.id", ondelete="CASCADE"))
    labels: Mapped[dict[str, Any]]
    context_key: Mapped[str] = mapped_column(String(512))
    status: Mapped[str] = mapped_column(String(16), default="active")
    # Incrementing it takes the row lock that orders concurrent writers of this context.
    current_revision: Mapped[int] = mapped_column(default=0)
    created_at: Mapped[datetime]
    created_by: Mapped[str] = mapped_column(String(128))
    retired_at: Mapped[datetime | None]
    retired_by: Mapped[str | None] = mapped_column(String(128))


class ContextRevisionRow(Base):
    """One value of a context's z, with where it came from and how well it fitted."""

    __tablename__ = "context_revisions"
    __table_args__ = (
        UniqueConstraint("context_id", "revision"),
        CheckConstraint("revision >= 1", name="revision_positive"),
        CheckConstraint(_in("source", REVISION_SOURCES), name="source_valid"),
        CheckConstraint("rmse_before IS NULL OR rmse_before >= 0", name="rmse_before_nonneg"),
        CheckConstraint("rmse_after IS NULL OR rmse_after >= 0", name="rmse_after_nonneg"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    context_id: Mapped[int] = mapped_column(ForeignKey("contexts.id", ondelete="CASCADE"))
    revision: Mapped[int]
    source: Mapped[str] = mapped_column(String(16))
    z: Mapped[list[float]]
    readout: Mapped[dict[str, Any] | None]
    support_digests: Mapped[list[str]]
    rmse_before: Mapped[float | None]
    rmse_after: Mapped[float | None]
    validation: Mapped[dict[str, Any] | None]
    job_id: Mapped[str | None] = mapped_column(
        String(32), ForeignKey("adaptation_jobs.id", ondelete="SET NULL"))
    note: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime]
    created_by: Mapped[str] = mapped_column(String(128))


class ContextTagRow(Base):
    """A tag of a context (as MLflow tags a version): one value per key, mutable."""

    __tablename__ = "context_tags"
    __table_args__ = (UniqueConstraint("context_id", "key"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    context_id: Mapped[int] = mapped_column(ForeignKey("contexts.id", ondelete="CASCADE"))
    key: Mapped[str] = mapped_column(String(250))
    value: Mapped[str] = mapped_column(Text, default="")
    updated_at: Mapped[datetime]
    updated_by: Mapped[str] = mapped_column(String(128))
