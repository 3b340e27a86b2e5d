"""Support trials as the fit sees them: encoded once, labelled samples pooled and strided.

The backbone is frozen, so the LSTM features of the support trials do not depend on the
context: each trial goes through the ONNX encoder once (as a stream from a zero state, or
as fresh windows) and every fit after that runs on the cached features.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from physics.trial import FEATURES, Trial
from runtime.adapt.modes import AdaptationError, AdaptConfig
from runtime.head_np import F64
from runtime.onnx_runtime import Runtime


@dataclass
class Support:
    """Cached features of labelled support samples and their normalised labels."""

    features: F64  # (N, d_h)
    y_norm: F64  # (N,)
    y_adc: F64  # (N,)
    encode_seconds: float = 0.0


def trial_arrays(trial: Trial, feature_names: Sequence[str] = FEATURES, label: str = "fsr"
                 ) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """Return a trial's raw inputs (N, F) float32 and its label (N,) (NaN if unlabelled)."""
    x = trial.frame.loc[:, list(feature_names)].to_numpy(dtype=np.float32)
    y = (trial.frame[label].to_numpy(dtype=np.float64) if label in trial.frame.columns
         else np.full(len(x), np.nan))
    return x, y


def labelled_count(trials: Sequence[Trial], label: str) -> int:
    """Return the number of labelled samples over the trials."""
    return sum(int(t.frame[label].notna().sum()) for t in trials if label in t.frame.columns)


def stream_features(rt: Runtime, xs: Sequence[NDArray[np.float32]]) -> list[NDArray[np.float32]]:
    """Run whole trials through the streaming encoder from a zero state, in one batch."""
    if not xs:
        return []
    n = max(len(x) for x in xs)
    # End-padding is harmless: the LSTM is causal, padded steps come after the real ones.
    batch = np.zeros((len(xs), n, xs[0].shape[1]), np.float32)
    for i, x in enumerate(xs):
        batch[i, : len(x)] = x
    feats, _ = rt.encode_stream(batch)
    return [feats[i, : len(x)] for i, x in enumerate(xs)]


def window_features(rt: Runtime, x: NDArray[np.float32], ends: NDArray[np.int64], T: int
                    ) -> NDArray[np.float32]:
    """Encode fresh windows of T samples ending at ``ends`` (edge-padded like training)."""
    padded = np.concatenate([np.repeat(x[:1], T - 1, axis=0), x])
    view = np.lib.stride_tricks.sliding_window_view(padded, T, axis=0)  # (N, F, T)
    return rt.encode(np.ascontiguousarray(view[ends].transpose(0, 2, 1)))


def encode_each(rt: Runtime, trials: Sequence[Trial], cfg: AdaptConfig, *, stride: int = 1
                ) -> list[Support]:
    """Encode every stride-th labelled sample of each trial (features are context-free)."""
    start = time.perf_counter()
    label = rt.spec.signals.label.name
    arrays = [trial_arrays(t, rt.spec.feature_names or FEATURES, label) for t in trials]
    ends = [np.flatnonzero(np.isfinite(y))[::stride] for _, y in arrays]
    if cfg.encoding == "stream":
        feats = [f[e] for f, e in zip(stream_features(rt, [x for x, _ in arrays]), ends,
                                      strict=True)]
    elif cfg.encoding == "window":
        T = cfg.window or rt.spec.window
        feats = [window_features(rt, x, e, T) for (x, _), e in zip(arrays, ends, strict=True)]
    else:
        raise AdaptationError(f"unknown encoding {cfg.encoding!r}; expected 'stream' or 'window'")
    h = rt.head
    secs = (time.perf_counter() - start) / max(len(trials), 1)
    return [Support(features=f.astype(np.float64), y_norm=(y[e] - h.y_mean) / h.y_std,
                    y_adc=y[e], encode_seconds=secs)
            for f, (_, y), e in zip(feats, arrays, ends, strict=True)]


def combine(parts: Sequence[Support], max_rows: int = 0) -> Support:
    """Concatenate per-trial supports, keeping at most max_rows evenly strided rows."""
    if not parts:
        return Support(np.zeros((0, 128)), np.zeros(0), np.zeros(0))
    total = sum(len(p.y_norm) for p in parts)
    stride = max(1, math.ceil(total / max_rows)) if max_rows else 1
    return Support(features=np.concatenate([p.features[::stride] for p in parts]),
                   y_norm=np.concatenate([p.y_norm[::stride] for p in parts]),
                   y_adc=np.concatenate([p.y_adc[::stride] for p in parts]),
                   encode_seconds=sum(p.encode_seconds for p in parts))


def encode(rt: Runtime, trials: Sequence[Trial], cfg: AdaptConfig) -> Support:
    """Encode trials once and pool their labelled samples (≤ cfg.max_rows, strided)."""
    total = labelled_count(trials, rt.spec.signals.label.name)
    stride = max(1, math.ceil(total / cfg.max_rows)) if cfg.max_rows else 1
    return combine(encode_each(rt, trials, cfg, stride=stride))
