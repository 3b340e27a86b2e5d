"""The units of work on adaptation jobs: enqueue with their trials, run, finish, recover.

Thin: the adaptation work (registry/jobs/flows.py) owns how a job's outcome is recorded.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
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
    latest_decisions_by_key,
    list_jobs,
    recover_stale_jobs,
)
from registry.labels import check_context, required_labels
from registry.models.service import version_schema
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

    def enqueue_adaptation(self, *, model_version_id: int, trials: Sequence[NewTrial],
                           created_by: str, max_attempts: int,
                           inputs: Callable[[Sequence[SupportTrial]], AdaptationInputs],
                           labels: Mapping[str, str] | None = None,
                           surface: str | None = None, tool: str | None = None) -> Job:
        """Store the support trials and their queued job in one transaction.

        The context is named by ``labels`` (or the swab's ``surface`` and ``tool``), checked
        against the version's schema before anything is stored. ``inputs`` builds the job's
        inputs from the stored trials' records (their digests), so a crash leaves either the
        trials and the job, or neither.
        """
        wanted = required_labels(labels=labels, surface=surface, tool=tool)
        with self._write("trials", "jobs") as session:
            schema, ref = version_schema(session=session, model_version_id=model_version_id)
            context, _ = check_context(schema, wanted, what=f"context of {ref}")
            stored = [store_support_trial(session=session, store=self.store, data=t.data,
                                          filename=t.filename, labels=context,
                                          uploaded_by=created_by, n_rows=t.n_rows,
                                          meta=t.meta) for t in trials]
            return enqueue_job(session=session, model_version_id=model_version_id,
                               labels=context, created_by=created_by,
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

    def list_jobs(self, *, state: JobState | None = None, limit: int = 100,
                  model_version_id: int | None = None, labels: Mapping[str, str] | None = None,
                  surface: str | None = None, tool: str | None = None) -> list[Job]:
        """Return jobs, newest first, optionally in one state, of one version or context."""
        with self._read() as session:
            return list_jobs(session=session, state=state, limit=limit,
                             model_version_id=model_version_id, labels=labels,
                             surface=surface, tool=tool)

    def latest_decisions(self, model_version_id: int) -> dict[tuple[str, ...], Job]:
        """Return the newest decided job per context of a version, by its label values."""
        with self._read() as session:
            return latest_decisions(session=session, model_version_id=model_version_id)

    def latest_decisions_by_key(self, model_version_id: int) -> dict[str, Job]:
        """Return the newest succeeded or rejected job per context key of a version."""
        with self._read() as session:
            return latest_decisions_by_key(session=session, model_version_id=model_version_id)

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
