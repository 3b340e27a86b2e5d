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
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from physics.trial import FEATURES, Trial
from runtime.head_np import F64, FilmHead, loss_and_grad, loss_and_grad_projected
from runtime.onnx_runtime import Runtime

log = logging.getLogger(__name__)

# The one definition of the adaptation modes (the API, the jobs and the CLI import these).
# FitMode: what the solver fits; Mode: what a caller may ask for ("auto" lets the gate's
# cross-validation choose between the two fit modes).
FitMode = Literal["z", "z+readout"]
Mode = Literal["auto", "z", "z+readout"]
Encoding = Literal["stream", "window"]
FIT_MODES: tuple[FitMode, ...] = get_args(FitMode)
MODES: tuple[Mode, ...] = get_args(Mode)
DEFAULT_MODE: Mode = "auto"
DEFAULT_MARGIN = 0.03  # a new revision must beat z₀ and the current one by 3 % (CV RMSE)
CV_TOL = 1e-6  # L-BFGS-B tolerance of the cross-validation folds (see adapt_context)


@dataclass
class AdaptConfig:
    """How a context is fitted."""

    k: int = 5  # support trials used (the first k given)
    mode: FitMode = "z"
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
    if cfg.mode not in FIT_MODES:
        raise ValueError(f"unknown adaptation mode {cfg.mode!r}; expected one of {FIT_MODES}")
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
    log.debug("adapted %s on %d rows: support RMSE %.2f → %.2f ADC in %d iterations, %.3f s",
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


# ---------------------------------------------------------------- validation-gated adaptation

Decision = Literal["accepted", "rejected"]


@dataclass(frozen=True)
class Candidate:
    """The revision served now: its z, own readout (if any) and the trials it was fitted on."""

    z: F64
    readout: tuple[F64, float] | None = None
    support_digests: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Validation:
    """Leave-one-trial-out RMSE [ADC] of every candidate, pooled over the held-out samples.

    ``z0`` is fitted on nothing here, so its RMSE on all support samples is out of sample.
    ``z`` and ``z_readout`` come from K fits that each leave one trial out and are scored
    on it. ``current`` is the served revision scored on the ``current_trials`` support
    trials it was *not* fitted on (all of them if it was fitted on all: then it is in
    sample, which only makes the gate stricter); ``new_on_current_trials`` is the chosen
    fit's held-out RMSE on those same trials, so the two are compared like for like.
    None: not available (no current revision, or fewer than two trials).
    """

    z0: float
    current: float | None
    z: float | None
    z_readout: float | None
    folds: int
    margin: float
    current_trials: int = 0
    new_on_current_trials: float | None = None

    def of(self, mode: FitMode) -> float | None:
        """Return the cross-validated RMSE of one fit mode."""
        return self.z if mode == "z" else self.z_readout

    def as_dict(self) -> dict[str, float | int | None]:
        """Return the figures as stored with the job and the revision (JSON)."""
        return {"z0": self.z0, "current": self.current, "z": self.z,
                "z+readout": self.z_readout, "folds": self.folds, "margin": self.margin,
                "current_trials": self.current_trials,
                "new_on_current_trials": self.new_on_current_trials}


@dataclass(frozen=True)
class AdaptationOutcome:
    """What one gated adaptation produced: the figures, the decision and the fitted context."""

    decision: Decision
    reason: str
    requested: Mode
    mode: FitMode  # the fit mode chosen (``requested`` unless it was "auto")
    validation: Validation
    z: tuple[float, ...]
    readout: tuple[tuple[float, ...], float] | None
    rmse_before: float  # in-sample support RMSE [ADC] under z₀ (what the job showed before)
    rmse_after: float  # in-sample support RMSE [ADC] of the fit on all support trials
    n_rows: int
    seconds: float

    @property
    def accepted(self) -> bool:
        """Return whether the new revision may become current."""
        return self.decision == "accepted"

    def readout_dict(self) -> dict[str, Any] | None:
        """Return the readout as the context bank stores it (``{"w": [...], "b": ...}``)."""
        if self.readout is None:
            return None
        return {"w": list(self.readout[0]), "b": self.readout[1]}


def _pooled_rmse(residuals: Sequence[F64]) -> float:
    pooled = np.concatenate(list(residuals))
    return float(np.sqrt(np.mean(pooled ** 2)))


def _loo_residuals(head: FilmHead, parts: Sequence[Support], cfgs: dict[FitMode, AdaptConfig]
                   ) -> dict[FitMode, list[F64]]:
    """Fit on all trials but one, per fit mode; return the held-out trials' residuals."""
    residuals: dict[FitMode, list[F64]] = {m: [] for m in FIT_MODES}
    for i, held in enumerate(parts):
        train = combine([p for j, p in enumerate(parts) if j != i])
        for mode in FIT_MODES:
            fit = fit_context(head, train, cfgs[mode])
            residuals[mode].append(held.y_adc - head.predict(held.features, fit.z, fit.readout))
    return residuals


def _decide(val: Validation, mode: FitMode, k: int) -> tuple[Decision, str]:
    """Accept only a fit whose CV RMSE beats z₀ and the current revision by the margin."""
    new = val.of(mode)
    if new is None:
        return "rejected", (f"leave-one-trial-out validation needs at least 2 support "
                            f"trials; got {k}")
    keep = 1.0 - val.margin
    words = [f"cross-validated RMSE {new:.2f} ADC ({mode}) vs z₀ {val.z0:.2f} "
             f"(needs ≤ {keep * val.z0:.2f})"]
    ok = new <= keep * val.z0
    if val.current is not None and val.new_on_current_trials is not None:
        ok = ok and val.new_on_current_trials <= keep * val.current
        where = (f"the {val.current_trials} trial(s) it was not fitted on"
                 if val.current_trials < val.folds else "these trials")
        words.append(f"{val.new_on_current_trials:.2f} vs the current revision "
                     f"{val.current:.2f} on {where} (needs ≤ {keep * val.current:.2f})")
    verdict = "; ".join(words) + f"; margin {val.margin:.0%}"
    return ("accepted" if ok else "rejected"), verdict


def adapt_context(rt: Runtime, trials: Sequence[Trial], *, mode: Mode = DEFAULT_MODE,
                  encoding: Encoding = "stream", current: Candidate | None = None,
                  digests: Sequence[str] = (), margin: float = DEFAULT_MARGIN,
                  gate: bool = True, cfg: AdaptConfig | None = None) -> AdaptationOutcome:
    """Fit a context on all support trials and decide, by leave-one-trial-out CV, if it is used.

    The project's one adapter: the job runner, ``tipforce contexts readapt`` and the demo
    call it. Features are encoded once per trial (they do not depend on the context), so
    cross-validation costs 2·K small L-BFGS fits on cached features, not K encoder passes.
    ``mode="auto"`` takes z + readout only when its CV RMSE beats z-only's by the margin
    (the extra parameters must earn their place), else z-only. ``digests`` name the
    trials (same order) so the current revision is scored on trials it was not fitted on.
    ``gate=False`` still measures everything but accepts every fit (the behaviour before
    the gate; for labs that validate elsewhere, and for tests of other properties).
    """
    if mode not in MODES:
        raise ValueError(f"unknown adaptation mode {mode!r}; expected one of {MODES}")
    if not 0.0 <= margin < 1.0:
        raise ValueError(f"margin must be in [0, 1); got {margin}")
    if not trials:
        raise ValueError("adaptation needs at least one labelled support trial")
    if digests and len(digests) != len(trials):
        raise ValueError(f"got {len(digests)} digests for {len(trials)} trials")
    start = time.perf_counter()
    base = replace(cfg or AdaptConfig(), k=len(trials), encoding=encoding)
    total = sum(int(t.frame["fsr"].notna().sum()) if t.has_label else 0 for t in trials)
    stride = max(1, math.ceil(total / base.max_rows)) if base.max_rows else 1
    parts = encode_each(rt, trials, base, stride=stride)
    for i, part in enumerate(parts):
        if len(part.y_adc) == 0:
            raise ValueError(f"support trial {i} has no labelled samples (`fsr` column)")
    head, everything = rt.head, combine(parts)
    cfgs = {m: replace(base, mode=m) for m in FIT_MODES}
    # The 2·K fold fits stop at a looser tolerance: their held-out RMSE moves in the 4th
    # digit (measured on the synthetic benchmark: 55.307 vs 55.341 ADC) for 2-3× fewer
    # evaluations. The served fit below keeps cfg.tol.
    fold_cfgs = {m: replace(c, tol=max(c.tol, CV_TOL)) for m, c in cfgs.items()}
    loo = _loo_residuals(head, parts, fold_cfgs) if len(parts) >= 2 else {}
    cv = {m: _pooled_rmse(r) for m, r in loo.items()}
    chosen: FitMode
    if mode != "auto":
        chosen = mode
    else:
        chosen = ("z+readout" if loo and cv["z+readout"] <= (1.0 - margin) * cv["z"]
                  else "z")
    current_rmse = new_on_current = None
    fresh: list[int] = []
    if current is not None:
        fresh = [i for i, d in enumerate(digests) if d not in current.support_digests]
        fresh = fresh or list(range(len(parts)))  # all seen: in sample (stricter)
        current_rmse = _pooled_rmse([
            parts[i].y_adc - head.predict(parts[i].features, current.z, current.readout)
            for i in fresh])
        if loo:
            new_on_current = _pooled_rmse([loo[chosen][i] for i in fresh])
    z0_rmse = _pooled_rmse([everything.y_adc - head.predict(everything.features,
                                                            np.asarray(head.z0), None)])
    val = Validation(z0=z0_rmse, current=current_rmse, z=cv.get("z"),
                     z_readout=cv.get("z+readout"), folds=len(parts), margin=margin,
                     current_trials=len(fresh), new_on_current_trials=new_on_current)
    final = fit_context(head, everything, cfgs[chosen])
    decision, reason = _decide(val, chosen, len(parts))
    if not gate:
        decision, reason = "accepted", f"gate off (would have been {decision}): {reason}"
    readout = ((tuple(float(v) for v in final.readout[0]), float(final.readout[1]))
               if final.readout is not None else None)
    out = AdaptationOutcome(
        decision=decision, reason=reason, requested=mode, mode=chosen, validation=val,
        z=tuple(float(v) for v in final.z), readout=readout, rmse_before=val.z0,
        rmse_after=final.support_rmse, n_rows=final.n_rows,
        seconds=time.perf_counter() - start)
    log.info("gated adaptation (%s → %s, K=%d): %s — %s in %.3f s", mode, chosen, len(parts),
             decision, reason, out.seconds)
    return out
