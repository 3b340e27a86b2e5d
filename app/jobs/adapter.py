"""The project's one adapter, bound to served models: the job runner, re-adapt and the demo.

``runtime.adapt.adapt_context`` does the work (torch-free); this module only feeds it a
loaded model version (its runtime and the encoding its backbone was trained with) and the
current revision, and turns its typed outcome into the record the registry stores.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.serving.bundle import DEFAULT_ENCODING
from app.serving.models import LoadedModel, ModelCache, readout_of
from app.validation import parse_trial
from registry.services import (
    Adapter,
    AdaptOutcome,
    AdaptRequest,
    Context,
    Readout,
    Validation,
)
from runtime.adapt import (
    DEFAULT_MARGIN,
    DEFAULT_MODE,
    AdaptationOutcome,
    Candidate,
    Encoding,
    Mode,
    adapt_context,
)
from signals.trial import Trial


def encoding_of(model: LoadedModel) -> Encoding:
    """Return how contexts of this version are fitted: the features its backbone saw.

    "stream" (state carried over whole trials, as the stream engine runs) unless the
    version's metadata says "window" (fresh windows of T samples, as the window endpoint
    computes); ``metadata_from_spec`` records it.
    """
    encoding = str(model.version.extra.get("encoding", DEFAULT_ENCODING))
    if encoding not in ("stream", "window"):
        raise ValueError(f"model {model.version.ref}: unknown encoding {encoding!r} in its "
                         "metadata; expected 'stream' or 'window'")
    return "window" if encoding == "window" else "stream"


def candidate_of(ctx: Context | None) -> Candidate | None:
    """Return the served revision of an active context as the gate's incumbent."""
    if ctx is None or ctx.status != "active":
        return None
    return Candidate(z=np.asarray(ctx.current.z, dtype=np.float64), readout=readout_of(ctx),
                     support_digests=frozenset(ctx.current.support_digests))


def adapt_loaded(model: LoadedModel, trials: Sequence[Trial], *, mode: Mode = DEFAULT_MODE,
                 current: Context | None = None, digests: Sequence[str] = (),
                 margin: float = DEFAULT_MARGIN, gate: bool = True) -> AdaptationOutcome:
    """Run the gated adaptation for one served model version (``digests``: the trials')."""
    return adapt_context(model.runtime, trials, mode=mode, encoding=encoding_of(model),
                         current=candidate_of(current), digests=digests, margin=margin,
                         gate=gate)


def to_record(outcome: AdaptationOutcome) -> AdaptOutcome:
    """Return the outcome as the registry records it (revision and job result), typed."""
    val = outcome.validation
    readout = None if outcome.readout is None else Readout(w=outcome.readout[0],
                                                           b=outcome.readout[1])
    return AdaptOutcome(z=outcome.z, readout=readout,
                        rmse_before=outcome.rmse_before, rmse_after=outcome.rmse_after,
                        decision=outcome.decision, reason=outcome.reason, mode=outcome.mode,
                        validation=Validation(
                            z0=val.z0, current=val.current, z=val.z, z_readout=val.z_readout,
                            folds=val.folds, margin=val.margin,
                            current_trials=val.current_trials,
                            new_on_current_trials=val.new_on_current_trials))


def readapt_adapter(models: ModelCache, *, mode: Mode = DEFAULT_MODE,
                    margin: float = DEFAULT_MARGIN, gate: bool = True) -> Adapter:
    """Return the adapter ``Registry.readapt`` calls per context.

    The target version is a new backbone, so no revision of it exists yet: the gate
    compares against the target's z₀ only.
    """
    def adapt(request: AdaptRequest) -> AdaptOutcome:
        loaded = models.get(request.version)
        trials = [parse_trial(data, t.filename, request.version.signals)
                  for t, data in request.trials]
        return to_record(adapt_loaded(loaded, trials, mode=mode, margin=margin, gate=gate,
                                      digests=[t.digest for t, _ in request.trials]))

    return adapt


def cli_readapt_adapter() -> Adapter:
    """Return the gated adapter on the configured store (``tipforce contexts readapt``)."""
    from app.settings import Settings
    from registry.services import LocalArtifactStore

    settings = Settings()
    models = ModelCache(LocalArtifactStore(settings.registry.artifacts_dir),
                        settings.model_cache_dir, threads=settings.onnx_threads)
    return readapt_adapter(models, margin=settings.adapt_margin, gate=settings.adapt_gate)
