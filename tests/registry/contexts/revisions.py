"""Revisions with every field set, and the fields a copy of one (revert, import) must keep."""

from __future__ import annotations

from typing import Any

from registry.contexts.entities import ContextRevision, NewRevision
from registry.contexts.records import Readout, Validation
from registry.db import Database
from registry.jobs.service import enqueue_job
from registry.models.entities import ModelVersion

from ..factories import digest_of

#: The gate's figures with none left at its default.
VALIDATION = Validation(z0=41.5, current=30.25, z=12.25, z_readout=11.5, folds=3, margin=0.03,
                        current_trials=2, new_on_current_trials=10.75)
#: A context's own readout, with its conformal interval.
READOUT = Readout(w=(0.5, -0.25, 1.0), b=2.5, interval_adc=24.0)
DIGESTS = (digest_of("trial b"), digest_of("trial a"))  # stored in the order given

#: What a revision holds beyond its number, pointer and who/when: a revert copies each.
COPIED = ("z", "source", "readout", "support_digests", "rmse_before", "rmse_after",
          "validation", "job_id")


def job_id(db: Database, version: ModelVersion) -> str:
    """Queue an adaptation job of the swab's steel/soft context and return its id."""
    with db.write() as s:
        return enqueue_job(session=s, model_version_id=version.id, surface="steel",
                           tool="soft", inputs={}, created_by="ann").id


def full_revision(**overrides: Any) -> NewRevision:
    """Return a new revision with every field set (none at its default)."""
    fields: dict[str, Any] = {
        "z": (1.5, -2.0, 0.25, 4.0), "source": "pretrained", "readout": READOUT,
        "support_digests": DIGESTS, "rmse_before": 30.5, "rmse_after": 9.25,
        "validation": VALIDATION, "job_id": None, "note": "first fit"}
    fields.update(overrides)
    return NewRevision(**fields)


def copied(revision: ContextRevision | NewRevision) -> dict[str, Any]:
    """Return the fields a copy of the revision must keep."""
    return {name: getattr(revision, name) for name in COPIED}
