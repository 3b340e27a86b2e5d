"""Inference as a service: resolve the model and the context, run the window graph.

A request that names a regime (by its labels) with no accepted context is served with the
baseline z₀, and the answer says so and why (``Chosen.reason``: ``none``, ``rejected``,
``retired``); ``strict`` requests get the 404 (or 409) instead. A context named by id is
never replaced: an id names one row.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from app.serving.inputs import check_window
from app.serving.models import LoadedModel, ModelCache
from app.serving.signature import checked_context, context_parameters
from app.serving.ttl import TTLCache
from registry.errors import (
    ConflictError,
    ContextModelMismatchError,
    InvalidError,
    NotFoundError,
    RegistryError,
)
from registry.services import Context, ModelVersion, Registry, parse_model_ref
from signals.schema import SignalSchema, format_key

F32 = NDArray[np.float32]
MAX_VERSION = 2**31 - 1  # a larger number is no version (and would overflow the column)


@dataclass(frozen=True)
class ContextChoice:
    """How a request picks its context: by id, by its labels, or the baseline (neither).

    ``labels`` are the context labels a request named (any schema's, in the order given);
    ``surface`` and ``tool`` are the swab's two, kept as fields for the callers written
    before other schemas existed. They are checked against a version's schema only when
    the version is known (``resolve``).
    """

    surface: str | None = None
    tool: str | None = None
    context_id: int | None = None
    labels: tuple[tuple[str, str], ...] = ()
    strict: bool = False  # a named regime without a context is an error, not z₀

    @classmethod
    def of(cls, labels: Mapping[str, str] | None = None, context_id: int | None = None,
           strict: bool = False) -> ContextChoice:
        """Return the choice of a context by its labels (or by id)."""
        return cls(context_id=context_id, labels=tuple((labels or {}).items()), strict=strict)

    @property
    def named(self) -> dict[str, str]:
        """Return every label the request named (surface and tool among them)."""
        out = dict(self.labels)
        for key, value in (("surface", self.surface), ("tool", self.tool)):
            if value is not None:
                out[key] = value
        return out

    @property
    def baseline(self) -> bool:
        """Return whether no context was asked for (the baseline z₀ is used)."""
        return self.context_id is None and not self.labels and self.surface is None \
            and self.tool is None

    @property
    def key(self) -> tuple[int | None, tuple[tuple[str, str], ...]]:
        """Return what identifies the choice, however its labels were given."""
        return self.context_id, tuple(sorted(self.named.items()))

    def resolve(self, schema: SignalSchema, ref: str, *,
                what: str = "request parameter") -> dict[str, str] | None:
        """Return the named labels checked against a version's schema (None: by id).

        Raises InvalidError naming the parameters the version reads when a label is not
        one of its context labels, and the missing labels when only some are given.
        """
        named = self.named
        unknown = [k for k in named if k not in schema.context_labels]
        if unknown:
            reads = ", ".join(context_parameters(schema))
            raise InvalidError(f"unknown {what}(s) {unknown}; {ref} reads {reads} (signal "
                               f"schema {schema.name!r})", unknown=unknown,
                               parameters=list(context_parameters(schema)))
        if self.context_id is not None and named:
            raise InvalidError("give a context id or the context's labels "
                               f"({', '.join(schema.context_labels)}), not both")
        if self.context_id is not None or not named:
            return None
        missing = [k for k in schema.context_labels if k not in named]
        if missing:
            every = " and ".join(schema.context_labels)
            got = ", ".join(f"{k}={v!r}" for k, v in named.items())
            raise InvalidError(
                f"give {'both' if len(schema.context_labels) == 2 else 'all of'} {every} to "
                f"choose a context of {ref} (got {got}; missing {missing})",
                field=missing[0], missing=missing)
        return checked_context(schema, named, what=f"context of {ref}")


BaselineReason = Literal["requested", "none", "rejected", "retired"]


@dataclass(frozen=True)
class Chosen:
    """The context a request is served with, and why z₀ when it is the baseline.

    ``reason``: None when a context serves; ``requested`` when none was named; ``none``
    (the regime has no context), ``rejected`` (its newest adaptation was rejected by the
    gate) or ``retired`` when a named regime falls back to z₀. ``requested`` is the named
    regime's key; ``error`` is what a strict request gets instead of the fallback.
    """

    context: Context | None
    reason: BaselineReason | None = None
    requested: str | None = None
    error: RegistryError | None = None


BASELINE = Chosen(None, "requested")


@dataclass(frozen=True)
class InferOutcome:
    """What one inference call produced."""

    version: ModelVersion
    context: Context | None  # None: the baseline context
    force_adc: F32  # (B,) the model's output: ADC counts (swab), else the label's unit
    force_n: F32  # (B,) newton by the FSR calibration (swab); the same values otherwise
    chosen: Chosen = BASELINE
    ood: dict[str, str | int | float | bool] | None = None  # the input check's flag
    infer_s: float = 0.0  # time in ONNX Runtime


class Inference:
    """Resolve, load and run models, with short-lived caches of registry look-ups."""

    def __init__(self, registry: Registry, models: ModelCache, *, ttl_s: float,
                 max_batch: int, max_values: int) -> None:
        self.registry, self.models = registry, models
        self.max_batch, self.max_values = max_batch, max_values
        self._versions: TTLCache[ModelVersion] = TTLCache(ttl_s)
        self._contexts: TTLCache[Chosen] = TTLCache(ttl_s)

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
        return choice.baseline or self._contexts.peek((version.id, choice.key)) is not None

    def version(self, name: str, ref: str | None = None) -> ModelVersion:
        """Return the version ``name`` (``name@ref`` allowed) or ``ref`` names."""
        if ref is None and "@" in name:
            name, ref = parse_model_ref(name)

        if ref is not None and ref.isascii() and ref.isdigit() and int(ref) > MAX_VERSION:
            raise NotFoundError(f"model {name!r} has no version {ref}", name=name)

        def load() -> ModelVersion:
            return self.registry.get_model_version(name, ref)

        return self._versions.get_or_load((name, ref), load)

    def loaded(self, name: str, ref: str | None = None) -> LoadedModel:
        """Return the loaded version (loading it on first use)."""
        return self.models.get(self.version(name, ref))

    def context(self, version: ModelVersion, choice: ContextChoice, *,
                what: str = "request parameter") -> Context | None:
        """Return the context a request chose (None for the baseline); strict, no fallback."""
        chosen = self.choose(version, choice, what=what)
        if chosen.error is not None:
            raise chosen.error
        return chosen.context

    def choose(self, version: ModelVersion, choice: ContextChoice, *,
               what: str = "request parameter") -> Chosen:
        """Return the context a request is served with (z₀ and why for a missing regime).

        The labels are checked against the version's signal schema first (``what`` names
        them in the error: request parameters, or a stream's context labels); a bad
        label, a context id that names nothing and another version's context are errors.
        """
        labels = choice.resolve(version.signals, version.ref, what=what)
        if choice.baseline:
            return BASELINE

        def load() -> Chosen:
            try:
                ctx = self.registry.context_for_inference(
                    model_version_id=version.id, labels=labels, context_id=choice.context_id)
            except (NotFoundError, ConflictError) as exc:
                if labels is None or isinstance(exc, ContextModelMismatchError):
                    raise
                key = format_key(labels)
                return Chosen(None, "retired" if isinstance(exc, ConflictError)
                              else self._why(version, key), key, exc)
            return Chosen(ctx, requested=ctx.context_key)

        return self._contexts.get_or_load((version.id, choice.key), load)

    def _why(self, version: ModelVersion, key: str) -> BaselineReason:
        """Return why a regime has no context: its newest adaptation was rejected, or none."""
        job = self.registry.latest_decisions_by_key(version.id).get(key)
        return "rejected" if job is not None and job.state == "rejected" else "none"

    def check_window(self, version: ModelVersion, x: F32) -> None:
        """Raise InvalidError unless x is a window batch this version serves (see inputs)."""
        check_window(version, x, max_batch=self.max_batch, max_values=self.max_values)
