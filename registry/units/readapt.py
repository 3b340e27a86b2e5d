"""Re-adaptation as a unit of work: rebuild a version's contexts onto another version.

The plan and the recording are ``registry.contexts.flows``'s; the adapter is passed in
(``Adapter``), so the registry imports neither torch nor onnxruntime.
"""

from __future__ import annotations

import logging
from collections.abc import Collection, Mapping

from registry.contexts.entities import Context
from registry.contexts.flows import (
    Adapter,
    AdaptOutcome,
    AdaptRequest,
    ReadaptResult,
    readapt_plan,
    record_adaptation,
)
from registry.models.service import get_model_version_by_id
from registry.units.base import UnitOfWork

log = logging.getLogger(__name__)


class ReadaptUnits(UnitOfWork):
    """Record adaptations and rebuild contexts onto another version."""

    def record_adaptation(self, *, model_version_id: int, labels: Mapping[str, str],
                          outcome: AdaptOutcome, support_digests: tuple[str, ...],
                          created_by: str, note: str, job_id: str | None = None) -> Context:
        """Record an accepted adaptation as the context's new current revision; commit.

        Fires ``contexts`` after the commit, so the caches drop the old revision.
        """
        with self._write("contexts") as session:
            return record_adaptation(session=session, model_version_id=model_version_id,
                                     labels=labels, outcome=outcome,
                                     support_digests=support_digests, created_by=created_by,
                                     note=note, job_id=job_id)

    def readapt(self, *, source_version_id: int, target_version_id: int, adapter: Adapter,
                created_by: str, labels: Mapping[str, str] | None = None,
                keys: Collection[str] | None = None) -> list[ReadaptResult]:
        """Adapt every context of the source version onto the target; report each outcome.

        ``labels`` keep only the contexts with every given label, ``keys`` only those context
        keys. A context whose labels the target's schema does not declare fails (the others
        go on); one the gate rejects is not rebuilt.
        """
        with self._read() as session:
            target = get_model_version_by_id(session=session,
                                             model_version_id=target_version_id)
        results = []
        for item in readapt_plan(db=self.db, model_version_id=source_version_id,
                                 labels=labels, keys=keys):
            key = {"labels": item.labels, "context_key": item.context_key}
            if not item.ready:
                missing = ", ".join(d[:12] for d in item.missing_digests)
                reason = (f"support trials not stored: {missing}" if missing
                          else "revision lists no support trials")
                results.append(ReadaptResult(**key, status="skipped", reason=reason))
                continue
            try:
                trials = tuple((t, self.store.get(t.digest)) for t in item.trials)
                outcome = adapter(AdaptRequest(version=target, **key, trials=trials))
                if outcome.decision == "rejected":
                    results.append(ReadaptResult(**key, status="rejected",
                                                 reason=outcome.reason))
                    continue
                ctx = self.record_adaptation(
                    model_version_id=target.id, labels=item.labels, outcome=outcome,
                    support_digests=tuple(t.digest for t in item.trials),
                    created_by=created_by,
                    note=f"re-adapted from context {item.context_id} revision "
                         f"{item.revision}")
            except Exception as exc:  # one bad context must not stop the others
                log.exception("re-adapting %s failed", item.context_key)
                results.append(ReadaptResult(**key, status="failed",
                                             reason=f"{type(exc).__name__}: {exc}"))
                continue
            results.append(ReadaptResult(**key, status="rebuilt", context=ctx))
        return results
