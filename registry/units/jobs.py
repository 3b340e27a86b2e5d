"""The units of work on adaptation jobs: enqueue with their trials, run, finish, recover.

Thin: the adaptation work (registry/jobs/flows.py) owns how a job's outcome is recorded.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from registry.contexts.entities import Context
from registry.contexts.flows import AdaptOutcome
from registry.jobs.flows import finish_adaptation
from registry.jobs.service import (
    AdaptationInputs,
    Job,
    JobState,
    cancel_job,
    claim_next_job,
    complete_job,
    enqueue_job,
    fail_job,
    get_job,
    heartbeat,
    latest_decisions,
    list_jobs,
    recover_stale_jobs,
)
from registry.trials.service import SupportTrial, store_support_trial
from registry.units.base import UnitOfWork


@dataclass(frozen=True)
class NewTrial:
    """A checked support trial to store with its job (``Registry.enqueue_adaptation``)."""

    data: bytes
    filename: str
    n_rows: int | None = None
    meta: dict[str, Any] | None = None



class JobUnits(UnitOfWork):
    """Queue, claim, beat, finish, cancel and recover adaptation jobs."""

    def enqueue_adaptation(self, *, model_version_id: int, surface: str, tool: str,
                           trials: Sequence[NewTrial], created_by: str, max_attempts: int,
                           inputs: Callable[[Sequence[SupportTrial]], AdaptationInputs]
                           ) -> Job:
        """Store the support trials and their queued job in one transaction.

        ``inputs`` builds the job's inputs from the stored trials' records (their digests),
        so a crash leaves either the trials and the job, or neither.
        """
        with self._write("trials", "jobs") as session:
            stored = [store_support_trial(session=session, store=self.store, data=t.data,
                                          filename=t.filename, surface=surface, tool=tool,
                                          uploaded_by=created_by, n_rows=t.n_rows,
                                          meta=t.meta) for t in trials]
            return enqueue_job(session=session, model_version_id=model_version_id,
                               surface=surface, tool=tool, created_by=created_by,
                               max_attempts=max_attempts, inputs=inputs(stored))

    def finish_adaptation(self, *, job_id: str, outcome: AdaptOutcome,
                          created_by: str) -> tuple[Job, Context | None]:
        """Record a job's outcome: an accepted fit's revision and the job's end commit together.

        Fires ``jobs`` and ``contexts`` after the commit, so the served context changes in
        the caches only once it is durable (see ``registry.jobs.flows.finish_adaptation``).
        """
        with self._write("jobs", "contexts") as session:
            return finish_adaptation(session=session, job_id=job_id, outcome=outcome,
                                     created_by=created_by)

    def get_job(self, job_id: str) -> Job:
        """Return a job by id."""
        with self._read() as session:
            return get_job(session=session, job_id=job_id)

    def list_jobs(self, *, state: JobState | None = None, limit: int = 100) -> list[Job]:
        """Return jobs, newest first, optionally in one state."""
        with self._read() as session:
            return list_jobs(session=session, state=state, limit=limit)

    def latest_decisions(self, model_version_id: int) -> dict[tuple[str, str], Job]:
        """Return the newest succeeded or rejected job per (surface, tool) of a version."""
        with self._read() as session:
            return latest_decisions(session=session, model_version_id=model_version_id)

    def cancel_job(self, job_id: str) -> Job:
        """Cancel a queued or running job."""
        with self._write("jobs") as session:
            return cancel_job(session=session, job_id=job_id)

    def claim_next_job(self, *, worker: str) -> Job | None:
        """Move the oldest queued job to running for this worker (None when none waits)."""
        with self._write("jobs") as session:
            return claim_next_job(session=session, worker=worker)

    def heartbeat(self, *, job_id: str, worker: str) -> Job:
        """Record that the worker running this job is alive."""
        with self._write("jobs") as session:
            return heartbeat(session=session, job_id=job_id, worker=worker)

    def complete_job(self, *, job_id: str, result: dict[str, Any]) -> Job:
        """Mark a running job succeeded with its result."""
        with self._write("jobs") as session:
            return complete_job(session=session, job_id=job_id, result=result)

    def fail_job(self, *, job_id: str, error: str, retry: bool = False) -> Job:
        """Mark a running job failed, or queue it again when ``retry`` and attempts remain."""
        with self._write("jobs") as session:
            return fail_job(session=session, job_id=job_id, error=error, retry=retry)

    def recover_stale_jobs(self, *, stale_after: timedelta | None = None) -> list[Job]:
        """Requeue (or fail) running jobs whose worker stopped beating."""
        with self._write("jobs") as session:
            return recover_stale_jobs(session=session, stale_after=stale_after)
