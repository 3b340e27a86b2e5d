"""Table of stored support trials."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import CheckConstraint, Index, String
from sqlalchemy.orm import Mapped, mapped_column

from registry.base import Base
from signals.schema import format_key

TRIAL_FORMATS = ("parquet", "csv")


class SupportTrialRow(Base):
    """An uploaded trial file; its primary key is the sha256 of its bytes."""

    __tablename__ = "support_trials"
    __table_args__ = (
        CheckConstraint("length(digest) = 64", name="digest_length"),
        CheckConstraint("file_format IN ('parquet', 'csv')", name="format_valid"),
        CheckConstraint("size_bytes >= 0", name="size_nonneg"),
        Index("ix_support_trials_context_key", "context_key"),
    )

    digest: Mapped[str] = mapped_column(String(64), primary_key=True)
    filename: Mapped[str] = mapped_column(String(255))
    file_format: Mapped[str] = mapped_column(String(16))
    size_bytes: Mapped[int]
    # The regime it was recorded in: labels checked for syntax only (a trial is tied to no
    # version, so to no schema), and their key in the order given.
    labels: Mapped[dict[str, Any]]
    context_key: Mapped[str] = mapped_column(String(512))
    n_rows: Mapped[int | None]
    meta: Mapped[dict[str, Any]]
    uploaded_at: Mapped[datetime]
    uploaded_by: Mapped[str] = mapped_column(String(128))

    def __init__(self, *, surface: str | None = None, tool: str | None = None,
                 **kwargs: Any) -> None:
        # Rows built by code written for the swab pass surface= and tool=: their labels.
        if surface is not None and tool is not None and "labels" not in kwargs:
            kwargs["labels"] = {"surface": surface, "tool": tool}
            kwargs.setdefault("context_key", format_key(kwargs["labels"]))
        elif surface is not None or tool is not None:
            raise TypeError("give a support trial's labels, or both surface and tool")
        super().__init__(**kwargs)
