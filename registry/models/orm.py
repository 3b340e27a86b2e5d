"""Tables of registered models, versions, artifacts, aliases and alias moves."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    CheckConstraint,
    ForeignKey,
    ForeignKeyConstraint,
    Index,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column, relationship

from registry.base import Base

VERSION_STATUSES = ("ready", "archived")
ALIAS_ACTIONS = ("set", "rollback", "delete")


class RegisteredModelRow(Base):
    """A model name; ``latest_version`` is the counter new versions are numbered from."""

    __tablename__ = "registered_models"
    __table_args__ = (CheckConstraint("latest_version >= 0", name="latest_version_nonneg"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(128), unique=True)
    latest_version: Mapped[int] = mapped_column(default=0)
    created_at: Mapped[datetime]


class ModelVersionRow(Base):
    """One immutable backbone: its metadata; the ONNX files live in model_artifacts."""

    __tablename__ = "model_versions"
    __table_args__ = (
        UniqueConstraint("model_id", "version"),
        CheckConstraint("version >= 1", name="version_positive"),
        CheckConstraint("window_t >= 1", name="window_positive"),
        CheckConstraint("sample_rate_hz > 0", name="sample_rate_positive"),
        CheckConstraint("d_z >= 0", name="d_z_nonneg"),
        CheckConstraint(
            "status IN (" + ", ".join(f"'{s}'" for s in VERSION_STATUSES) + ")",
            name="status_valid"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    model_id: Mapped[int] = mapped_column(ForeignKey("registered_models.id", ondelete="CASCADE"))
    version: Mapped[int]
    status: Mapped[str] = mapped_column(String(16), default="ready")
    architecture: Mapped[str] = mapped_column(String(64))
    config: Mapped[dict[str, Any]]
    features: Mapped[list[Any]]
    window_t: Mapped[int]
    sample_rate_hz: Mapped[float]
    normalisation: Mapped[dict[str, Any]]
    fsr_calibration: Mapped[dict[str, Any]]
    d_z: Mapped[int]
    data_digest: Mapped[str] = mapped_column(String(64))
    metrics: Mapped[dict[str, Any]]
    extra: Mapped[dict[str, Any]]
    description: Mapped[str] = mapped_column(Text, default="")
    # signals.SignalSchema.to_dict() of what the model reads (the swab's for older versions)
    # and the regime its z₀ stands for; contexts of the version are checked against both.
    signal_schema: Mapped[dict[str, Any]]
    base_context: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime]
    created_by: Mapped[str] = mapped_column(String(128))

    model: Mapped[RegisteredModelRow] = relationship(lazy="joined", innerjoin=True)
    artifacts: Mapped[list[ModelArtifactRow]] = relationship(
        lazy="selectin", order_by="ModelArtifactRow.role", cascade="all, delete-orphan")


class ModelArtifactRow(Base):
    """One file of a version (role ``model`` is the ONNX graph), named by its sha256."""

    __tablename__ = "model_artifacts"
    __table_args__ = (
        UniqueConstraint("model_version_id", "role"),
        CheckConstraint("length(sha256) = 64", name="sha256_length"),
        CheckConstraint("size_bytes >= 0", name="size_nonneg"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    model_version_id: Mapped[int] = mapped_column(
        ForeignKey("model_versions.id", ondelete="CASCADE"))
    role: Mapped[str] = mapped_column(String(32))
    sha256: Mapped[str] = mapped_column(String(64))
    size_bytes: Mapped[int]
    filename: Mapped[str] = mapped_column(String(255))


class ModelAliasRow(Base):
    """A mutable pointer ``name@alias`` to one version of the same model."""

    __tablename__ = "model_aliases"
    __table_args__ = (
        UniqueConstraint("model_id", "alias"),
        # The composite key makes it impossible to point an alias at another model's version.
        ForeignKeyConstraint(
            ["model_id", "version"], ["model_versions.model_id", "model_versions.version"]),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    model_id: Mapped[int] = mapped_column(ForeignKey("registered_models.id", ondelete="CASCADE"))
    alias: Mapped[str] = mapped_column(String(128))
    version: Mapped[int]
    updated_at: Mapped[datetime]
    updated_by: Mapped[str] = mapped_column(String(128))


class AliasEventRow(Base):
    """One move of an alias (append-only): who, when, from which version to which.

    No foreign key on the versions: the history keeps a move to a version since deleted
    (``model_version_deletions`` says when and by whom).
    """

    __tablename__ = "alias_events"
    __table_args__ = (
        CheckConstraint(
            "action IN (" + ", ".join(f"'{a}'" for a in ALIAS_ACTIONS) + ")",
            name="action_valid"),
        CheckConstraint(
            "(action = 'delete') = (to_version IS NULL)", name="delete_has_no_target"),
        Index("ix_alias_events_model_id_alias", "model_id", "alias", "id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    model_id: Mapped[int] = mapped_column(ForeignKey("registered_models.id", ondelete="CASCADE"))
    alias: Mapped[str] = mapped_column(String(128))
    action: Mapped[str] = mapped_column(String(16))
    from_version: Mapped[int | None]
    to_version: Mapped[int | None]
    moved_at: Mapped[datetime]
    moved_by: Mapped[str] = mapped_column(String(128))
    note: Mapped[str] = mapped_column(Text, default="")


class ModelVersionTagRow(Base):
    """A tag of a version (MLflow's model version tags): one value per key, mutable."""

    __tablename__ = "model_version_tags"
    __table_args__ = (UniqueConstraint("model_version_id", "key"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    model_version_id: Mapped[int] = mapped_column(
        ForeignKey("model_versions.id", ondelete="CASCADE"))
    key: Mapped[str] = mapped_column(String(250))
    value: Mapped[str] = mapped_column(Text, default="")
    updated_at: Mapped[datetime]
    updated_by: Mapped[str] = mapped_column(String(128))


class ModelVersionDeletionRow(Base):
    """The record of a deleted version: its number is never reused, its history stays.

    While a version's row is being deleted in the same transaction, this row is what lets
    the append-only trigger of ``context_revisions`` delete that version's revisions.
    """

    __tablename__ = "model_version_deletions"
    __table_args__ = (UniqueConstraint("model_id", "version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    model_id: Mapped[int] = mapped_column(ForeignKey("registered_models.id", ondelete="CASCADE"))
    version: Mapped[int]
    contexts: Mapped[int] = mapped_column(default=0)
    jobs: Mapped[int] = mapped_column(default=0)
    deleted_at: Mapped[datetime]
    deleted_by: Mapped[str] = mapped_column(String(128))
    note: Mapped[str] = mapped_column(Text, default="")
