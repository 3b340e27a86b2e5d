"""Services for adaptation jobs: enqueue, claim with row locks, finish, recover.

States: ``queued → running → succeeded | rejected | failed | cancelled``;
``queued → cancelled``; ``running → queued`` only when a job is retried after its worker
died. ``rejected``: the job ran to the end but its validation gate kept the context as it
was (the result says why, with the cross-validated figures). The entities are in
``registry.jobs.entities``, the states and their transitions in ``registry.jobs.states``.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Mapping
from datetime import timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from registry.base import utcnow
from registry.errors import InvalidError, InvalidTransitionError, NotFoundError
from registry.jobs.entities import AdaptationInputs, Job, TrialFile, trial_digests
from registry.jobs.orm import AdaptationJobRow
from registry.jobs.states import FINAL_STATES, TRANSITIONS, JobState, _transition
from registry.labels import check_context, label_clauses, label_filter, required_labels
from registry.models.service import version_schema
from registry.trials.orm import SupportTrialRow

__all__ = [
    "FINAL_STATES", "TRANSITIONS", "AdaptationInputs", "Job", "JobState", "TrialFile",
    "cancel_job", "claim_next_job", "complete_job", "enqueue_job", "fail_job", "get_job",
    "heartbeat", "latest_decisions", "latest_decisions_by_key", "list_jobs",
    "recover_stale_jobs", "reject_job", "trial_digests",
]

log = logging.getLogger(__name__)


def _entity(row: AdaptationJobRow) -> Job:
    return Job.model_validate({c: getattr(row, c) for c in Job.model_fields})


def _locked(session: Session, job_id: str) -> AdaptationJobRow:
    row = session.scalar(select(AdaptationJobRow).where(AdaptationJobRow.id == job_id)
                         .with_for_update())
    if row is None:
        raise NotFoundError(f"no adaptation job {job_id!r}", job_id=job_id)
    return row


def enqueue_job(*, session: Session, model_version_id: int,
                inputs: AdaptationInputs | dict[str, Any], created_by: str,
                max_attempts: int = 3, labels: Mapping[str, str] | None = None,
                surface: str | None = None, tool: str | None = None) -> Job:
    """Store a queued job and return it (commit before answering the client).

    The context to adapt is named by ``labels`` (checked against the version's schema) or
    by the swab's ``surface`` and ``tool``. ``inputs["trials"]``, when given, lists stored
    support trials: digests, or mappings with a ``digest`` key (and whatever else the
    caller keeps, e.g. file names).
    """
    if isinstance(inputs, AdaptationInputs):
        inputs = inputs.model_dump(mode="json")
    wanted = required_labels(labels=labels, surface=surface, tool=tool)
    if max_attempts < 1:
        raise InvalidError("max_attempts must be at least 1", max_attempts=max_attempts)
    schema, ref = version_schema(session=session, model_version_id=model_version_id)
    context, key = check_context(schema, wanted, what=f"context of {ref}")
    digests = trial_digests(inputs)
    stored = set(session.scalars(select(SupportTrialRow.digest)
                                 .where(SupportTrialRow.digest.in_(digests))))
    missing = [d for d in digests if d not in stored]
    if missing:
        raise NotFoundError(f"support trial(s) not stored: {', '.join(missing)}; upload them "
                            "before queueing the job", missing=missing)
    now = utcnow()
    row = AdaptationJobRow(
        id=uuid.uuid4().hex, state="queued", model_version_id=model_version_id,
        labels=context, context_key=key, inputs=inputs, result=None, error=None, attempts=0,
        max_attempts=max_attempts, created_at=now, created_by=created_by, updated_at=now)
    session.add(row)
    session.flush()
    return _entity(row)


def get_job(*, session: Session, job_id: str) -> Job:
    """Return a job by id."""
    row = session.get(AdaptationJobRow, job_id)
    if row is None:
        raise NotFoundError(f"no adaptation job {job_id!r}", job_id=job_id)
    return _entity(row)


def list_jobs(*, session: Session, state: JobState | None = None, limit: int = 100,
              model_version_id: int | None = None, labels: Mapping[str, str] | None = None,
              surface: str | None = None, tool: str | None = None) -> list[Job]:
    """Return jobs, newest first, optionally in one state, of one version or context.

    ``labels`` (or ``surface`` and/or ``tool``) keep the jobs with every given label.
    """
    wanted = label_filter(labels=labels, surface=surface, tool=tool)
    query = select(AdaptationJobRow).where(*label_clauses(AdaptationJobRow.labels, wanted))
    if state is not None:
        query = query.where(AdaptationJobRow.state == state)
    if model_version_id is not None:
        query = query.where(AdaptationJobRow.model_version_id == model_version_id)
    rows = session.scalars(query.order_by(AdaptationJobRow.created_at.desc(),
                                          AdaptationJobRow.id).limit(limit))
    return [_entity(r) for r in rows]


def latest_decisions_by_key(*, session: Session, model_version_id: int,
                            limit: int = 1000) -> dict[str, Job]:
    """Return the newest succeeded or rejected job per context key of a version."""
    rows = session.scalars(
        select(AdaptationJobRow)
        .where(AdaptationJobRow.model_version_id == model_version_id,
               AdaptationJobRow.state.in_(("succeeded", "rejected")))
        .order_by(AdaptationJobRow.finished_at.desc(), AdaptationJobRow.id).limit(limit))
    out: dict[str, Job] = {}
    for row in rows:
        out.setdefault(row.context_key, _entity(row))
    return out


def latest_decisions(*, session: Session, model_version_id: int,
                     limit: int = 1000) -> dict[tuple[str, ...], Job]:
    """Return the newest succeeded or rejected job per context of a version.

    Keyed by the label values in schema order: ``(surface, tool)`` for the swab.
    """
    found = latest_decisions_by_key(session=session, model_version_id=model_version_id,
                                    limit=limit)
    return {tuple(job.labels.values()): job for job in found.values()}


def claim_next_job(*, session: Session, worker: str) -> Job | None:
    """Move the oldest queued job to running for this worker, or return None if none."""
    # SKIP LOCKED (PostgreSQL) lets workers claim different jobs without waiting on each
    # other; SQLite has no row locks, and the write transaction's lock serialises claims.
    row = session.scalar(
        select(AdaptationJobRow).where(AdaptationJobRow.state == "queued")
        .order_by(AdaptationJobRow.created_at, AdaptationJobRow.id).limit(1)
        .with_for_update(skip_locked=True))
    if row is None:
        return None
    _transition(row, "running", utcnow())
    row.worker = worker
    session.flush()
    return _entity(row)


def heartbeat(*, session: Session, job_id: str, worker: str) -> Job:
    """Record that the worker running this job is alive."""
    row = _locked(session, job_id)
    if row.state != "running" or row.worker != worker:
        raise InvalidTransitionError(
            f"job {job_id} is {row.state} (worker {row.worker}); {worker} no longer owns it",
            job_id=job_id, state=row.state)
    row.heartbeat_at = row.updated_at = utcnow()
    session.flush()
    return _entity(row)


def complete_job(*, session: Session, job_id: str, result: dict[str, Any]) -> Job:
    """Mark a running job succeeded with its result."""
    row = _locked(session, job_id)
    _transition(row, "succeeded", utcnow())
    row.result, row.error = result, None
    session.flush()
    return _entity(row)


def reject_job(*, session: Session, job_id: str, result: dict[str, Any]) -> Job:
    """Mark a running job rejected: it ran, but its gate kept the context as it was."""
    row = _locked(session, job_id)
    _transition(row, "rejected", utcnow())
    row.result, row.error = result, None
    session.flush()
    return _entity(row)


def fail_job(*, session: Session, job_id: str, error: str, retry: bool = False) -> Job:
    """Mark a running job failed, or queue it again when ``retry`` and attempts remain."""
    row = _locked(session, job_id)
    now = utcnow()
    row.error = error
    if retry and row.state == "running" and row.attempts < row.max_attempts:
        _transition(row, "queued", now)
    else:
        _transition(row, "failed", now)
    session.flush()
    return _entity(row)


def cancel_job(*, session: Session, job_id: str) -> Job:
    """Cancel a queued or running job (a worker checks the state before saving results)."""
    row = _locked(session, job_id)
    _transition(row, "cancelled", utcnow())
    session.flush()
    return _entity(row)


def recover_stale_jobs(*, session: Session, stale_after: timedelta | None = None) -> list[Job]:
    """Requeue (or fail, when out of attempts) running jobs whose worker stopped beating.

    With ``stale_after=None`` every running job counts as stale: call it that way when a
    single in-process server starts, since no job can be running before it did.
    """
    now = utcnow()
    query = select(AdaptationJobRow).where(AdaptationJobRow.state == "running")
    if stale_after is not None:
        query = query.where(AdaptationJobRow.heartbeat_at < now - stale_after)
    recovered = []
    for row in session.scalars(query.order_by(AdaptationJobRow.id)
                               .with_for_update(skip_locked=True)):
        who = row.worker or "unknown worker"
        if row.attempts < row.max_attempts:
            row.error = f"attempt {row.attempts} interrupted: {who} stopped; retrying"
            _transition(row, "queued", now)
        else:
            row.error = (f"attempt {row.attempts} of {row.max_attempts} interrupted: {who} "
                         "stopped; no attempts left")
            _transition(row, "failed", now)
        log.warning("recovered job %s: %s", row.id, row.error)
        recovered.append(row)
    session.flush()
    return [_entity(r) for r in recovered]
