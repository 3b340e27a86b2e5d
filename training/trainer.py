"""The one training loop: Adam + early stopping on an inner split, deterministic on CPU.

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
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from signals.schema import SignalSchema
from signals.swab import SWAB, label_unit
from training import formulations as fm
from training.budget import Budget
from training.config import TrainConfig
from training.data import Splits, TrialData, Windows
from training.film import FiLMConfig, FiLMModel, graft_film
from training.models import architecture, build_model, count_parameters
from training.models.lstm_film import LSTMFiLMConfig
from training.progress import EpochBar
from training.steps import epoch_items, fit_epoch

__all__ = ["EpochLog", "TrainConfig", "TrainResult", "backbone_recipe", "inner_split",
           "make_model", "model_mode", "predict", "set_determinism", "starts_from_zero",
           "train", "train_mode", "validation_loss"]

log = logging.getLogger(__name__)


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


def backbone_recipe(cfg: TrainConfig) -> TrainConfig:
    """Return the LSTM config a graft trains: ``cfg``'s recipe, the backbone's model fields."""
    lstm_fields = set(LSTMFiLMConfig().lstm().__dataclass_fields__)
    return dataclasses.replace(cfg, arch="lstm", init_from="scratch",
                               model={k: v for k, v in cfg.model.items() if k in lstm_fields})


def _film_config(cfg: TrainConfig, n_features: int, backbone: Any) -> FiLMConfig:
    """Return the projectors' config of ``cfg``, sized to the backbone's state."""
    film = LSTMFiLMConfig(n_features=n_features, **cfg.model).film()
    return dataclasses.replace(film, d_h=int(backbone.d_h))


def _initial_model(cfg: TrainConfig, n_features: int, backbone: nn.Module | None) -> nn.Module:
    """Build ``cfg``'s model, on a copy of a trained backbone when one is given (lstm_film)."""
    if backbone is None:
        return make_model(cfg, n_features)
    if cfg.arch != "lstm_film":
        raise ValueError(f"a backbone starts an lstm_film run, not {cfg.arch!r}")
    return FiLMModel(copy.deepcopy(backbone), _film_config(cfg, n_features, backbone))


def train(splits: Splits, cfg: TrainConfig, *, backbone: nn.Module | None = None,
          progress: bool = False, on_epoch: Callable[[EpochLog], None] | None = None
          ) -> TrainResult:
    """Train ``cfg.arch`` on the fit part of ``splits.train``; stop on its inner split.

    ``lstm_film`` with ``init_from="graft"`` trains the LSTM (or takes ``backbone``) and
    grafts identity FiLM on it; with ``"scratch"`` it is trained jointly, from ``backbone``
    when one is given.
    """
    cfg.check()
    if cfg.init_from == "graft":
        return _graft(splits, cfg, backbone, progress=progress, on_epoch=on_epoch)
    set_determinism(cfg.seed, cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    mode, tmode = model_mode(cfg), train_mode(cfg)
    fit, stop = inner_split(splits.train, cfg.inner_val_fraction, cfg.seed)
    model: Any = _initial_model(cfg, len(splits.features), backbone)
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
    zero = starts_from_zero(cfg.trial_start, schema) and mode == "stream"
    unit = label_unit(schema)
    bar = EpochBar(progress, f"{cfg.arch} seed {cfg.seed}", cfg.max_epochs)
    with bar:
        for epoch in range(1, cfg.max_epochs + 1):
            model.train()
            items = epoch_items(model, fit, cfg, tmode, rng, cache, zero)
            total, n_samples = fit_epoch(model, items, opt, tmode=tmode,
                                         grad_clip=cfg.grad_clip, budget=budget)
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


def _graft(splits: Splits, cfg: TrainConfig, backbone: nn.Module | None, *, progress: bool,
           on_epoch: Callable[[EpochLog], None] | None) -> TrainResult:
    """Train the LSTM by ``cfg``'s recipe (unless given), then graft identity FiLM on it."""
    n = len(splits.features)
    if backbone is None:
        res = train(splits, backbone_recipe(cfg), progress=progress, on_epoch=on_epoch)
        model = graft_film(res.model, _film_config(cfg, n, res.model), seed=cfg.seed).eval()
        return dataclasses.replace(res, model=model, config=cfg,
                                   n_params=count_parameters(model))
    model = graft_film(backbone, _film_config(cfg, n, backbone), seed=cfg.seed).eval()
    # A given backbone: score it on the inner split for the record (epoch 0, no training).
    _, stop = inner_split(splits.train, cfg.inner_val_fraction, cfg.seed)
    mse, rmse = validation_loss(model, stop, "stream", cfg.T, 1, splits.norm.y_std)
    entry = EpochLog(0, math.nan, mse, rmse, 0.0, 0)
    return TrainResult(model, cfg, [entry], 0, 0.0, count_parameters(model))
