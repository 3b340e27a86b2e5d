"""Plain, frozen entities of the context bank."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import Field

from registry.contexts.records import Readout, Validation
from registry.labels import Labelled
from registry.models.entities import Entity

RevisionSource = Literal["pretrained", "adapted", "imported"]
ContextStatus = Literal["active", "retired"]


class ContextRevision(Entity):
    """One stored value of a context vector z."""

    id: int
    context_id: int
    revision: int
    is_current: bool
    source: RevisionSource
    z: tuple[float, ...]
    readout: Readout | None
    support_digests: tuple[str, ...]
    rmse_before: float | None
    rmse_after: float | None
    # The validation gate's figures when it was adapted: leave-one-trial-out RMSE [ADC]
    # of z₀, the revision it replaced, z-only and z + readout, the folds and the margin.
    validation: Validation | None = None
    job_id: str | None
    note: str
    created_at: datetime
    created_by: str


class Context(Labelled):
    """A context key with its current revision (always one: ``current`` is never None).

    ``labels`` name the regime by the version's context labels (``surface`` and ``tool``
    for the swab, read as properties too); ``context_key`` is their canonical string.
    """

    id: int
    model_version_id: int
    model_name: str
    model_version: int
    status: ContextStatus
    current_revision: int
    created_at: datetime
    created_by: str
    retired_at: datetime | None
    retired_by: str | None
    current: ContextRevision
    tags: dict[str, str] = Field(default_factory=dict)

    @property
    def z(self) -> tuple[float, ...]:
        """Return the current revision's z."""
        return self.current.z


class NewRevision(Entity):
    """What a caller supplies to record a context revision."""

    z: tuple[float, ...]
    source: RevisionSource = "adapted"
    readout: Readout | None = None
    support_digests: tuple[str, ...] = ()
    rmse_before: float | None = None
    rmse_after: float | None = None
    validation: Validation | None = None
    job_id: str | None = None
    note: str = ""
