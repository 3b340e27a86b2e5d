"""Finish an adaptation job: its context revision and its success commit together."""

from __future__ import annotations

from sqlalchemy.orm import Session

from registry.contexts.entities import Context, NewRevision
from registry.contexts.flows import AdaptOutcome
from registry.contexts.service import add_revision
from registry.jobs.service import Job, complete_job, get_job, trial_digests


def finish_adaptation(*, session: Session, job_id: str, outcome: AdaptOutcome,
                      created_by: str) -> tuple[Job, Context]:
    """Record the adapted context and mark the job succeeded, in the caller's transaction.

    A job that was cancelled (or finished) meanwhile raises InvalidTransitionError, and
    since the caller's transaction rolls back, no revision is left behind.
    """
    job = get_job(session=session, job_id=job_id)
    digests = trial_digests(job.inputs)
    mode = job.inputs.get("mode", "z")
    ctx = add_revision(
        session=session, model_version_id=job.model_version_id, surface=job.surface,
        tool=job.tool, created_by=created_by, new=NewRevision(
            z=outcome.z, source="adapted", readout=outcome.readout,
            support_digests=tuple(digests), rmse_before=outcome.rmse_before,
            rmse_after=outcome.rmse_after, job_id=job_id, note=f"adaptation job ({mode})"))
    assert ctx.current is not None
    done = complete_job(session=session, job_id=job_id, result={
        "context_id": ctx.id, "revision": ctx.current.revision,
        "rmse_before": outcome.rmse_before, "rmse_after": outcome.rmse_after})
    return done, ctx
