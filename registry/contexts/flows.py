"""Re-adapt: rebuild every context of one version onto another from the stored trials.

The adaptation algorithm lives in ``runtime.adapt`` (``adapt_context``; the app wraps it as
``app.jobs.adapter.readapt_adapter``); callers pass it as ``adapt`` so the registry imports
neither torch nor onnxruntime. A context whose adaptation the gate rejects is not rebuilt.
Each context is adapted outside any transaction (it may take seconds) and recorded in its
own short write transaction.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection, Mapping
from typing import Literal, cast

from registry import plugins
from registry.artifacts import ArtifactStore
from registry.contexts.entities import Context, NewRevision
from registry.contexts.records import Readout, Validation
from registry.contexts.service import add_revision, list_contexts
from registry.db import Database
from registry.labels import Labelled
from registry.models.entities import Entity, ModelVersion
from registry.models.service import get_model_version_by_id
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
    """What ``adapt`` receives: the target version, the context's labels, the trials' bytes."""

    version: ModelVersion
    trials: tuple[tuple[SupportTrial, bytes], ...]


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


AdaptFn = Callable[[AdaptRequest], AdaptOutcome]

def default_adapter() -> AdaptFn | None:
    """Return a fresh default re-adapt adapter, or None when the app installed none
    (``registry.plugins``)."""
    factory = plugins.default_adapter_factory()
    return None if factory is None else cast(AdaptFn, factory())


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


def readapt_version(*, db: Database, store: ArtifactStore, source_version_id: int,
                    target_version_id: int, adapt: AdaptFn, created_by: str,
                    labels: Mapping[str, str] | None = None,
                    keys: Collection[str] | None = None) -> list[ReadaptResult]:
    """Adapt every context of the source version onto the target; report each outcome.

    ``labels`` keep only the contexts with every given label, ``keys`` only those context
    keys. A context whose labels the target's schema does not declare fails (the others
    go on).
    """
    with db.read() as session:
        target = get_model_version_by_id(session=session, model_version_id=target_version_id)
    results = []
    for item in readapt_plan(db=db, model_version_id=source_version_id, labels=labels,
                             keys=keys):
        key = {"labels": item.labels, "context_key": item.context_key}
        if not item.ready:
            missing = ", ".join(d[:12] for d in item.missing_digests)
            reason = (f"support trials not stored: {missing}" if missing
                      else "revision lists no support trials")
            results.append(ReadaptResult(**key, status="skipped", reason=reason))
            continue
        try:
            trials = tuple((t, store.get(t.digest)) for t in item.trials)
            outcome = adapt(AdaptRequest(version=target, **key, trials=trials))
            if outcome.decision == "rejected":
                results.append(ReadaptResult(**key, status="rejected", reason=outcome.reason))
                continue
            with db.write() as session:
                ctx = add_revision(
                    session=session, model_version_id=target.id, labels=item.labels,
                    created_by=created_by, new=NewRevision(
                        z=outcome.z, source="adapted", readout=outcome.readout,
                        support_digests=tuple(t.digest for t in item.trials),
                        rmse_before=outcome.rmse_before, rmse_after=outcome.rmse_after,
                        validation=outcome.validation,
                        note=f"re-adapted from context {item.context_id} revision "
                             f"{item.revision}"))
        except Exception as exc:  # one bad context must not stop the others
            log.exception("re-adapting %s failed", item.context_key)
            results.append(ReadaptResult(**key, status="failed",
                                         reason=f"{type(exc).__name__}: {exc}"))
            continue
        results.append(ReadaptResult(**key, status="rebuilt", context=ctx))
    return results
