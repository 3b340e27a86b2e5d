"""Bodies of the model routes: models, versions, tags, alias moves, version deletion."""

from __future__ import annotations

from datetime import datetime

from pydantic import ConfigDict, Field

from app.schemas.base import Schema
from app.serving.signature import base_context
from registry.services import AliasEvent, ModelVersion, RegisteredModel


class ModelPublic(Schema):
    """A registered model name."""

    name: str
    latest_version: int
    aliases: dict[str, int]
    created_at: datetime

    @classmethod
    def of(cls, m: RegisteredModel) -> ModelPublic:
        """Build from the registry entity."""
        return cls(name=m.name, latest_version=m.latest_version, aliases=m.aliases,
                   created_at=m.created_at)


class ArtifactPublic(Schema):
    """One stored file of a version."""

    role: str
    filename: str
    sha256: str
    size_bytes: int


class ModelVersionPublic(Schema):
    """A model version with what a client needs to call it."""

    name: str
    version: int
    ref: str
    status: str
    architecture: str
    window_t: int
    sample_rate_hz: float
    d_z: int
    features: list[str]
    signal_schema: str = Field(description="The name of the version's signal schema.")
    label: dict[str, str] = Field(description="The label it estimates: name and unit.")
    context_labels: list[str] = Field(description="The labels that name a context.")
    base_context: dict[str, str] = Field(description="The regime z₀ stands for.")
    fsr_calibration: list[float]
    metrics: dict[str, float]
    description: str
    aliases: list[str]
    data_digest: str
    artifacts: list[ArtifactPublic]
    created_at: datetime
    created_by: str
    tags: dict[str, str] = Field(default_factory=dict, description="The version's tags.")

    @classmethod
    def of(cls, v: ModelVersion) -> ModelVersionPublic:
        """Build from the registry entity."""
        return cls(name=v.name, version=v.version, ref=v.ref, status=v.status,
                   architecture=v.architecture, window_t=v.window_t,
                   sample_rate_hz=v.sample_rate_hz, d_z=v.d_z,
                   features=[f.name for f in v.features], signal_schema=v.signals.name,
                   label={"name": v.signals.label.name, "unit": v.signals.label.unit},
                   context_labels=list(v.signals.context_labels),
                   base_context=base_context(v),
                   fsr_calibration=list(v.fsr_calibration.coeffs), metrics=v.metrics,
                   description=v.description, aliases=list(v.aliases),
                   data_digest=v.data_digest,
                   artifacts=[ArtifactPublic(**a.model_dump()) for a in v.artifacts],
                   created_at=v.created_at, created_by=v.created_by, tags=v.tags)


class AliasMove(Schema):
    """``PUT /models/{name}/aliases/{alias}``: point an alias at a version or roll it back.

    A move to a version that lacks contexts the alias's version serves is refused (409,
    ``details.missing`` lists them) unless ``readapt`` rebuilds them onto it first from
    their stored support trials (the gated adapter) or ``force`` moves it anyway.
    """

    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "examples": [{"version": 2, "note": "promote after validation", "readapt": True},
                     {"rollback": True, "note": "v2 drifted"}]})

    version: int | None = Field(default=None, ge=1)
    rollback: bool = False
    note: str = Field(default="", max_length=1000)
    readapt: bool = Field(default=False, description="Re-adapt the contexts the version "
                                                     "lacks before moving (version only).")
    force: bool = Field(default=False, description="Move even if contexts would be lost "
                                                   "(those regimes are then served with z₀).")


class ReadaptPublic(Schema):
    """What re-adapting one context before an alias move did."""

    context_key: str
    labels: dict[str, str]
    status: str
    reason: str


class TagValue(Schema):
    """``PUT .../tags/{key}``: the tag's value."""

    value: str = Field(max_length=5000, examples=["validated on lab-3 recordings"])


class TagsPublic(Schema):
    """A version's tags after a change."""

    tags: dict[str, str]


class VersionDeletionPublic(Schema):
    """What ``DELETE /models/{name}/versions/{version}`` removed."""

    name: str
    version: int
    contexts: int
    jobs: int
    deleted_at: datetime
    deleted_by: str


class AliasEventPublic(Schema):
    """One recorded move of an alias."""

    alias: str
    action: str
    from_version: int | None
    to_version: int | None
    moved_at: datetime
    moved_by: str
    note: str
    readapted: list[ReadaptPublic] = Field(
        default_factory=list, description="With readapt: what happened to each context.")

    @classmethod
    def of(cls, e: AliasEvent, readapted: list[ReadaptPublic] | None = None
           ) -> AliasEventPublic:
        """Build from the registry entity."""
        return cls(alias=e.alias, action=e.action, from_version=e.from_version,
                   to_version=e.to_version, moved_at=e.moved_at, moved_by=e.moved_by,
                   note=e.note, readapted=readapted or [])
