"""The adaptation workflow: validate and store uploads with a queued job; run a job.

``submit_adaptation`` commits the support trials and the queued job in one transaction
(``Registry.enqueue_adaptation``) before it returns, so a 202 always names a job that
survives a restart. ``run_adaptation`` hands a claimed job to ``Registry.run_adaptation``,
which fits the context outside any transaction (``registry.jobs.adapter.ServedAdapter``:
the validation-gated ``runtime.adapt.adapt_context``) and then records the outcome in one
transaction: an accepted fit's new revision together with the job's success, or a rejected
job with its figures and no revision. A crash leaves either all or nothing; the registry's
commit hooks drop the cached contexts after that commit.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from app.metrics import job_event
from app.serving.models import ModelCache
from app.serving.signature import checked_context
from app.validation import CheckedTrial, check_trial
from registry.errors import InvalidError
from registry.services import (
    AdaptationInputs,
    Job,
    NewTrial,
    Registry,
    SupportTrial,
    TrialFile,
)
from runtime.adapt import DEFAULT_MARGIN, MODES, Mode

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Upload:
    """One uploaded file."""

    filename: str
    data: bytes


def requested_context(*, labels: Mapping[str, str] | None, surface: str | None,
                      tool: str | None) -> dict[str, str]:
    """Return the context a submission names: its labels, or the swab's surface and tool."""
    if labels is not None:
        if surface is not None or tool is not None:
            raise InvalidError("name the context by its labels (context) or by surface and "
                               "tool, not both", field="context")
        return dict(labels)
    if surface is None and tool is None:
        raise InvalidError("name the context: the field context (label=value,label=value, "
                           "the version's context labels), or surface and tool (the swab's)",
                           field="context")
    if surface is None or tool is None:
        missing = "surface" if surface is None else "tool"
        raise InvalidError(f"give both surface and tool (or the context's labels); {missing} "
                           "is missing", field=missing, missing=[missing])
    return {"surface": surface, "tool": tool}


def submit_adaptation(*, registry: Registry, model: str, surface: str | None = None,
                      tool: str | None = None, mode: Mode, uploads: Sequence[Upload],
                      created_by: str, max_rows: int, max_attempts: int,
                      margin: float = DEFAULT_MARGIN, gate: bool = True,
                      labels: Mapping[str, str] | None = None) -> Job:
    """Validate the support trials, store them and a queued job, commit, return the job.

    The context is named by ``labels`` (the version's context labels) or by the swab's
    ``surface`` and ``tool``; each trial is checked against the version's signal schema
    before anything is stored.
    """
    wanted = requested_context(labels=labels, surface=surface, tool=tool)
    if mode not in MODES:
        raise InvalidError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}",
                           mode=mode)
    if not uploads:
        raise InvalidError("upload at least one support trial (field 'trials')")
    version = registry.resolve_model(model)
    schema = version.signals
    context = checked_context(schema, wanted, what=f"context of {version.ref}")
    checked: list[tuple[Upload, CheckedTrial]] = []
    seen: dict[str, str] = {}
    for up in uploads:
        ck = check_trial(up.data, up.filename, window_t=version.window_t,
                         sample_rate_hz=schema.sample_rate_hz, max_rows=max_rows,
                         schema=schema, context=context)
        digest = hashlib.sha256(up.data).hexdigest()
        if digest in seen:
            raise InvalidError(f"file {ck.filename!r} has the same content as "
                               f"{seen[digest]!r}; upload each support trial once",
                               file=ck.filename)
        seen[digest] = ck.filename
        checked.append((up, ck))

    def inputs(trials: Sequence[SupportTrial]) -> AdaptationInputs:
        return AdaptationInputs(
            model=version.ref, mode=mode, k=len(trials), margin=margin, gate=gate,
            trials=tuple(t.digest for t in trials),
            files=tuple(TrialFile(filename=ck.filename, rows=ck.n_rows) for _, ck in checked))

    job = registry.enqueue_adaptation(
        model_version_id=version.id, labels=context, created_by=created_by,
        max_attempts=max_attempts, inputs=inputs, trials=[NewTrial(
            data=up.data, filename=ck.filename, n_rows=ck.n_rows,
            meta={"labelled": ck.n_labelled, "sample_rate_hz": ck.sample_rate_hz,
                  **{k: v for k, v in ck.trial.meta.items() if isinstance(v, str | int | float)}})
            for up, ck in checked])
    job_event("queued")
    log.info("job %s queued: %s %s from %d trial(s)", job.id, version.ref, job.context_key,
             len(checked))
    return job


def run_adaptation(*, registry: Registry, models: ModelCache, job: Job, worker: str) -> Job:
    """Run a claimed (running) job to the end; return it succeeded, rejected or failed.

    The walk from the stored trials to the stored context is the registry's
    (``Registry.run_adaptation``); the server lends it the version's loaded runtime.
    """
    done = registry.run_adaptation(job=job, worker=worker,
                                   runtime_of=lambda version: models.get(version).runtime)
    if done.state != "cancelled":  # a job cancelled meanwhile was not run to an end
        job_event(done.state)
    return done


def run_next(*, registry: Registry, models: ModelCache, worker: str) -> Job | None:
    """Claim the oldest queued job and run it; return it, or None if the queue is empty."""
    job = registry.claim_next_job(worker=worker)
    if job is None:
        return None
    job_event("running")
    return run_adaptation(registry=registry, models=models, job=job, worker=worker)
