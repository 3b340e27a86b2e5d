"""Who runs adaptation jobs: threads inside the server (default) or procrastinate workers.

In-process mode assumes one server process owns the jobs table: at start-up every job
left ``running`` was interrupted by the previous process, so it is requeued (or failed
when out of attempts) and run again. With several replicas use procrastinate mode: the
servers only store and announce jobs, ``tipforce worker`` processes run them.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
from typing import Protocol

from app.jobs.flows import run_next
from app.metrics import JOBS_ACTIVE
from app.serving.models import ModelCache
from registry.services import Job, Registry

log = logging.getLogger(__name__)


def worker_name(kind: str) -> str:
    """Return a name that tells which process and host ran a job."""
    return f"{kind}:{socket.gethostname()}:{os.getpid()}"[:128]


class JobExecutor(Protocol):
    """What the server needs from a job backend."""

    def start(self) -> None:
        """Start (recovering interrupted jobs)."""

    def notify(self, job: Job) -> None:
        """Announce a newly committed job."""

    def stop(self) -> None:
        """Stop taking jobs and wait for the running ones."""


class InProcessExecutor:
    """A small pool of threads that claim queued jobs from the database and run them."""

    def __init__(self, *, registry: Registry, models: ModelCache, threads: int,
                 poll_s: float) -> None:
        # A finished job's new context reaches the caches through the registry's commit
        # hooks (Registry.finish_adaptation), so the executor needs no callback of its own.
        self.registry, self.models = registry, models
        self.threads, self.poll_s = threads, poll_s
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._workers: list[threading.Thread] = []

    def start(self) -> None:
        """Requeue jobs a previous process left running, then start the threads."""
        for job in self.registry.recover_stale_jobs(stale_after=None):
            log.warning("job %s was interrupted; now %s", job.id, job.state)
        for i in range(self.threads):
            t = threading.Thread(target=self._loop, name=f"tipforce-job-{i}", daemon=True)
            t.start()
            self._workers.append(t)

    def notify(self, job: Job) -> None:
        """Wake a thread to take the new job."""
        self._wake.set()

    def stop(self) -> None:
        """Ask the threads to stop after their current job and wait for them."""
        self._stop.set()
        self._wake.set()
        for t in self._workers:
            t.join(timeout=60)
        self._workers.clear()

    def _loop(self) -> None:
        name = worker_name(threading.current_thread().name)
        while not self._stop.is_set():
            try:
                JOBS_ACTIVE.inc()
                try:
                    job = run_next(registry=self.registry, models=self.models, worker=name)
                finally:
                    JOBS_ACTIVE.dec()
            except Exception:  # the database went away: wait and try again
                log.exception("job loop: claiming or recording a job failed; retrying")
                job = None
            if job is not None:
                continue
            self._wake.wait(self.poll_s)
            self._wake.clear()


class DeferringExecutor:
    """Server side of procrastinate mode: announce each job to the workers' queue."""

    def __init__(self, database_url: str) -> None:
        from app.jobs.queue import make_app

        self.app = make_app(database_url)

    def start(self) -> None:
        """Open the connection pool used to defer tasks."""
        self.app.open()

    def notify(self, job: Job) -> None:
        """Defer one wake-up task; the worker claims the oldest queued job."""
        from app.jobs.queue import defer_job

        defer_job(self.app, job.id)

    def stop(self) -> None:
        """Close the pool."""
        self.app.close()
