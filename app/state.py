"""The long-lived collaborators of one server process, built from the settings."""

from __future__ import annotations

import logging
from dataclasses import dataclass

from app.jobs.executor import DeferringExecutor, InProcessExecutor, JobExecutor
from app.serving.infer import Inference
from app.serving.models import ModelCache
from app.serving.ttl import TTLCache
from app.settings import Settings
from registry.artifacts import LocalArtifactStore
from registry.db import Database
from registry.keys.service import ApiKey

log = logging.getLogger(__name__)


@dataclass
class Services:
    """Database, artifact store, loaded models, inference, job executor and key cache."""

    settings: Settings
    db: Database
    store: LocalArtifactStore
    models: ModelCache
    inference: Inference
    jobs: JobExecutor
    keys: TTLCache[ApiKey]

    @classmethod
    def build(cls, settings: Settings, db: Database | None = None) -> Services:
        """Open everything the settings describe (the database is not touched yet)."""
        db = db or Database.from_url(settings.database_url)
        store = LocalArtifactStore(settings.registry.artifacts_dir)
        models = ModelCache(store, settings.model_cache_dir, threads=settings.onnx_threads)
        inference = Inference(db, models, ttl_s=settings.cache_ttl_s,
                              max_batch=settings.max_infer_batch,
                              max_values=settings.max_infer_values)
        jobs: JobExecutor
        if settings.jobs == "procrastinate":
            jobs = DeferringExecutor(settings.database_url)
        else:
            jobs = InProcessExecutor(db=db, store=store, models=models,
                                     threads=settings.job_threads, poll_s=settings.job_poll_s,
                                     on_done=lambda _job: inference.invalidate())
        return cls(settings=settings, db=db, store=store, models=models, inference=inference,
                   jobs=jobs, keys=TTLCache(settings.cache_ttl_s))
