"""Table of adaptation jobs."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import CheckConstraint, ForeignKey, Index, String, Text
from sqlalchemy.orm import Mapped, mapped_column

from registry.base import Base
from registry.models import orm as _models_orm  # noqa: F401 (target of the foreign key)

JOB_STATES = ("queued", "running", "succeeded", "rejected", "failed", "cancelled")
FINAL_JOB_STATES = ("succeeded", "rejected", "failed", "cancelled")


class AdaptationJobRow(Base):
    """One adaptation request and what became of it."""

    __tablename__ = "adaptation_jobs"
    __table_args__ = (
        CheckConstraint("state IN (" + ", ".join(f"'{s}'" for s in JOB_STATES) + ")",
                        name="state_valid"),
        CheckConstraint("attempts >= 0", name="attempts_nonneg"),
        CheckConstraint("max_attempts >= 1", name="max_attempts_positive"),
        CheckConstraint("state <> 'running' OR started_at IS NOT NULL", name="running_started"),
        CheckConstraint(
            "(state IN (" + ", ".join(f"'{s}'" for s in FINAL_JOB_STATES)
            + ")) = (finished_at IS NOT NULL)", name="finished_when_final"),
        Index("ix_adaptation_jobs_state_created_at", "state", "created_at"),
    )

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    state: Mapped[str] = mapped_column(String(16), default="queued")
    model_version_id: Mapped[int] = mapped_column(
        ForeignKey("model_versions.id", ondelete="CASCADE"))
    # The context the job adapts: checked against the version's schema, and its key.
    labels: Mapped[dict[str, Any]]
    context_key: Mapped[str] = mapped_column(String(512))
    inputs: Mapped[dict[str, Any]]
    result: Mapped[dict[str, Any] | None]
    error: Mapped[str | None] = mapped_column(Text)
    attempts: Mapped[int] = mapped_column(default=0)
    max_attempts: Mapped[int] = mapped_column(default=3)
    worker: Mapped[str | None] = mapped_column(String(128))
    created_at: Mapped[datetime]
    created_by: Mapped[str] = mapped_column(String(128))
    updated_at: Mapped[datetime]
    started_at: Mapped[datetime | None]
    heartbeat_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
