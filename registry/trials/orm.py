"""Table of stored support trials."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import CheckConstraint, Index, String
from sqlalchemy.orm import Mapped, mapped_column

from registry.base import Base

TRIAL_FORMATS = ("parquet", "csv")


class SupportTrialRow(Base):
    """An uploaded trial file; its primary key is the sha256 of its bytes."""

    __tablename__ = "support_trials"
    __table_args__ = (
        CheckConstraint("length(digest) = 64", name="digest_length"),
        CheckConstraint("file_format IN ('parquet', 'csv')", name="format_valid"),
        CheckConstraint("size_bytes >= 0", name="size_nonneg"),
        Index("ix_support_trials_surface_tool", "surface", "tool"),
    )

    digest: Mapped[str] = mapped_column(String(64), primary_key=True)
    filename: Mapped[str] = mapped_column(String(255))
    file_format: Mapped[str] = mapped_column(String(16))
    size_bytes: Mapped[int]
    surface: Mapped[str] = mapped_column(String(64))
    tool: Mapped[str] = mapped_column(String(64))
    n_rows: Mapped[int | None]
    meta: Mapped[dict[str, Any]]
    uploaded_at: Mapped[datetime]
    uploaded_by: Mapped[str] = mapped_column(String(128))
