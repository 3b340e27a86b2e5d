"""procrastinate on PostgreSQL: the task that runs adaptation jobs in `tipforce worker`.

The jobs table of the registry stays the record of every job (state, result, errors);
procrastinate only carries the announcement to a free worker, with its own locking,
retries and LISTEN/NOTIFY wake-ups. A task claims the *oldest* queued job rather than
the one it names, so jobs are never skipped if tasks and jobs get out of step.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

import procrastinate

from registry.services import Registry

log = logging.getLogger(__name__)
QUEUE = "adaptations"
TASK = "tipforce.adapt"
SWEEP_TASK = "tipforce.sweep"
STALE_AFTER = timedelta(minutes=5)


@dataclass
class WorkerContext:
    """What the task needs; set once by `tipforce worker` before it starts."""

    registry: Registry
    models: Any  # app.serving.models.ModelCache
    name: str


_context: WorkerContext | None = None


def libpq_url(url: str) -> str:
    """Return a SQLAlchemy PostgreSQL URL as a libpq connection string."""
    for prefix in ("postgresql+psycopg://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql://" + url[len(prefix):]
    return url


def make_app(database_url: str, **pool_args: Any) -> procrastinate.App:
    """Return the procrastinate app on the registry's PostgreSQL database."""
    connector = procrastinate.PsycopgConnector(conninfo=libpq_url(database_url), **pool_args)
    app = procrastinate.App(connector=connector)

    @app.task(name=TASK, queue=QUEUE, pass_context=False)
    def adapt(job_id: str) -> None:
        run_task(job_id)

    # A job whose announcement was lost (the server died between its commit and the
    # defer) is still queued in the jobs table: a sweep every minute runs such jobs.
    @app.periodic(cron="* * * * *", periodic_id="sweep")
    @app.task(name=SWEEP_TASK, queue=QUEUE, pass_context=False)
    def sweep(timestamp: int) -> None:
        run_sweep()

    return app


def defer_job(app: procrastinate.App, job_id: str) -> None:
    """Announce a committed job to the workers."""
    app.configure_task(TASK, queue=QUEUE).defer(job_id=job_id)


def set_context(ctx: WorkerContext) -> None:
    """Install the worker's database, store and model cache for the task."""
    global _context
    _context = ctx


def run_task(job_id: str) -> None:
    """Body of the task: recover stale jobs, then run the oldest queued one."""
    from app.jobs.flows import run_next

    if _context is None:
        raise RuntimeError("worker context not set; start workers with `tipforce worker`")
    ctx = _context
    ctx.registry.recover_stale_jobs(stale_after=STALE_AFTER)
    job = run_next(registry=ctx.registry, models=ctx.models, worker=ctx.name)
    log.info("task for job %s ran %s", job_id, job.id if job else "nothing (queue empty)")


def run_sweep(limit: int = 100) -> int:
    """Run queued jobs until none is left (at most ``limit``); return how many ran."""
    from app.jobs.flows import run_next

    if _context is None:
        raise RuntimeError("worker context not set; start workers with `tipforce worker`")
    ran = 0
    while ran < limit and run_next(registry=_context.registry, models=_context.models,
                                   worker=_context.name) is not None:
        ran += 1
    return ran


def apply_schema(app: procrastinate.App) -> bool:
    """Create procrastinate's tables unless they exist; return whether it created them."""
    import psycopg

    try:
        app.schema_manager.apply_schema()
    except (psycopg.errors.DuplicateObject, psycopg.errors.DuplicateTable,
            procrastinate.exceptions.ConnectorException) as exc:
        if "already exists" not in str(exc):
            raise
        return False
    return True
