"""The adaptation workflow: validate and store uploads with a queued job; run a job.

``submit_adaptation`` commits the support trials and the queued job in one transaction
before it returns, so a 202 always names a job that survives a restart.
``run_adaptation`` fits the context outside any transaction and then records the new
revision and the job's success in one transaction: a crash leaves either both or
neither, never a half-written context.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from app.metrics import job_event
from app.serving.bundle import DEFAULT_ENCODING
from app.serving.models import LoadedModel, ModelCache
from app.validation import CheckedTrial, check_trial, parse_trial
from registry.artifacts import ArtifactStore
from registry.base import check_key
from registry.contexts.flows import AdaptOutcome
from registry.db import Database
from registry.errors import InvalidError, InvalidTransitionError, RegistryError
from registry.jobs.flows import finish_adaptation
from registry.jobs.service import (
    Job,
    claim_next_job,
    enqueue_job,
    fail_job,
    get_job,
    heartbeat,
    trial_digests,
)
from registry.models.service import get_model_version_by_id, resolve_model
from registry.trials.service import store_support_trial

log = logging.getLogger(__name__)
Mode = Literal["z", "z+readout"]


@dataclass(frozen=True)
class Upload:
    """One uploaded file."""

    filename: str
    data: bytes


def submit_adaptation(*, db: Database, store: ArtifactStore, model: str, surface: str,
                      tool: str, mode: Mode, uploads: Sequence[Upload], created_by: str,
                      max_rows: int, max_attempts: int) -> Job:
    """Validate the support trials, store them and a queued job, commit, return the job."""
    check_key(surface, what="surface")
    check_key(tool, what="tool")
    if mode not in ("z", "z+readout"):
        raise InvalidError(f"unknown mode {mode!r}; expected 'z' or 'z+readout'", mode=mode)
    if not uploads:
        raise InvalidError("upload at least one support trial (field 'trials')")
    with db.read() as session:
        version = resolve_model(session=session, ref=model)
    checked: list[tuple[Upload, CheckedTrial]] = []
    seen: dict[str, str] = {}
    for up in uploads:
        ck = check_trial(up.data, up.filename, window_t=version.window_t,
                         sample_rate_hz=version.sample_rate_hz, max_rows=max_rows,
                         surface=surface, tool=tool)
        digest = hashlib.sha256(up.data).hexdigest()
        if digest in seen:
            raise InvalidError(f"file {ck.filename!r} has the same content as "
                               f"{seen[digest]!r}; upload each support trial once",
                               file=ck.filename)
        seen[digest] = ck.filename
        checked.append((up, ck))
    with db.write() as session:
        trials = [store_support_trial(
            session=session, store=store, data=up.data, filename=ck.filename, surface=surface,
            tool=tool, uploaded_by=created_by, n_rows=ck.n_rows,
            meta={"labelled": ck.n_labelled, "sample_rate_hz": ck.sample_rate_hz,
                  **{k: v for k, v in ck.trial.meta.items() if isinstance(v, str | int | float)}})
            for up, ck in checked]
        job = enqueue_job(
            session=session, model_version_id=version.id, surface=surface, tool=tool,
            created_by=created_by, max_attempts=max_attempts, inputs={
                "model": version.ref, "mode": mode, "k": len(trials),
                "trials": [t.digest for t in trials],
                "files": [{"filename": ck.filename, "rows": ck.n_rows} for _, ck in checked]})
    job_event("queued")
    log.info("job %s queued: %s %s×%s from %d trial(s)", job.id, version.ref, surface, tool,
             len(trials))
    return job


def _rmse(y: np.ndarray, pred: np.ndarray) -> float:
    return float(np.sqrt(np.mean((y - pred) ** 2)))


def fit(model: LoadedModel, trials: Sequence[Any], mode: Mode) -> dict[str, Any]:
    """Fit a context on the trials; return z, readout and RMSE (ADC) before and after."""
    from runtime.adapt import AdaptConfig, encode, fit_context

    rt = model.runtime
    # Fit on the features the backbone was trained with: "stream" (state carried over whole
    # trials, as the stream engine runs) unless the version's metadata says "window" (fresh
    # windows of T samples, as the window endpoint computes). metadata_from_spec records it.
    encoding = str(model.version.extra.get("encoding", DEFAULT_ENCODING))
    cfg = AdaptConfig(k=len(trials), mode=mode, encoding=encoding)  # type: ignore[arg-type]
    support = encode(rt, list(trials), cfg)
    result = fit_context(rt.head, support, cfg)
    # "Before" is what the service gave until now for this regime: the baseline z₀.
    before = _rmse(support.y_adc, rt.head.predict(support.features, rt.head.z0, None))
    readout = ({"w": [float(v) for v in result.readout[0]], "b": float(result.readout[1])}
               if result.readout is not None else None)
    return {"z": [float(v) for v in result.z], "readout": readout, "rmse_before": before,
            "rmse_after": float(result.support_rmse), "n_rows": result.n_rows,
            "n_iter": result.n_iter, "fit_seconds": result.seconds}


def run_adaptation(*, db: Database, store: ArtifactStore, models: ModelCache, job: Job,
                   worker: str) -> Job:
    """Run a claimed (running) job to the end; return it succeeded or failed."""
    try:
        with db.read() as session:
            version = get_model_version_by_id(session=session,
                                              model_version_id=job.model_version_id)
        loaded = models.get(version)
        names = [f["filename"] for f in job.inputs.get("files", [])]
        digests = trial_digests(job.inputs)
        trials = [parse_trial(store.get(d), names[i] if i < len(names) else f"{d}.parquet")
                  for i, d in enumerate(digests)]
        with db.write() as session:
            heartbeat(session=session, job_id=job.id, worker=worker)
        outcome = fit(loaded, trials, job.inputs.get("mode", "z"))
        with db.write() as session:
            done, _ctx = finish_adaptation(
                session=session, job_id=job.id, created_by=job.created_by,
                outcome=AdaptOutcome(z=tuple(outcome["z"]), readout=outcome["readout"],
                                     rmse_before=outcome["rmse_before"],
                                     rmse_after=outcome["rmse_after"]))
    except InvalidTransitionError as exc:  # cancelled meanwhile: nothing was saved
        log.info("job %s was not saved: %s", job.id, exc.message)
        with db.read() as session:
            return get_job(session=session, job_id=job.id)
    except Exception as exc:
        # Bad input fails for good; anything else (a lost database, a killed worker's
        # leftovers) is retried while attempts remain.
        retry = not isinstance(exc, RegistryError | ValueError)
        log.warning("job %s attempt %d failed: %s: %s", job.id, job.attempts,
                    type(exc).__name__, exc)
        with db.write() as session:
            failed = fail_job(session=session, job_id=job.id, retry=retry,
                              error=f"{type(exc).__name__}: {exc}")
        job_event(failed.state)
        return failed
    job_event("succeeded")
    log.info("job %s succeeded: context %d revision %d, RMSE %.1f → %.1f ADC", job.id,
             done.result["context_id"] if done.result else -1,
             done.result["revision"] if done.result else -1, outcome["rmse_before"],
             outcome["rmse_after"])
    return done


def run_next(*, db: Database, store: ArtifactStore, models: ModelCache,
             worker: str) -> Job | None:
    """Claim the oldest queued job and run it; return it, or None if the queue is empty."""
    with db.write() as session:
        job = claim_next_job(session=session, worker=worker)
    if job is None:
        return None
    job_event("running")
    return run_adaptation(db=db, store=store, models=models, job=job, worker=worker)
