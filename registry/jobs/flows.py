"""Finish an adaptation job: its context revision and its success commit together.

A job whose validation gate rejected the fit ends ``rejected`` with the figures and no
revision: the context (and so what ``infer`` and streams return) stays as it was.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from registry.contexts.entities import Context
from registry.contexts.flows import AdaptOutcome, record_adaptation
from registry.jobs.service import Job, complete_job, get_job, reject_job


def _result(outcome: AdaptOutcome) -> dict[str, Any]:
    fit = {"rmse_before": outcome.rmse_before, "rmse_after": outcome.rmse_after}
    if outcome.validation is None and outcome.decision == "accepted":
        return fit  # an adapter without a gate: the result as it always was
    return {**fit, "decision": outcome.decision, "reason": outcome.reason,
            "mode": outcome.mode,
            "validation": None if outcome.validation is None else outcome.validation.to_json()}


def finish_adaptation(*, session: Session, job_id: str, outcome: AdaptOutcome,
                      created_by: str) -> tuple[Job, Context | None]:
    """Record the outcome in the caller's transaction; return the job and the new context.

    Accepted: a new current revision and the job succeeded. Rejected: the job ends
    rejected with the figures and no revision (context None). A job that was cancelled
    (or finished) meanwhile raises InvalidTransitionError, and since the caller's
    transaction rolls back, no revision is left behind.
    """
    job = get_job(session=session, job_id=job_id)
    inputs = job.adaptation
    if outcome.decision == "rejected":
        return reject_job(session=session, job_id=job_id, result={
            **_result(outcome), "context_id": None, "revision": None}), None
    mode = outcome.mode or inputs.mode
    ctx = record_adaptation(
        session=session, model_version_id=job.model_version_id, labels=job.labels,
        outcome=outcome, support_digests=inputs.trials, created_by=created_by,
        job_id=job_id, note=f"adaptation job ({mode})")
    done = complete_job(session=session, job_id=job_id, result={
        **_result(outcome), "context_id": ctx.id, "revision": ctx.current.revision})
    return done, ctx
