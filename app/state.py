"""The long-lived collaborators of one server process, built from the settings.

Routes reach the registry through ``Services.registry`` (``registry.services.Registry``),
whose methods each open and commit their own transaction; the caches here subscribe to its
commit hooks, so a committed change to models, contexts or keys drops what was cached of
them in this process, after the commit and without the route doing anything.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from app.budgets import Budgets
from app.jobs.executor import DeferringExecutor, InProcessExecutor, JobExecutor
from app.serving.dataplane import DataPlane
from app.serving.infer import Inference
from app.serving.models import ModelCache
from app.serving.ttl import TTLCache
from app.settings import Settings
from registry.services import ApiKey, Database, LocalArtifactStore, Registry, Topic

log = logging.getLogger(__name__)


@dataclass
class Services:
    """Registry, loaded models, the data plane, job executor, key cache and budgets.

    ``dataplane`` is built once here and handed to REST, gRPC and the stream opener;
    ``inference`` is its resolver (version and context look-ups, cached).
    """

    settings: Settings
    registry: Registry
    models: ModelCache
    inference: Inference
    jobs: JobExecutor
    keys: TTLCache[ApiKey]
    dataplane: DataPlane
    budgets: Budgets

    @classmethod
    def build(cls, settings: Settings, db: Database | None = None) -> Services:
        """Open everything the settings describe (the database is not touched yet)."""
        db = db or Database.from_url(settings.database_url)
        store = LocalArtifactStore(settings.registry.artifacts_dir)
        registry = Registry(db, store)
        models = ModelCache(store, settings.model_cache_dir, threads=settings.onnx_threads)
        inference = Inference(registry, models, ttl_s=settings.cache_ttl_s,
                              max_batch=settings.max_infer_batch,
                              max_values=settings.max_infer_values)
        jobs: JobExecutor
        if settings.jobs == "procrastinate":
            jobs = DeferringExecutor(settings.database_url)
        else:
            jobs = InProcessExecutor(registry=registry, models=models,
                                     threads=settings.job_threads, poll_s=settings.job_poll_s)
        keys: TTLCache[ApiKey] = TTLCache(settings.cache_ttl_s)
        registry.hooks.subscribe(_invalidator(inference, keys))
        return cls(settings=settings, registry=registry, models=models, inference=inference,
                   jobs=jobs, keys=keys, dataplane=DataPlane(registry, models, inference),
                   budgets=Budgets(settings))


def _invalidator(inference: Inference, keys: TTLCache[ApiKey]
                 ) -> Callable[[frozenset[Topic]], None]:
    """Return the commit listener that drops this process's cached registry look-ups."""

    def invalidate(changed: frozenset[Topic]) -> None:
        if changed & {"models", "contexts"}:
            inference.invalidate()
        if "keys" in changed:
            keys.clear()

    return invalidate
