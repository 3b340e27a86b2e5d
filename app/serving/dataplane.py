"""The data plane: one object, built once, that every front end serves through.

As kserve's ``DataPlane``: ``Services.build`` makes it, the REST routes, the gRPC servicer
and the stream opener are handed it, and none of them resolves a version or a context
itself. ``resolve`` turns (model, version, context choice) into what serves the request
(the version, its loaded graphs, the context or z₀ and why) and ``parameters`` says so in
the answer, the same on all three protocols. ``infer`` runs a window batch and keeps the
per-version statistics; ``counting`` counts a failed request once, whatever failed.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from app.errors import DATABASE_ERRORS
from app.metrics import INFER, INFER_COMPUTE, INFER_FAILURES
from app.serving.infer import F32, Chosen, ContextChoice, Inference, InferOutcome
from app.serving.inputs import out_of_distribution
from app.serving.models import LoadedModel, ModelCache
from app.serving.stats import Statistics, Timing
from registry.errors import NotFoundError, RegistryError
from registry.services import ModelVersion, Registry
from runtime.onnx_runtime import ContextParams

UNKNOWN_MODEL = "unknown"  # the metric label of every model name that names no version
INLINE_VALUES = 16_384  # inputs up to this many values are inferred on the event loop
ParamValue = str | int | float | bool


@dataclass(frozen=True)
class Resolution:
    """What serves one request: the version, its loaded graphs, the context and its inputs."""

    version: ModelVersion
    model: LoadedModel
    chosen: Chosen
    params: ContextParams

    def parameters(self) -> dict[str, ParamValue]:
        """Return what the answer says about its context (REST, gRPC and streams)."""
        return context_parameters(self.chosen)


def context_parameters(chosen: Chosen) -> dict[str, ParamValue]:
    """Return the answer's context parameters: the context by its labels, or z₀ and why."""
    ctx = chosen.context
    if ctx is None:
        params: dict[str, ParamValue] = {"context": "baseline",
                                         "baseline_reason": chosen.reason or "requested"}
        if chosen.requested:
            params["requested_context"] = chosen.requested
        return params
    params = {"context": "adapted", "context_id": ctx.id,
              "context_revision": ctx.current.revision, "context_key": ctx.context_key}
    params.update(ctx.labels)  # surface and tool for the swab, as before
    return params


@dataclass
class Call:
    """One inference request while it runs: the version once known, the clock."""

    name: str
    version: ModelVersion | None = None
    start: float = field(default_factory=time.perf_counter)


class DataPlane:
    """Resolve, run and describe model versions for REST, gRPC and streams."""

    def __init__(self, registry: Registry, models: ModelCache, inference: Inference) -> None:
        self.registry, self.models, self.inference = registry, models, inference
        self.stats = Statistics()
        self._named: set[str] = set()  # model names that resolved: metric label values

    def version(self, name: str, ref: str | None = None) -> ModelVersion:
        """Return the version ``name`` (``name@ref`` allowed) or ``ref`` names (cached)."""
        return self.inference.version(name, ref)

    def resolve(self, name: str, ref: str | None, choice: ContextChoice, *,
                version: ModelVersion | None = None,
                what: str = "request parameter") -> Resolution:
        """Return what serves a request: a context, or z₀ (strict requests: the error)."""
        version = version or self.version(name, ref)
        chosen = self.inference.choose(version, choice, what=what)
        if choice.strict and chosen.error is not None:
            raise chosen.error
        model = self.models.get(version)
        params = model.baseline() if chosen.context is None else model.context(chosen.context)
        return Resolution(version=version, model=model, chosen=chosen, params=params)

    def is_warm(self, name: str, ref: str | None, n_values: int,
                choice: ContextChoice) -> bool:
        """Return whether a request is small and cached enough to run on the event loop.

        Small warm requests cost a few hundred µs of ONNX Runtime: a thread hop would cost
        more. Large or cold ones (database, disk) go to a worker thread.
        """
        return n_values <= INLINE_VALUES and self.inference.is_warm(name, ref, choice)

    @contextmanager
    def counting(self, name: str) -> Iterator[Call]:
        """Count a request that fails inside, once: the metric and its version's statistics."""
        call = Call(name=name)
        try:
            yield call
        except RegistryError as exc:
            INFER_FAILURES.labels(self._model_label(call), exc.code).inc()
            if call.version is not None:
                self.stats.failure(call.version.name, call.version.version,
                                   time.perf_counter() - call.start)
            raise

    def _model_label(self, call: Call) -> str:
        """Return the metric label of a call's model: a registered model's name, else
        ``unknown``, so random names cannot grow the label set.

        A call that failed before its version was resolved (a malformed body) looks the
        name up once (the version cache's look-up; every call the client's rate allows
        could have made it anyway); names that resolved are remembered.
        """
        if call.version is not None:
            self._named.add(call.version.name)
            return call.version.name
        name = call.name.partition("@")[0]
        if name not in self._named:
            try:
                self._named.add(self.version(name).name)
            except (RegistryError, *DATABASE_ERRORS):
                return UNKNOWN_MODEL
        return name if name in self._named else UNKNOWN_MODEL

    def infer(self, call: Call, ref: str | None, x: F32, choice: ContextChoice
              ) -> InferOutcome:
        """Run one window batch (its version already in ``call``, or looked up now)."""
        version = call.version = call.version or self.version(call.name, ref)
        # The parameters are checked before the tensor: a misnamed label says so first.
        choice.resolve(version.signals, version.ref)
        self.inference.check_window(version, x)
        res = self.resolve(call.name, ref, choice, version=version)
        start = time.perf_counter()
        adc = res.model.predict(x, res.params)
        infer_s = time.perf_counter() - start
        INFER_COMPUTE.labels(version.name).observe(infer_s)
        INFER.labels(version.name, str(version.version)).inc(len(x))
        self._named.add(version.name)
        out = InferOutcome(version=version, context=res.chosen.context, force_adc=adc,
                           force_n=res.model.to_newton(adc), chosen=res.chosen,
                           ood=out_of_distribution(version, x), infer_s=infer_s)
        return out

    def answered(self, call: Call, batch: int, *, read_s: float, infer_s: float) -> None:
        """Record a request answered: its parts' times into its version's statistics."""
        assert call.version is not None
        total = time.perf_counter() - call.start
        self.stats.success(call.version.name, call.version.version, Timing(
            total=total, compute_input=read_s, compute_infer=infer_s,
            compute_output=max(0.0, total - read_s - infer_s), batch=batch))

    def ready(self, name: str, ref: str | None) -> tuple[str, bool]:
        """Return a version's name and whether it can serve now (an unknown one: False)."""
        try:
            version = self.version(name, ref)
        except NotFoundError:
            return name.partition("@")[0], False
        try:
            self.models.get(version)
        except RegistryError:
            return version.name, False
        return version.name, version.status == "ready"

    def known(self, name: str, ref: str | None) -> bool:
        """Return whether ``name`` / ``ref`` names a registered version."""
        try:
            self.version(name, ref)
        except NotFoundError:
            return False
        return True

    def statistics(self, name: str | None, ref: str | None) -> list[dict[str, Any]]:
        """Return Triton's model statistics of every version, one model, or one version."""
        if name is None:
            return self.stats.report()
        if ref is None and "@" not in name:
            self.registry.list_versions(name)  # NotFoundError for an unknown model
            return self.stats.report(name)
        version = self.version(name, ref)
        return self.stats.report(version.name, version.version)

    def invalidate(self) -> None:
        """Forget cached look-ups (the registry's commit hooks call it)."""
        self.inference.invalidate()
