"""The units of work on adaptation jobs: enqueue with their trials, run, finish, recover.

Thin: the adaptation work (registry/jobs/flows.py) owns how a job's outcome is recorded;
``run_adaptation`` walks a claimed job from its stored trials to its stored context.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import timedelta
from typing import TYPE_CHECKING, Any

from registry.contexts.entities import Context
from registry.contexts.flows import AdaptOutcome, AdaptRequest
from registry.contexts.service import get_context
from registry.errors import InvalidError, InvalidTransitionError, NotFoundError
from registry.jobs.adapter import ServedAdapter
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
from registry.models.entities import ModelVersion
from registry.models.service import get_model_version_by_id, version_schema
from registry.trials.service import SupportTrial, find_support_trials, store_support_trial
from registry.units.base import UnitOfWork
from signals.errors import retryable

if TYPE_CHECKING:  # runtime.adapt loads onnxruntime: imported only when a job runs
    from runtime.onnx_runtime import Runtime

log = logging.getLogger(__name__)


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

    def run_adaptation(self, *, job: Job, worker: str,
                       runtime_of: Callable[[ModelVersion], Runtime]) -> Job:
        """Run a claimed (running) job to the end; return it succeeded, rejected or failed.

        Reads the job's stored trials, fits them with the gated ``ServedAdapter`` on the
        version's runtime (``runtime_of``: the server's model cache) outside any
        transaction, and records the outcome with the job's end in one. Bad input fails for
        good; anything else (a lost database, a killed worker's leftovers) is retried while
        attempts remain (``signals.errors.retryable``). A job cancelled meanwhile saves
        nothing.
        """
        try:
            request, adapter = self._adaptation(job, runtime_of)
            self.heartbeat(job_id=job.id, worker=worker)
            outcome = adapter(request)
            done, _ = self.finish_adaptation(job_id=job.id, created_by=job.created_by,
                                             outcome=outcome)
        except InvalidTransitionError as exc:  # cancelled meanwhile: nothing was saved
            log.info("job %s was not saved: %s", job.id, exc.message)
            return self.get_job(job.id)
        except Exception as exc:
            log.warning("job %s attempt %d failed: %s: %s", job.id, job.attempts,
                        type(exc).__name__, exc)
            return self.fail_job(job_id=job.id, retry=retryable(exc),
                                 error=f"{type(exc).__name__}: {exc}")
        log.info("job %s %s: %s", job.id, done.state, outcome.reason)
        return done

    def _adaptation(self, job: Job, runtime_of: Callable[[ModelVersion], Runtime]
                    ) -> tuple[AdaptRequest, ServedAdapter]:
        """Return a job's request (version, stored trials, incumbent) and its adapter."""
        from runtime.adapt import MODES

        inputs = job.adaptation
        if inputs.mode not in MODES:
            raise InvalidError(f"job inputs: unknown mode {inputs.mode!r}; expected one of "
                               f"{', '.join(MODES)}", mode=inputs.mode)
        with self._read() as session:
            version = get_model_version_by_id(session=session,
                                              model_version_id=job.model_version_id)
            records = find_support_trials(session=session, digests=inputs.trials)
            try:
                current: Context | None = get_context(
                    session=session, model_version_id=job.model_version_id, labels=job.labels)
            except NotFoundError:
                current = None
        adapter = ServedAdapter(runtime_of(version), mode=inputs.mode,  # type: ignore[arg-type]
                                margin=inputs.margin, gate=inputs.gate)
        missing = [d for d in inputs.trials if d not in records]
        if missing:
            raise NotFoundError(f"job {job.id}: support trial(s) {', '.join(missing)} are not "
                                "stored", job_id=job.id)
        trials = tuple((records[d].model_copy(update={"filename": inputs.filename(i)}),
                        self.store.get(d)) for i, d in enumerate(inputs.trials))
        return AdaptRequest(version=version, labels=job.labels, context_key=job.context_key,
                            trials=trials, current=current), adapter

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
