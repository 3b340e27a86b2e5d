"""Re-adapt: rebuild every context of one version onto another from the stored trials.

The adaptation algorithm lives in ``runtime.adapt`` (``adapt_context``; the project's
``Adapter`` is ``registry.jobs.adapter.ServedAdapter``, bound to a loaded version); callers
pass an ``Adapter``, so a test can fit without ONNX Runtime. ``Registry.readapt``
(registry/units/readapt.py) runs the plan: a context whose adaptation the gate rejects is
not rebuilt; each is adapted outside any transaction (it may take seconds) and recorded by
``record_adaptation`` in its own short write transaction, whose commit hooks tell the
caches.
"""

from __future__ import annotations

import logging
from collections.abc import Collection, Mapping
from typing import Literal, Protocol

from sqlalchemy.orm import Session

from registry.contexts.entities import Context, NewRevision
from registry.contexts.records import Readout, Validation
from registry.contexts.service import add_revision, list_contexts
from registry.db import Database
from registry.labels import Labelled
from registry.models.entities import Entity, ModelVersion
from registry.trials.service import SupportTrial, find_support_trials

log = logging.getLogger(__name__)


class ReadaptItem(Labelled):
    """One context of the source version and the support trials stored for it."""

    context_id: int
    revision: int
    trials: tuple[SupportTrial, ...]
    missing_digests: tuple[str, ...]

    @property
    def ready(self) -> bool:
        """Return whether every support trial is stored (so it can be rebuilt)."""
        return bool(self.trials) and not self.missing_digests


class AdaptRequest(Labelled):
    """What ``adapt`` receives: the target version, the context's labels, the trials' bytes.

    ``current``: the context the version serves now (the gate's incumbent), if any.
    """

    version: ModelVersion
    trials: tuple[tuple[SupportTrial, bytes], ...]
    current: Context | None = None


class AdaptOutcome(Entity):
    """What an adaptation produced, as the registry records it.

    ``decision`` is the validation gate's: only an accepted outcome becomes a revision.
    ``validation`` holds the gate's cross-validated figures (see runtime.adapt.Validation);
    ``reason`` says why in words. Adapters that do no validation leave the defaults.
    """

    z: tuple[float, ...]
    readout: Readout | None = None
    rmse_before: float | None = None
    rmse_after: float | None = None
    decision: Literal["accepted", "rejected"] = "accepted"
    reason: str = ""
    mode: str | None = None  # the fit mode used (z or z+readout)
    validation: Validation | None = None


class Adapter(Protocol):
    """Adapts one context onto a version: the project's is ``registry.jobs.adapter``'s."""

    def __call__(self, request: AdaptRequest, /) -> AdaptOutcome:
        """Fit the request's context from its support trials; say whether the gate took it."""
        ...


#: The former name of ``Adapter`` (any callable from an AdaptRequest to an AdaptOutcome).
AdaptFn = Adapter

class ReadaptResult(Labelled):
    """What happened to one context."""

    status: Literal["rebuilt", "rejected", "skipped", "failed"]
    reason: str = ""
    context: Context | None = None


def readapt_plan(*, db: Database, model_version_id: int,
                 labels: Mapping[str, str] | None = None,
                 keys: Collection[str] | None = None) -> list[ReadaptItem]:
    """List every active context of a version with its current revision's stored trials.

    ``labels`` keep only the contexts with every given label; ``keys`` only those keys.
    """
    with db.read() as session:
        items = []
        for ctx in list_contexts(session=session, model_version_id=model_version_id,
                                 labels=labels):
            if keys is not None and ctx.context_key not in keys:
                continue
            digests = ctx.current.support_digests
            found = find_support_trials(session=session, digests=digests)
            items.append(ReadaptItem(
                context_id=ctx.id, labels=ctx.labels, context_key=ctx.context_key,
                revision=ctx.current.revision,
                trials=tuple(found[d] for d in digests if d in found),
                missing_digests=tuple(d for d in digests if d not in found)))
        return items


def record_adaptation(*, session: Session, model_version_id: int, labels: Mapping[str, str],
                      outcome: AdaptOutcome, support_digests: tuple[str, ...],
                      created_by: str, note: str, job_id: str | None = None) -> Context:
    """Record an accepted adaptation as the context's new current revision; the one place.

    Jobs (``registry.jobs.flows.finish_adaptation``, in the job's transaction) and
    re-adaptation (``Registry.readapt``, through ``Registry.record_adaptation``) both call it.
    """
    return add_revision(
        session=session, model_version_id=model_version_id, labels=labels,
        created_by=created_by, new=NewRevision(
            z=outcome.z, source="adapted", readout=outcome.readout,
            support_digests=support_digests, rmse_before=outcome.rmse_before,
            rmse_after=outcome.rmse_after, validation=outcome.validation, job_id=job_id,
            note=note))
