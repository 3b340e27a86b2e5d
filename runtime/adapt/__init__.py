"""Few-shot adaptation of a context from K support trials, torch-free.

The backbone, projectors and head are frozen, so the LSTM features of the support
trials do not depend on the context: encode them once with the ONNX encoder, then
optimise only z (d_z = 8 numbers; optionally also a readout copy owned by the new
context) on the cached features with L-BFGS and the analytic gradient of
runtime/head_np.py. A new context starts at z = 0 (paper). Loss: mean squared error in
normalised units plus a small L2 pull (z towards 0, the readout copy towards the
shared readout) that keeps K = 1 fits from running off.

The package holds one concept per module: ``modes`` (the modes and ``AdaptConfig``),
``support`` (encoding support trials once), ``fit`` (one L-BFGS fit of a context) and
``gate`` (the validation-gated ``adapt_context``). Import from ``runtime.adapt``.
"""

from __future__ import annotations

from runtime.adapt.fit import AdaptResult, adapt, fit_context
from runtime.adapt.gate import (
    AdaptationOutcome,
    Candidate,
    Decision,
    Validation,
    adapt_context,
)
from runtime.adapt.modes import (
    CV_TOL,
    DEFAULT_MARGIN,
    DEFAULT_MODE,
    FIT_MODES,
    MODES,
    AdaptationError,
    AdaptConfig,
    Encoding,
    FitMode,
    Mode,
)
from runtime.adapt.support import (
    Support,
    combine,
    encode,
    encode_each,
    stream_features,
    trial_arrays,
    window_features,
)

__all__ = [
    "CV_TOL", "DEFAULT_MARGIN", "DEFAULT_MODE", "FIT_MODES", "MODES", "AdaptConfig",
    "AdaptResult", "AdaptationError", "AdaptationOutcome", "Candidate", "Decision", "Encoding",
    "FitMode", "Mode",
    "Support", "Validation", "adapt", "adapt_context", "combine", "encode", "encode_each",
    "fit_context", "stream_features", "trial_arrays", "window_features",
]
