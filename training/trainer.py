"""Adam + early stopping on an inner split of the training trials, deterministic on CPU.

One recipe for every architecture (``formulation="windows"``, the default): overlapping
windows from random training trials, the same Adam settings, batch, schedule and stopping
rule for all five. A sequence model (LSTM, CNN, TCN) gets windows of T + K samples and a
loss on each of the last K steps (the first T warm it up); a window model (MLP,
Transformer) gets windows of T and the one label at the end. ``tbptt`` (alias
``efficient``) keeps the older per-architecture formulations (TBPTT streams for the LSTM,
whole chunks for the causal convs); ``naive`` recomputes every window from scratch with
one label each (the baseline the speed benchmark compares against).

Held out: early stopping and the learning-rate schedule watch ``inner_val_fraction`` of
the *training* trials (drawn with the seed); ``splits.val`` is never seen during training
(``score_heldout`` only records its RMSE per epoch, for the speed benchmark).
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from signals.schema import SignalSchema
from signals.swab import SWAB, label_unit
from training import formulations as fm
from training.budget import Budget
from training.data import Splits, TrialData, Windows
from training.models import architecture, build_model, count_parameters
from training.progress import EpochBar

log = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    """Everything that decides a training run (recorded in the checkpoint)."""

    arch: str = "lstm"
    model: dict[str, Any] = field(default_factory=dict)  # overrides of the model config
    T: int = 100  # window length (window models), burn-in (sequence models), evaluation
    formulation: str = "windows"  # the shared recipe; "tbptt"/"efficient" or "naive"
    labels_per_window: int = 100  # K: labelled steps after the burn-in (sequence models)
    inner_val_fraction: float = 0.15  # training trials held back for early stopping
    score_heldout: bool = False  # record splits.val RMSE per epoch (never used to decide)
    lr: float = 1e-3
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    lr_decay: float = 0.5  # multiply lr by this when val loss stalls for lr_patience epochs
    lr_patience: int = 2
    max_epochs: int = 40
    patience: int = 6
    max_minutes: float | None = None  # cap on training, counted on budget_clock
    budget_clock: str = "cpu"  # "cpu": process CPU time / threads; "wall" (training/budget.py)
    seed: int = 0
    # One thread: on a shared 2-core machine a second OpenMP thread mostly spin-waits.
    threads: int = 1
    # stream mode (recurrent)
    stream_batch: int = 16
    seg_len: int = 3000
    chunk: int = 300
    burn_in: int = 300
    # conv mode (causal convolutions)
    conv_batch: int = 32
    conv_chunk: int = 512
    # the window recipe (all architectures), window mode and naive. Fixed for issue #14
    # before any table was trained with it; profiled on the shared 2-core machine: the LSTM
    # does ~200 windows of T + K = 200 per second, so an epoch of 10k windows takes ~50 s.
    window_batch: int = 64
    train_stride: int = 4  # window models: a random 1-in-k subset of windows each epoch
    windows_per_epoch: int | None = 10_000
    val_stride: int = 4  # validation windows used for early stopping (window mode)
    # How a recurrent model learns a trial's first samples (formulations.seq_window_batches):
    # "pad" (edge padding, the swab benchmark's recipe), "zero" (a zero state at the first
    # sample, as a stream serves it), "auto" ("zero" for data of any schema but the swab's,
    # whose trials start at rest).
    trial_start: str = "auto"

    def recipe(self) -> dict[str, Any]:
        """Return the settings every architecture shares under this config (for reports)."""
        keys = ("formulation", "T", "labels_per_window", "lr", "weight_decay", "grad_clip",
                "lr_decay", "lr_patience", "max_epochs", "patience", "max_minutes", "budget_clock",
                "window_batch", "windows_per_epoch", "inner_val_fraction", "val_stride")
        return {k: getattr(self, k) for k in keys}


@dataclass
class EpochLog:
    """One epoch of training."""

    epoch: int
    train_loss: float
    val_loss: float  # on the early-stopping trials (the inner split of the training trials)
    val_rmse_adc: float  # the same, in ADC
    seconds: float  # wall-clock since the start of training
    samples: int  # labelled samples whose loss was back-propagated this epoch
    heldout_rmse_adc: float | None = None  # splits.val, only with score_heldout

@dataclass
class TrainResult:
    """A trained model (best validation epoch restored) and how it got there."""

    model: nn.Module
    config: TrainConfig
    history: list[EpochLog]
    best_epoch: int
    seconds: float
    n_params: int


def set_determinism(seed: int, threads: int) -> None:
    """Seed torch and fix the thread count so CPU runs repeat bit for bit."""
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


FORMULATIONS = ("windows", "tbptt", "efficient", "naive")


def model_mode(cfg: TrainConfig) -> str:
    """Return how a model of ``cfg`` is evaluated (and deployed): stream, conv or window."""
    if cfg.formulation not in FORMULATIONS:
        raise ValueError(f"unknown formulation {cfg.formulation!r}; expected "
                         f"{'|'.join(FORMULATIONS)} (efficient = tbptt)")
    if cfg.formulation == "naive":
        return "window"
    return architecture(cfg.arch).mode


def train_mode(cfg: TrainConfig) -> str:
    """Return how ``cfg`` trains: seqwin, window, stream or conv (see formulations)."""
    mode = model_mode(cfg)
    if cfg.formulation == "windows":
        return "seqwin" if mode in ("stream", "conv") else "window"
    return mode


def inner_split(trials: list[TrialData], fraction: float, seed: int
                ) -> tuple[list[TrialData], list[TrialData]]:
    """Return (fit, stop) trials: ⌈fraction·n⌉ (≥ 1, < n) random trials held back.

    With a single trial (or fraction 0) the trial is used for both, and the log says so.
    """
    n = len(trials)
    k = min(n - 1, max(1, math.ceil(fraction * n))) if fraction > 0 else 0
    if k <= 0:
        log.warning("early stopping on the training trials themselves (%d trial(s))", n)
        return trials, trials
    pick = set(np.random.default_rng([seed, 0x1A5]).choice(n, size=k, replace=False).tolist())
    return ([t for i, t in enumerate(trials) if i not in pick],
            [t for i, t in enumerate(trials) if i in pick])


def make_model(cfg: TrainConfig, n_features: int) -> nn.Module:
    """Build the model of ``cfg`` for ``n_features`` inputs."""
    overrides = dict(cfg.model)
    overrides["n_features"] = n_features
    fields = architecture(cfg.arch).config_cls.__dataclass_fields__
    if "T" in fields:
        overrides.setdefault("T", cfg.T)
    return build_model(cfg.arch, **overrides)


def predict(model: nn.Module, trials: list[TrialData], mode: str, T: int,
            stride: int = 1) -> list[fm.Prediction]:
    """Predict normalised force per trial in the given mode."""
    model.eval()
    if mode == "stream":
        return fm.predict_stream(model, trials)
    if mode == "conv":
        return fm.predict_conv(model, trials)
    return fm.predict_windows(model, trials, T, stride=stride)


def validation_loss(model: nn.Module, trials: list[TrialData], mode: str, T: int,
                    stride: int, y_std: float) -> tuple[float, float]:
    """Return pooled normalised MSE and RMSE in ADC over the validation trials."""
    preds = predict(model, trials, mode, T, stride)
    err = np.concatenate([p.y_norm - tr.y[p.t] for p, tr in zip(preds, trials, strict=True)])
    mse = float(np.mean(err.astype(np.float64) ** 2))
    return mse, math.sqrt(mse) * y_std


def starts_from_zero(trial_start: str, schema: SignalSchema) -> bool:
    """Return whether a recurrent model learns trial starts from a zero state."""
    if trial_start not in ("auto", "pad", "zero"):
        raise ValueError(f"trial_start {trial_start!r}: expected auto, pad or zero")
    return trial_start == "zero" or (trial_start == "auto" and schema != SWAB)


def _batches(model: Any, fit: list[TrialData], cfg: TrainConfig, mode: str,
             rng: np.random.Generator, cache: dict[str, Windows], zero_start: bool = False
             ) -> Iterator[tuple[torch.Tensor, torch.Tensor, bool]]:
    """Yield (inputs, labels, is_stream_chunk_start) work items of one epoch."""
    if mode == "seqwin":
        # The windows (a view over the trials, concatenated once) are cached for the run.
        if "seq" not in cache:
            cache["seq"] = Windows(fit, cfg.T + cfg.labels_per_window)
        for x, y in fm.seq_window_batches(cache["seq"], batch=cfg.window_batch,
                                          labels=cfg.labels_per_window, rng=rng,
                                          limit=cfg.windows_per_epoch,
                                          zero_start=zero_start and model_mode(cfg) == "stream"):
            yield x, y, True
    elif mode == "stream":
        for x, y in fm.stream_batches(fit, batch=cfg.stream_batch,
                                      seg_len=cfg.seg_len, chunk=cfg.chunk,
                                      burn_in=cfg.burn_in, rng=rng):
            for k, (xc, yc) in enumerate(fm.tbptt_chunks(x, y, cfg.chunk)):
                yield xc, yc, k == 0
    elif mode == "conv":
        field_ = int(model.receptive_field)
        if "conv" not in cache:
            cache["conv"] = Windows(fit, cfg.conv_chunk + field_ - 1)
        for x, y in fm.conv_batches(fit, batch=cfg.conv_batch, chunk=cfg.conv_chunk,
                                    field=field_, rng=rng, windows=cache["conv"]):
            yield x, y, True
    else:
        if "win" not in cache:
            cache["win"] = Windows(fit, cfg.T)
        for x, y in fm.window_batches(cache["win"], batch=cfg.window_batch,
                                      stride=cfg.train_stride, rng=rng,
                                      limit=cfg.windows_per_epoch):
            yield x, y, True


def _forward(model: Any, x: torch.Tensor, y: torch.Tensor, mode: str, state: Any
             ) -> tuple[torch.Tensor, Any]:
    """Return the outputs aligned with the labels y (and the carried state in stream mode)."""
    if mode == "stream":
        out, state = model.forward_seq(x, state)
        return out, tuple((h.detach(), c.detach()) for h, c in state)
    if mode == "seqwin":
        seq = model.forward_seq(x)
        seq = seq[0] if isinstance(seq, tuple) else seq  # the LSTM also returns its state
        return seq[:, -y.shape[1]:], None
    if mode == "conv":
        return model.forward_seq(x)[:, -y.shape[1]:], None
    return model(x), None


def train(splits: Splits, cfg: TrainConfig, *, progress: bool = False,
          on_epoch: Callable[[EpochLog], None] | None = None) -> TrainResult:
    """Train ``cfg.arch`` on the fit part of ``splits.train``; stop on its inner split."""
    set_determinism(cfg.seed, cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    mode, tmode = model_mode(cfg), train_mode(cfg)
    fit, stop = inner_split(splits.train, cfg.inner_val_fraction, cfg.seed)
    model: Any = make_model(cfg, len(splits.features))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt, factor=cfg.lr_decay, patience=cfg.lr_patience, min_lr=cfg.lr * 1e-2)
    val_stride = cfg.val_stride if mode == "window" else 1
    history: list[EpochLog] = []
    best = (math.inf, 0, copy.deepcopy(model.state_dict()))
    cache: dict[str, Windows] = {}
    start, excluded = time.perf_counter(), 0.0
    budget = Budget(cfg.max_minutes, clock=cfg.budget_clock, threads=cfg.threads)
    schema = getattr(splits, "schema", SWAB)
    zero = starts_from_zero(cfg.trial_start, schema)
    unit = label_unit(schema)
    bar = EpochBar(progress, f"{cfg.arch} seed {cfg.seed}", cfg.max_epochs)
    with bar:
        for epoch in range(1, cfg.max_epochs + 1):
            model.train()
            total, n_samples, state = 0.0, 0, None
            for x, y, fresh in _batches(model, fit, cfg, tmode, rng, cache, zero):
                if fresh:
                    state = None
                out, state = _forward(model, x, y, tmode, state)
                loss = fm.masked_mse(out, y)
                if loss is None:
                    continue
                opt.zero_grad(set_to_none=True)
                loss.backward()  # type: ignore[no-untyped-call]
                nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                opt.step()
                n = int(torch.isfinite(y).sum())
                total += float(loss.detach()) * n
                n_samples += n
                if budget.exceeded:
                    break
            val_mse, val_rmse = validation_loss(model, stop, mode, cfg.T, val_stride,
                                                splits.norm.y_std)
            seconds = time.perf_counter() - start - excluded
            held = None
            if cfg.score_heldout:  # bookkeeping for benchmarks: its time is not counted
                t0 = time.perf_counter()
                with budget.excluded():
                    held = validation_loss(model, splits.val, mode, cfg.T, val_stride,
                                           splits.norm.y_std)[1]
                excluded += time.perf_counter() - t0
            entry = EpochLog(epoch, total / max(n_samples, 1), val_mse, val_rmse, seconds,
                             n_samples, held)
            history.append(entry)
            if on_epoch:
                on_epoch(entry)
            bar.advance(f"val RMSE {val_rmse:.1f} {unit}")
            sched.step(val_mse)
            if val_mse < best[0]:
                best = (val_mse, epoch, copy.deepcopy(model.state_dict()))
            timed_out = budget.exceeded
            if epoch - best[1] >= cfg.patience or timed_out:
                break
    model.load_state_dict(best[2])
    model.eval()
    log.info("%s seed %d: best epoch %d, inner-split RMSE %.2f %s, %.0f s", cfg.arch, cfg.seed,
             best[1], history[best[1] - 1].val_rmse_adc, unit, history[-1].seconds)
    return TrainResult(model, cfg, history, best[1], history[-1].seconds,
                       count_parameters(model))
