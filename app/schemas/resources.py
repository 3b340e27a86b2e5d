"""Bodies of the resource routes: contexts and adaptations (models: app/schemas/models.py)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import ConfigDict, Field

from app.schemas.base import Schema
from app.schemas.models import (  # the model bodies, importable from here as before
    AliasEventPublic,
    AliasMove,
    ArtifactPublic,
    ModelPublic,
    ModelVersionPublic,
    ReadaptPublic,
    TagsPublic,
    TagValue,
    VersionDeletionPublic,
)
from registry.services import AdaptationInputs, Context, ContextRevision, Job

__all__ = [
    "AdaptationPublic", "AliasEventPublic", "AliasMove", "ArtifactPublic", "ContextPublic",
    "JobState", "ModelPublic", "ModelVersionPublic", "ReadaptPublic", "RevisionPublic",
    "Schema", "TagValue", "TagsPublic", "TrialPublic", "ValidationPublic",
    "VersionDeletionPublic",
]


class ValidationPublic(Schema):
    """The adaptation gate's leave-one-trial-out RMSE [ADC] on the job's support trials."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    z0: float = Field(description="The baseline z₀ (nothing fitted, so out of sample).")
    current: float | None = Field(description="The revision served before the job (none: "
                                              "no context yet).")
    z: float | None = Field(description="z only, fitted on K−1 trials, scored on the one "
                                        "left out, pooled over the K folds.")
    z_readout: float | None = Field(alias="z+readout",
                                    description="z and an own readout, the same way.")
    folds: int
    margin: float = Field(description="How much better than z₀ and the current revision "
                                      "(fraction of RMSE) a new revision must be.")
    current_trials: int = Field(default=0, description="Support trials `current` is scored "
                                "on: those it was not fitted on (all, if none).")
    new_on_current_trials: float | None = Field(
        default=None, description="The new fit's held-out RMSE on those same trials.")

    @classmethod
    def parse(cls, doc: dict[str, Any] | None) -> ValidationPublic | None:
        """Build from the stored figures (None when the job or revision has none)."""
        return cls.model_validate(doc) if doc else None


class RevisionPublic(Schema):
    """One revision of a context vector."""

    revision: int
    is_current: bool
    source: str
    z: list[float]
    has_readout: bool
    support_digests: list[str]
    rmse_before: float | None
    rmse_after: float | None
    validation: ValidationPublic | None = None
    job_id: str | None
    note: str
    created_at: datetime
    created_by: str

    @classmethod
    def of(cls, r: ContextRevision) -> RevisionPublic:
        """Build from the registry entity."""
        return cls(revision=r.revision, is_current=r.is_current, source=r.source, z=list(r.z),
                   has_readout=bool(r.readout), support_digests=list(r.support_digests),
                   rmse_before=r.rmse_before, rmse_after=r.rmse_after,
                   validation=ValidationPublic.parse(
                       None if r.validation is None else r.validation.to_json()),
                   job_id=r.job_id,
                   note=r.note, created_at=r.created_at, created_by=r.created_by)


class ContextPublic(Schema):
    """A context of a model version with its current revision.

    ``labels`` name it by the version's context labels; ``surface`` and ``tool`` are the
    swab's two (null for other schemas).
    """

    id: int
    model: str
    labels: dict[str, str]
    context_key: str
    surface: str | None
    tool: str | None
    status: str
    revision: int | None
    current: RevisionPublic | None
    created_at: datetime
    retired_at: datetime | None
    tags: dict[str, str] = Field(default_factory=dict)

    @classmethod
    def of(cls, c: Context) -> ContextPublic:
        """Build from the registry entity."""
        return cls(id=c.id, model=f"{c.model_name}@{c.model_version}", labels=c.labels,
                   context_key=c.context_key, surface=c.surface, tool=c.tool, status=c.status,
                   revision=c.current.revision, current=RevisionPublic.of(c.current),
                   created_at=c.created_at, retired_at=c.retired_at, tags=c.tags)


JobState = Literal["queued", "running", "succeeded", "rejected", "failed", "cancelled"]


class TrialPublic(Schema):
    """A support trial of a job."""

    filename: str
    digest: str
    rows: int | None


def _trials(inputs: AdaptationInputs) -> list[TrialPublic]:
    files = inputs.files
    return [TrialPublic(digest=d, filename=files[i].filename if i < len(files) else "",
                        rows=files[i].rows if i < len(files) else None)
            for i, d in enumerate(inputs.trials)]


class AdaptationPublic(Schema):
    """An adaptation job: its state and, once done, the fit and the new revision."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "id": "3f2a…", "state": "succeeded", "model": "tipforce-lstm@1",
        "labels": {"surface": "steel", "tool": "hard"},
        "context_key": "surface=steel,tool=hard", "surface": "steel",
        "tool": "hard", "mode": "z", "k": 5, "attempts": 1, "rmse_before": 61.2,
        "rmse_after": 18.4, "context_id": 4, "revision": 1}]})

    id: str
    state: JobState
    model: str
    labels: dict[str, str] = Field(description="The context's labels.")
    context_key: str
    surface: str | None = Field(description="The swab's surface (null for other schemas).")
    tool: str | None = Field(description="The swab's tool (null for other schemas).")
    mode: str
    k: int
    trials: list[TrialPublic]
    attempts: int
    max_attempts: int
    error: str | None
    rmse_before: float | None = Field(
        description="In-sample RMSE [ADC] of z₀ on all K support trials.")
    rmse_after: float | None = Field(
        description="In-sample RMSE [ADC] of the fit on the same K trials (it saw them).")
    cv_rmse_before: float | None = Field(
        default=None, description="Leave-one-trial-out RMSE [ADC] of z₀ on the K support "
                                  "trials (z₀ is fitted on nothing: the same figure).")
    cv_rmse_after: float | None = Field(
        default=None, description="Leave-one-trial-out RMSE [ADC] of the chosen fit on the "
                                  "same trials: what the gate compares with cv_rmse_before.")
    decision: Literal["accepted", "rejected"] | None = Field(
        default=None, description="The validation gate's decision (state `rejected`: the "
                                  "context stayed as it was).")
    reason: str | None = Field(default=None, description="Why, with the figures.")
    fit_mode: str | None = Field(default=None, description="The fit mode used (`auto` "
                                                           "picks z or z+readout by CV).")
    validation: ValidationPublic | None = None
    context_id: int | None
    revision: int | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    created_by: str

    @classmethod
    def of(cls, j: Job) -> AdaptationPublic:
        """Build from the registry entity."""
        res: dict[str, Any] = j.result or {}
        inputs = j.adaptation
        return cls(id=j.id, state=j.state, model=inputs.model, labels=j.labels,
                   context_key=j.context_key, surface=j.surface, tool=j.tool,
                   mode=inputs.mode, k=inputs.k,
                   trials=_trials(inputs),
                   attempts=j.attempts, max_attempts=j.max_attempts, error=j.error,
                   rmse_before=res.get("rmse_before"), rmse_after=res.get("rmse_after"),
                   cv_rmse_before=(res.get("validation") or {}).get("z0"),
                   cv_rmse_after=(res.get("validation") or {}).get(res.get("mode") or "z"),
                   decision=res.get("decision", "accepted" if j.state == "succeeded" else None),
                   reason=res.get("reason"), fit_mode=res.get("mode"),
                   validation=ValidationPublic.parse(res.get("validation")),
                   context_id=res.get("context_id"), revision=res.get("revision"),
                   created_at=j.created_at, started_at=j.started_at,
                   finished_at=j.finished_at, created_by=j.created_by)
