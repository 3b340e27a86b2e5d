"""The registry's adapter, bound to the server's model cache: re-adapt and its CLI.

The adapter itself is ``registry.jobs.adapter.ServedAdapter`` (the gated
``runtime.adapt.adapt_context`` on a loaded version); this module only lends it each target
version's loaded runtime from the cache the server already holds.
"""

from __future__ import annotations

from app.serving.models import ModelCache
from registry.services import Adapter, AdaptOutcome, AdaptRequest, ServedAdapter
from runtime.adapt import DEFAULT_MARGIN, DEFAULT_MODE, Mode


def readapt_adapter(models: ModelCache, *, mode: Mode = DEFAULT_MODE,
                    margin: float = DEFAULT_MARGIN, gate: bool = True) -> Adapter:
    """Return the adapter ``Registry.readapt`` calls per context.

    The target version is a new backbone, so no revision of it exists yet: the gate
    compares against the target's z₀ only.
    """
    def adapt(request: AdaptRequest) -> AdaptOutcome:
        runtime = models.get(request.version).runtime
        return ServedAdapter(runtime, mode=mode, margin=margin, gate=gate)(request)

    return adapt


def cli_readapt_adapter() -> Adapter:
    """Return the gated adapter on the configured store (``tipforce contexts readapt``)."""
    from app.settings import Settings
    from registry.services import LocalArtifactStore

    settings = Settings()
    models = ModelCache(LocalArtifactStore(settings.registry.artifacts_dir),
                        settings.model_cache_dir, threads=settings.onnx_threads)
    return readapt_adapter(models, margin=settings.adapt_margin, gate=settings.adapt_gate)
