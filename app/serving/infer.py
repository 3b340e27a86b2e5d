"""Inference as a service: resolve the model and the context, run the window graph."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.serving.models import LoadedModel, ModelCache
from app.serving.ttl import TTLCache
from registry.errors import InvalidError, NotFoundError
from registry.services import Context, ModelVersion, Registry, parse_model_ref

F32 = NDArray[np.float32]
MAX_VERSION = 2**31 - 1  # a larger number is no version (and would overflow the column)


@dataclass(frozen=True)
class ContextChoice:
    """How a request picks its context: by id, by surface and tool, or the baseline."""

    surface: str | None = None
    tool: str | None = None
    context_id: int | None = None

    @property
    def baseline(self) -> bool:
        """Return whether no context was asked for (the baseline z₀ is used)."""
        return self.context_id is None and self.surface is None and self.tool is None

    def check(self) -> None:
        """Raise InvalidError unless the choice names exactly one way of picking."""
        if self.context_id is not None and (self.surface or self.tool):
            raise InvalidError("give a context id or surface+tool, not both")
        if (self.surface is None) != (self.tool is None):
            raise InvalidError("give both surface and tool to choose a context "
                               f"(got surface={self.surface!r}, tool={self.tool!r})")


@dataclass(frozen=True)
class InferOutcome:
    """What one inference call produced."""

    version: ModelVersion
    context: Context | None  # None: the baseline context
    force_adc: F32  # (B,)
    force_n: F32  # (B,)


class Inference:
    """Resolve, load and run models, with short-lived caches of registry look-ups."""

    def __init__(self, registry: Registry, models: ModelCache, *, ttl_s: float,
                 max_batch: int, max_values: int) -> None:
        self.registry, self.models = registry, models
        self.max_batch, self.max_values = max_batch, max_values
        self._versions: TTLCache[ModelVersion] = TTLCache(ttl_s)
        self._contexts: TTLCache[Context] = TTLCache(ttl_s)

    def invalidate(self) -> None:
        """Forget cached look-ups (after this process changed aliases or contexts)."""
        self._versions.clear()
        self._contexts.clear()

    def is_warm(self, name: str, ref: str | None, choice: ContextChoice) -> bool:
        """Return whether a request can run without touching the database or the disk."""
        if ref is None and "@" in name:
            name, ref = parse_model_ref(name)
        version = self._versions.peek((name, ref))
        if version is None or not self.models.is_loaded(version.id):
            return False
        return choice.baseline or self._contexts.peek((version.id, choice)) is not None

    def version(self, name: str, ref: str | None = None) -> ModelVersion:
        """Return the version ``name`` (``name@ref`` allowed) or ``ref`` names."""
        if ref is None and "@" in name:
            name, ref = parse_model_ref(name)

        if ref is not None and ref.isdigit() and int(ref) > MAX_VERSION:
            raise NotFoundError(f"model {name!r} has no version {ref}", name=name)

        def load() -> ModelVersion:
            return self.registry.get_model_version(name, ref)

        return self._versions.get_or_load((name, ref), load)

    def loaded(self, name: str, ref: str | None = None) -> LoadedModel:
        """Return the loaded version (loading it on first use)."""
        return self.models.get(self.version(name, ref))

    def context(self, version: ModelVersion, choice: ContextChoice) -> Context | None:
        """Return the context a request chose (None for the baseline)."""
        choice.check()
        if choice.baseline:
            return None

        def load() -> Context:
            return self.registry.context_for_inference(
                model_version_id=version.id, surface=choice.surface, tool=choice.tool,
                context_id=choice.context_id)

        return self._contexts.get_or_load((version.id, choice), load)

    def check_window(self, version: ModelVersion, x: F32) -> None:
        """Raise InvalidError unless x is a finite (B, T, F) batch of this version's inputs."""
        n_features = len(version.features)
        if x.ndim != 3 or x.shape[2] != n_features or x.shape[0] < 1 or x.shape[1] < 1:
            raise InvalidError(f"input shape {list(x.shape)} is not [B, T, {n_features}] "
                               f"(B ≥ 1 windows of T ≥ 1 samples of the {n_features} inputs)")
        if x.shape[0] > self.max_batch or x.size > self.max_values:
            raise InvalidError(f"batch of {x.shape[0]} windows ({x.size} values) exceeds the "
                               f"limit of {self.max_batch} windows or {self.max_values} values; "
                               "split the request")
        if not np.isfinite(x).all():
            b, t, f = (int(i[0]) for i in np.nonzero(~np.isfinite(x)))
            raise InvalidError(f"input has NaN or infinite values, first at window {b}, "
                               f"sample {t}, feature {version.features[f].name!r}")

    def run(self, *, name: str, ref: str | None, x: F32, choice: ContextChoice) -> InferOutcome:
        """Return force in ADC and N at the last sample of each window under the context."""
        version = self.version(name, ref)
        self.check_window(version, x)
        context = self.context(version, choice)
        model = self.models.get(version)
        params = model.baseline() if context is None else model.context(context)
        adc = model.predict(x, params)
        return InferOutcome(version=version, context=context, force_adc=adc,
                            force_n=model.to_newton(adc))
