"""Loaded model versions: ONNX Runtime sessions per version and precomputed contexts.

A version is loaded once (unpacked from the store and verified) and kept; a new version
is loaded beside the old ones, so moving an alias never interrupts serving. Contexts
are turned into the graphs' per-row inputs (γ, β, readout) once per revision.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.serving.bundle import SPEC_ROLE, materialise, verify_cached
from app.serving.signature import is_fsr
from registry.errors import ArtifactIntegrityError, NotFoundError
from registry.services import ArtifactStore, Context, ModelVersion, readout_of, sha256_file
from runtime.artifacts import SPEC_FILE
from runtime.onnx_runtime import ContextParams, Runtime, context_params

log = logging.getLogger(__name__)
F32 = NDArray[np.float32]


@dataclass
class LoadedModel:
    """One version ready to run: its runtime, calibration and context inputs."""

    version: ModelVersion
    runtime: Runtime
    _contexts: dict[tuple[int, int], ContextParams] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def baseline(self) -> ContextParams:
        """Return the baseline context (z₀, shared readout)."""
        return self.runtime.baseline()

    def context(self, ctx: Context) -> ContextParams:
        """Return the graph inputs of a context's current revision (computed once)."""
        key = (ctx.id, ctx.current.revision)
        with self._lock:
            hit = self._contexts.get(key)
        if hit is None:
            hit = context_params(self.runtime.head, np.asarray(ctx.current.z, np.float64),
                                 readout_of(ctx))
            with self._lock:
                self._contexts[key] = hit
        return hit

    def predict(self, x: F32, params: ContextParams) -> F32:
        """Return the label (ADC for the swab) at the last sample of each window (B, T, F)."""
        return self.runtime.predict(x, params)

    @property
    def fsr_coeffs(self) -> NDArray[np.float64]:
        """The polynomial from the model's output to the unit its estimates are served in.

        Highest power first: the version's FSR calibration (ADC → newton) for a swab
        version; the identity for a version of another schema, whose label is already in
        its own unit (``signature.estimate_unit``).
        """
        if not is_fsr(self.version.signals):
            return np.array([1.0, 0.0])
        return np.asarray(self.version.fsr_calibration.coeffs, dtype=np.float64)

    def to_newton(self, adc: F32) -> F32:
        """Map the model's output to the served unit (newton for the swab's FSR)."""
        return np.polyval(self.fsr_coeffs, adc.astype(np.float64)).astype(np.float32)


class ModelCache:
    """Versions loaded in this process, keyed by version id."""

    def __init__(self, store: ArtifactStore, cache_dir: Path, *, threads: int = 1) -> None:
        self.store, self.cache_dir, self.threads = store, cache_dir, threads
        self._models: dict[int, LoadedModel] = {}
        self._lock = threading.Lock()
        self._loading: dict[int, threading.Lock] = {}

    def get(self, version: ModelVersion) -> LoadedModel:
        """Return the loaded version, loading and verifying it on first use."""
        hit = self._models.get(version.id)
        if hit is not None:
            return hit
        with self._lock:
            lock = self._loading.setdefault(version.id, threading.Lock())
        with lock:  # one loader per version; others wait and reuse it
            hit = self._models.get(version.id)
            if hit is None:
                hit = LoadedModel(version=version, runtime=self._load(version))
                self._models[version.id] = hit
        return hit

    def _load(self, version: ModelVersion) -> Runtime:
        if SPEC_ROLE not in {a.role for a in version.artifacts}:
            raise NotFoundError(
                f"{version.ref} was registered as a bare graph (artifacts: "
                f"{', '.join(a.role for a in version.artifacts)}) and cannot be served; "
                "register the folder `tipforce export` wrote: `tipforce models register "
                f"{version.name} DIR`", ref=version.ref)
        root = materialise(version, self.store, self.cache_dir)
        if sha256_file(root / SPEC_FILE) != version.artifact(SPEC_ROLE).sha256:
            raise ArtifactIntegrityError(
                f"cached {root / SPEC_FILE} does not match {version.ref}'s registered digest; "
                f"delete {root} to unpack it again")
        verify_cached(root)
        runtime = Runtime(root, threads=self.threads, verify=False)
        runtime.session("window")  # open now: a broken graph fails here, not mid-request
        log.info("loaded %s from %s", version.ref, root)
        return runtime

    def is_loaded(self, version_id: int) -> bool:
        """Return whether a version is loaded in this process."""
        return version_id in self._models

    def loaded_ids(self) -> list[int]:
        """Return the ids of the versions loaded in this process."""
        return sorted(self._models)
