"""``/adaptations``: submit support trials for a durable adaptation job, follow it."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, Response, UploadFile, status
from starlette.concurrency import run_in_threadpool

from app.deps import ReadAccess, RegistryDep, ServicesDep, WriteAccess
from app.jobs.flows import submit_adaptation
from app.schemas.resources import AdaptationPublic, JobState
from app.serving.signature import parse_context_text
from app.uploads import read_uploads
from runtime.adapt import DEFAULT_MODE, Mode

router = APIRouter(prefix="/adaptations", tags=["adaptations"])


@router.post("", response_model=AdaptationPublic, status_code=status.HTTP_202_ACCEPTED,
             summary="Adapt a context from K support trials",
             description="The context is named by `context` (the version's context "
                         "labels as `label=value,label=value` or a JSON object) or, for "
                         "the swab, by `surface` and `tool`. The trials (CSV or Parquet in "
                         "the trial format of the version's signal schema: `t`, its "
                         "channels in order, its label) are validated, stored and a job is "
                         "committed before the 202 answer; follow it at the `Location` URL. "
                         "The job "
                         "cross-validates on the trials (leave one out) and makes the new "
                         "revision current only when it beats z₀ and the current revision "
                         "by `TIPFORCE_ADAPT_MARGIN`; otherwise it ends `rejected` with "
                         "the figures and the context stays as it was.")
async def submit(
    response: Response, services: ServicesDep, principal: WriteAccess,
    trials: Annotated[list[UploadFile], File(description="K support trials.")],
    model: Annotated[str, Form(description="name, name@version or name@alias",
                               examples=["tipforce-lstm@production"])],
    surface: Annotated[str | None, Form(description="the swab's surface (with `tool`)",
                                        examples=["steel"])] = None,
    tool: Annotated[str | None, Form(description="the swab's tool (with `surface`)",
                                     examples=["hard"])] = None,
    context: Annotated[str | None, Form(
        max_length=4096, description="the context's labels: `label=value,label=value` or "
        "a JSON object", examples=["instrument=Tool_4_Maryland,jaw=L,condition=Pitch_2"])
    ] = None,
    mode: Annotated[Mode, Form(description="`auto` picks z or z+readout by the same "
                                           "cross-validation.")] = DEFAULT_MODE,
) -> AdaptationPublic:
    """Store the trials and a queued job; the job runs in the background."""
    s = services.settings
    labels = None if context is None else parse_context_text(context)
    uploads = await read_uploads(trials, s)
    job = await run_in_threadpool(
        submit_adaptation, registry=services.registry, model=model, labels=labels,
        surface=surface, tool=tool, mode=mode, uploads=uploads, created_by=principal.name,
        max_rows=s.max_rows_per_trial, max_attempts=s.job_max_attempts,
        margin=s.adapt_margin, gate=s.adapt_gate)
    await run_in_threadpool(services.jobs.notify, job)
    response.headers["Location"] = f"/adaptations/{job.id}"
    return AdaptationPublic.of(job)


@router.get("", response_model=list[AdaptationPublic], summary="List adaptation jobs")
def list_all(registry: RegistryDep, _: ReadAccess, state: JobState | None = None,
             limit: int = 100) -> list[AdaptationPublic]:
    """Return jobs, newest first."""
    return [AdaptationPublic.of(j) for j in registry.list_jobs(state=state,
                                                               limit=max(1, min(limit, 1000)))]


@router.get("/{job_id}", response_model=AdaptationPublic, summary="Follow an adaptation job")
def show(job_id: str, registry: RegistryDep, _: ReadAccess) -> AdaptationPublic:
    """Return the job's state, the gate's figures and decision, and the new revision."""
    return AdaptationPublic.of(registry.get_job(job_id))


@router.post("/{job_id}/cancel", response_model=AdaptationPublic, summary="Cancel a job")
def cancel(job_id: str, registry: RegistryDep, _: WriteAccess) -> AdaptationPublic:
    """Cancel a queued or running job (a running fit is not saved)."""
    return AdaptationPublic.of(registry.cancel_job(job_id))
