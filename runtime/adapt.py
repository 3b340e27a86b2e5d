"""Few-shot adaptation of a context from K support trials, torch-free.

The backbone, projectors and head are frozen, so the LSTM features of the support
trials do not depend on the context: encode them once with the ONNX encoder, then
optimise only z (d_z = 8 numbers; optionally also a readout copy owned by the new
context) on the cached features with L-BFGS and the analytic gradient of
runtime/head_np.py. A new context starts at z = 0 (paper). Loss: mean squared error in
normalised units plus a small L2 pull (z towards 0, the readout copy towards the
shared readout) that keeps K = 1 fits from running off.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from physics.trial import FEATURES, Trial
from runtime.head_np import F64, FilmHead, loss_and_grad, loss_and_grad_projected
from runtime.onnx_runtime import Runtime

log = logging.getLogger(__name__)

Mode = Literal["z", "z+readout"]
Encoding = Literal["stream", "window"]
MODES: tuple[str, ...] = ("z", "z+readout")


@dataclass
class AdaptConfig:
    """How a context is fitted."""

    k: int = 5  # support trials used (the first k given)
    mode: Mode = "z"
    init: Literal["zero", "baseline"] = "zero"
    encoding: Encoding = "stream"  # how the backbone was trained and the server runs
    window: int = 0  # window length for encoding="window" (0: the artifact's)
    max_rows: int = 2000  # labelled samples kept (evenly strided): 300 Hz is oversampled
    l2_z: float = 1e-4
    l2_readout: float = 1e-2
    max_iter: int = 300
    tol: float = 1e-9  # L-BFGS-B relative loss reduction to stop at


@dataclass
class Support:
    """Cached features of labelled support samples and their normalised labels."""

    features: F64  # (N, d_h)
    y_norm: F64  # (N,)
    y_adc: F64  # (N,)
    encode_seconds: float = 0.0


@dataclass
class AdaptResult:
    """A fitted context: z, its own readout (mode z+readout) and how the fit went."""

    z: F64
    readout: tuple[F64, float] | None
    mode: str
    k: int
    support_rmse_start: float  # ADC, at the initial context
    support_rmse: float  # ADC, after the fit
    n_rows: int
    n_iter: int
    fit_seconds: float
    encode_seconds: float
    residuals: F64 = field(default_factory=lambda: np.zeros(0))  # support, ADC (y − ŷ)

    @property
    def seconds(self) -> float:
        """Wall-clock of the whole adaptation (encoding + fit)."""
        return self.fit_seconds + self.encode_seconds


def trial_arrays(trial: Trial, feature_names: Sequence[str] = FEATURES
                 ) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """Return a trial's raw inputs (N, F) float32 and FSR label (N,) (NaN if unlabelled)."""
    x = trial.frame.loc[:, list(feature_names)].to_numpy(dtype=np.float32)
    y = (trial.frame["fsr"].to_numpy(dtype=np.float64) if trial.has_label
         else np.full(len(x), np.nan))
    return x, y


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
    arrays = [trial_arrays(t, rt.spec.feature_names or FEATURES) for t in trials]
    ends = [np.flatnonzero(np.isfinite(y))[::stride] for _, y in arrays]
    if cfg.encoding == "stream":
        feats = [f[e] for f, e in zip(stream_features(rt, [x for x, _ in arrays]), ends,
                                      strict=True)]
    elif cfg.encoding == "window":
        T = cfg.window or rt.spec.window
        feats = [window_features(rt, x, e, T) for (x, _), e in zip(arrays, ends, strict=True)]
    else:
        raise ValueError(f"unknown encoding {cfg.encoding!r}; expected 'stream' or 'window'")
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
    total = sum(int(t.frame["fsr"].notna().sum()) if t.has_label else 0 for t in trials)
    stride = max(1, math.ceil(total / cfg.max_rows)) if cfg.max_rows else 1
    return combine(encode_each(rt, trials, cfg, stride=stride))


def fit_context(head: FilmHead, support: Support, cfg: AdaptConfig) -> AdaptResult:
    """Optimise z (and a readout copy in mode z+readout) on cached support features."""
    if cfg.mode not in MODES:
        raise ValueError(f"unknown adaptation mode {cfg.mode!r}; expected one of {MODES}")
    if len(support.y_norm) == 0:
        raise ValueError("no labelled support samples: adaptation needs trials with an FSR "
                         "label (`fsr` column)")
    start = time.perf_counter()
    d_z, w0, c0 = head.d_z, head.readout_w, head.readout_b
    z_init = np.zeros(d_z) if cfg.init == "zero" else np.array(head.z0)
    with_readout = cfg.mode == "z+readout"
    h, yn = support.features, support.y_norm

    def objective(z: F64) -> tuple[float, F64]:
        if with_readout:
            loss, dz, _, _ = loss_and_grad_projected(head, h, yn, z, cfg.l2_readout)
        else:
            loss, dz, _, _ = loss_and_grad(head, h, yn, z, w0, c0)
        return loss + cfg.l2_z * float(z @ z), dz + 2 * cfg.l2_z * z

    rmse0 = _rmse_adc(head, support, z_init, None)
    # Multi-threaded BLAS on these small products spins against other work on a shared
    # machine (measured 10-50x slower); one thread is fastest here.
    with threadpool_limits(limits=1, user_api="blas"):
        res = minimize(objective, z_init, jac=True, method="L-BFGS-B",
                       options={"maxiter": cfg.max_iter, "ftol": cfg.tol, "gtol": 1e-7})
        z = np.asarray(res.x, dtype=np.float64)
        w, c = (loss_and_grad_projected(head, h, yn, z, cfg.l2_readout)[2:] if with_readout
                else (w0, c0))
    readout = (w.copy(), c) if with_readout else None
    pred = head.predict(h, z, readout)
    resid = support.y_adc - pred
    out = AdaptResult(z=z.copy(), readout=readout, mode=cfg.mode, k=cfg.k,
                      support_rmse_start=rmse0, support_rmse=float(np.sqrt(np.mean(resid ** 2))),
                      n_rows=len(yn), n_iter=int(res.nit), fit_seconds=time.perf_counter() - start,
                      encode_seconds=support.encode_seconds, residuals=resid)
    log.info("adapted %s on %d rows: support RMSE %.2f → %.2f ADC in %d iterations, %.3f s",
             cfg.mode, out.n_rows, rmse0, out.support_rmse, out.n_iter, out.seconds)
    return out


def _rmse_adc(head: FilmHead, support: Support, z: F64,
              readout: tuple[F64, float] | None) -> float:
    pred = head.predict(support.features, z, readout)
    return float(np.sqrt(np.mean((support.y_adc - pred) ** 2)))


def adapt(rt: Runtime, trials: Sequence[Trial], cfg: AdaptConfig | None = None) -> AdaptResult:
    """Adapt a new context from the first ``cfg.k`` labelled support trials."""
    cfg = cfg or AdaptConfig()
    if len(trials) < cfg.k:
        raise ValueError(f"adaptation needs k={cfg.k} support trials, got {len(trials)}")
    return fit_context(rt.head, encode(rt, trials[: cfg.k], cfg), cfg)
