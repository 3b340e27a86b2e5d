"""Adaptation jobs as the registry hands them out: the job and its typed inputs.

No ORM row leaves the package: ``Job`` is the frozen entity of an ``adaptation_jobs`` row,
``AdaptationInputs`` the typed view of its ``inputs`` JSON.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from registry.errors import InvalidError
from registry.jobs.states import JobState
from registry.labels import Labelled


class TrialFile(BaseModel):
    """How an uploaded support trial was named and how many rows it had."""

    model_config = ConfigDict(frozen=True)

    filename: str
    rows: int | None = None


class AdaptationInputs(BaseModel):
    """A job's inputs, typed: what the runner, the API and the records read.

    Stored as JSON in ``adaptation_jobs.inputs``; ``Job.adaptation`` parses it. ``mode`` is
    the adapter's mode name (``runtime.adapt.Mode``, checked by the app when the job is
    submitted; jobs stored before the gate existed default to "z"). ``margin``: the gate's
    relative margin the job was submitted with (None: the adapter's default); ``gate``:
    False records every fit (the figures are still measured).
    """

    model_config = ConfigDict(frozen=True, extra="ignore")

    model: str = ""
    mode: str = "z"
    k: int = 0
    trials: tuple[str, ...] = Field(default=(), description="support trial digests, in order")
    files: tuple[TrialFile, ...] = ()
    margin: float | None = None
    gate: bool = True

    @field_validator("trials", mode="before")
    @classmethod
    def _digests(cls, value: Any) -> Any:
        # Entries may be digests or mappings with a "digest" (and whatever the caller keeps).
        return trial_digests({"trials": value})

    def filename(self, i: int) -> str:
        """Return the i-th trial's uploaded file name (a digest-based name if none was kept)."""
        return self.files[i].filename if i < len(self.files) else f"{self.trials[i]}.parquet"


class Job(Labelled):
    """An adaptation job as stored; ``labels`` name the context it adapts."""

    id: str
    state: JobState
    model_version_id: int
    inputs: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None
    attempts: int
    max_attempts: int
    worker: str | None
    created_at: datetime
    created_by: str
    updated_at: datetime
    started_at: datetime | None
    heartbeat_at: datetime | None
    finished_at: datetime | None

    @property
    def adaptation(self) -> AdaptationInputs:
        """Return the inputs, typed."""
        return AdaptationInputs.model_validate(self.inputs)


def trial_digests(inputs: dict[str, Any]) -> list[str]:
    """Return the support trial digests listed in a job's ``inputs["trials"]``, in order."""
    trials = inputs.get("trials", [])
    if isinstance(trials, tuple):
        trials = list(trials)
    if not isinstance(trials, list):
        raise InvalidError("inputs['trials'] must be a list of support trials")
    digests = []
    for item in trials:
        digest = item.get("digest") if isinstance(item, dict) else item
        if not isinstance(digest, str):
            raise InvalidError(
                "each entry of inputs['trials'] must be a digest or a mapping with 'digest'",
                entry=repr(item)[:80])
        digests.append(digest)
    return digests
