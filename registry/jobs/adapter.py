"""The project's one adapter: fit a context on a loaded version through ``runtime.adapt``.

``ServedAdapter`` is the ``Adapter`` (registry/contexts/flows.py) that jobs
(``Registry.run_adaptation``), re-adaptation (``Registry.readapt``) and the demo use. It
holds the version's loaded ``Runtime`` (the server's model cache lends it, so the ONNX
sessions are not built twice), reads the stored trials with the one trial reader, runs the
validation-gated ``runtime.adapt.adapt_context`` (torch-free) and returns the typed record
the registry stores.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from registry.contexts.entities import Context
from registry.contexts.flows import AdaptOutcome, AdaptRequest
from registry.contexts.records import Readout, Validation
from registry.models.entities import ModelVersion
from registry.models.registration import DEFAULT_ENCODING
from signals.swab import file_layout
from signals.trial import Trial, decode_trial

if TYPE_CHECKING:  # runtime.adapt loads onnxruntime: the registry imports it only to fit
    from runtime.adapt import AdaptationOutcome, Candidate, Encoding, Mode
    from runtime.onnx_runtime import Runtime


def encoding_of(version: ModelVersion) -> Encoding:
    """Return how contexts of this version are fitted: the features its backbone saw.

    "stream" (state carried over whole trials, as the stream engine runs) unless the
    version's metadata says "window" (fresh windows of T samples, as the window endpoint
    computes); ``metadata_from_spec`` records it.
    """
    encoding = str(version.extra.get("encoding", DEFAULT_ENCODING))
    if encoding not in ("stream", "window"):
        raise ValueError(f"model {version.ref}: unknown encoding {encoding!r} in its "
                         "metadata; expected 'stream' or 'window'")
    return "window" if encoding == "window" else "stream"


def readout_of(ctx: Context) -> tuple[NDArray[np.float64], float] | None:
    """Return a context's own readout (mode z+readout) as (w, b), or None for the shared one."""
    readout = ctx.current.readout
    if readout is None:
        return None
    return np.asarray(readout.w, dtype=np.float64), readout.b


def candidate_of(ctx: Context | None) -> Candidate | None:
    """Return the served revision of an active context as the gate's incumbent."""
    from runtime.adapt import Candidate

    if ctx is None or ctx.status != "active":
        return None
    return Candidate(z=np.asarray(ctx.current.z, dtype=np.float64), readout=readout_of(ctx),
                     support_digests=frozenset(ctx.current.support_digests))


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


def read_trials(version: ModelVersion, files: Sequence[tuple[str, bytes]]) -> list[Trial]:
    """Read stored support trials (checked at upload) in the version's trial format."""
    schema = file_layout(version.signals)
    return [decode_trial(data, name, schema=schema, require_label=True) for name, data in files]


@dataclass(frozen=True)
class ServedAdapter:
    """Fits contexts on one loaded version with the gate's settings (an ``Adapter``).

    ``mode`` and ``margin`` None: the gate's defaults (``runtime.adapt.DEFAULT_MODE``,
    ``DEFAULT_MARGIN``).
    """

    runtime: Runtime
    mode: Mode | None = None
    margin: float | None = None
    gate: bool = True

    def __call__(self, request: AdaptRequest, /) -> AdaptOutcome:
        """Fit the request's context on its trials; the gate compares with ``current``."""
        from runtime.adapt import DEFAULT_MARGIN, DEFAULT_MODE, adapt_context

        trials = read_trials(request.version, [(t.filename, data) for t, data in request.trials])
        return to_record(adapt_context(
            self.runtime, trials, mode=DEFAULT_MODE if self.mode is None else self.mode,
            encoding=encoding_of(request.version), current=candidate_of(request.current),
            digests=[t.digest for t, _ in request.trials],
            margin=DEFAULT_MARGIN if self.margin is None else self.margin, gate=self.gate))
