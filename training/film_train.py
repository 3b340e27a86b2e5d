"""Pretrain a FiLM model on the baseline regime: graft FiLM on Table I's LSTM, or train jointly.

Two stages (``FiLMTrainConfig.stage``):

- ``graft`` (the default, what the server hosts): train Table I's LSTM with its recipe,
  cap and seed, then wrap it in FiLM that is the identity at z₀ = 0 (``graft_film``).
  Under z₀ the served model predicts what that LSTM predicts, so serving the FiLM model
  costs nothing against Table I. The projectors keep random full-rank weights.
- ``joint`` (the paper's Sec. III: "for the baseline surface, the context vector is
  learned jointly with θ during pretraining"): backbone, projectors, head and z₀ trained
  together. With one context the projectors and z₀ only re-parametrise the head (an
  element-wise affine map before its first linear layer), and under the same CPU cap
  they cost accuracy: 10.0 against 9.5 ADC on Table IV's baseline row, 10.1 against
  9.1 in docs/results/training/paper/served_backbone*.md.

Trained with the recipe every architecture shares (``training/trainer.py``,
``formulation="windows"``): overlapping windows of T + K samples from random training
trials, a loss on the last K steps, the same Adam settings, batch, schedule and early
stopping, on an inner split of the training trials (the validation trials are only
scored). ``formulation="tbptt"`` keeps the older recipe (segments of whole trials, state
carried across chunks). ``max_minutes`` is a budget checked after every batch, on the clock
``budget_clock`` names (``training/budget.py``; the demo uses wall-clock time).
Optionally starts from a trained LSTM checkpoint.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from signals.swab import SWAB, label_unit
from training import formulations as fm
from training.budget import Budget
from training.data import Splits, TrialData, Windows
from training.film import FiLMConfig, FiLMModel, graft_film
from training.models.lstm import LSTMConfig, LSTMModel
from training.trainer import TrainConfig, inner_split, starts_from_zero

log = logging.getLogger(__name__)

ARCH = "lstm_film"
_RECIPE = TrainConfig()  # the shared recipe's settings: the FiLM backbone takes the same


@dataclass
class FiLMTrainConfig:
    """Pretraining settings (recorded in the checkpoint)."""

    d_z: int = 8
    # "graft": train Table I's LSTM by the shared recipe (same cap and seed), then graft
    # FiLM that is the identity at z₀ (training/film.py ``graft_film``): the served model
    # then predicts exactly what that LSTM predicts under z₀. "joint": backbone,
    # projectors, head and z₀ trained together (the paper's pretraining).
    stage: str = "graft"
    formulation: str = "windows"  # the shared recipe; or "tbptt" (the older stream recipe)
    head_norm: str = "layer"  # "layer" or "batch" (docs/results/adaptation/head_norm.md)
    lr: float = _RECIPE.lr
    lr_decay: float = _RECIPE.lr_decay
    lr_patience: int = _RECIPE.lr_patience
    max_epochs: int = _RECIPE.max_epochs
    patience: int = _RECIPE.patience
    max_minutes: float | None = None  # budget of pretraining, checked every batch
    budget_clock: str = "cpu"  # "cpu" (process CPU time / threads) or "wall" (the demo)
    seed: int = 0
    threads: int = 1  # one core per run: two runs share the 2-core machine
    T: int = _RECIPE.T  # burn-in of each window
    labels_per_window: int = _RECIPE.labels_per_window
    window_batch: int = _RECIPE.window_batch
    windows_per_epoch: int | None = _RECIPE.windows_per_epoch
    inner_val_fraction: float = _RECIPE.inner_val_fraction
    grad_clip: float = _RECIPE.grad_clip
    trial_start: str = _RECIPE.trial_start  # "auto", "pad" or "zero" (trainer.TrainConfig)
    # tbptt only
    stream_batch: int = 16
    seg_len: int = 3000
    chunk: int = 300
    burn_in: int = 300


def val_mse(model: FiLMModel, trials: list[TrialData]) -> float:
    """Return the pooled normalised MSE of streamed predictions under z₀."""
    preds = fm.predict_stream(model, trials)
    err = np.concatenate([p.y_norm - tr.y[p.t] for p, tr in zip(preds, trials, strict=True)])
    return float(np.mean(err.astype(np.float64) ** 2))


def _window_steps(model: FiLMModel, win: Windows, cfg: FiLMTrainConfig,
                  rng: np.random.Generator, zero_start: bool = False
                  ) -> Iterator[torch.Tensor | None]:
    """Yield the loss of each window batch of one epoch (the recipe of trainer.py)."""
    for x, y in fm.seq_window_batches(win, batch=cfg.window_batch, labels=cfg.labels_per_window,
                                      rng=rng, limit=cfg.windows_per_epoch,
                                      zero_start=zero_start):
        out, _ = model.forward_seq(x)
        yield fm.masked_mse(out[:, -y.shape[1]:], y)


def _tbptt_steps(model: FiLMModel, fit: list[TrialData], cfg: FiLMTrainConfig,
                 rng: np.random.Generator) -> Iterator[torch.Tensor | None]:
    """Yield the loss of each TBPTT chunk of one epoch (state carried, gradients cut)."""
    for x, y in fm.stream_batches(fit, batch=cfg.stream_batch, seg_len=cfg.seg_len,
                                  chunk=cfg.chunk, burn_in=cfg.burn_in, rng=rng):
        state = None
        for xc, yc in fm.tbptt_chunks(x, y, cfg.chunk):
            out, st = model.forward_seq(xc, state)
            state = ((st[0][0].detach(), st[0][1].detach()),
                     (st[1][0].detach(), st[1][1].detach()))
            yield fm.masked_mse(out, yc)


def pretrain_film(splits: Splits, cfg: FiLMTrainConfig, *,
                  backbone: LSTMModel | None = None) -> tuple[FiLMModel, list[dict[str, float]]]:
    """Train backbone + FiLM + z₀ on ``splits.train``; stop on its inner split (or budget).

    History entries: ``val_rmse_adc`` is the early-stopping (inner-split) RMSE; the
    validation trials in ``splits.val`` are never used here.
    """
    if cfg.formulation not in ("windows", "tbptt"):
        raise ValueError(f"FiLM formulation {cfg.formulation!r}: expected windows or tbptt")
    if cfg.stage == "graft":
        return _grafted(splits, cfg, backbone)
    if cfg.stage != "joint":
        raise ValueError(f"FiLM stage {cfg.stage!r}: expected joint or graft")
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    fit, stop = inner_split(splits.train, cfg.inner_val_fraction, cfg.seed)
    bb = copy.deepcopy(backbone) if backbone is not None else LSTMModel(
        LSTMConfig(n_features=len(splits.features), head_norm=cfg.head_norm))
    model = FiLMModel(bb, FiLMConfig(d_z=cfg.d_z, d_h=bb.d_h))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt, factor=cfg.lr_decay, patience=cfg.lr_patience, min_lr=cfg.lr * 1e-2)
    win = Windows(fit, cfg.T + cfg.labels_per_window) if cfg.formulation == "windows" else None
    best = (math.inf, 0, copy.deepcopy(model.state_dict()))
    history: list[dict[str, float]] = []
    start = time.perf_counter()
    budget = Budget(cfg.max_minutes, clock=cfg.budget_clock, threads=cfg.threads)
    for epoch in range(1, cfg.max_epochs + 1):
        model.train()
        steps = (_window_steps(model, win, cfg, rng,
                               starts_from_zero(cfg.trial_start, getattr(splits, "schema", SWAB)))
                 if win is not None
                 else _tbptt_steps(model, fit, cfg, rng))
        for loss in steps:
            if loss is not None:
                opt.zero_grad(set_to_none=True)
                loss.backward()  # type: ignore[no-untyped-call]
                nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                opt.step()
            if budget.exceeded:
                break
        model.eval()
        mse = val_mse(model, stop)
        secs = time.perf_counter() - start
        history.append({"epoch": epoch, "val_mse": mse,
                        "val_rmse_adc": math.sqrt(mse) * splits.norm.y_std, "seconds": secs})
        log.info("FiLM pretraining epoch %d: inner-split RMSE %.2f %s, %.0f s", epoch,
                 history[-1]["val_rmse_adc"], label_unit(getattr(splits, "schema", SWAB)), secs)
        sched.step(mse)
        if mse < best[0]:
            best = (mse, epoch, copy.deepcopy(model.state_dict()))
        if epoch - best[1] >= cfg.patience or budget.exceeded:
            break
    model.load_state_dict(best[2])
    model.eval()
    log.info("FiLM pretraining: best epoch %d, inner-split RMSE %.2f %s", best[1],
             math.sqrt(best[0]) * splits.norm.y_std, label_unit(getattr(splits, "schema", SWAB)))
    return model, history


def lstm_recipe(cfg: FiLMTrainConfig) -> TrainConfig:
    """Return Table I's LSTM config with this pretraining's seed, cap, clock and settings."""
    return TrainConfig(
        arch="lstm", model={"head_norm": cfg.head_norm}, formulation=cfg.formulation,
        labels_per_window=cfg.labels_per_window, inner_val_fraction=cfg.inner_val_fraction,
        lr=cfg.lr, grad_clip=cfg.grad_clip, lr_decay=cfg.lr_decay,
        lr_patience=cfg.lr_patience, max_epochs=cfg.max_epochs, patience=cfg.patience,
        max_minutes=cfg.max_minutes, budget_clock=cfg.budget_clock, seed=cfg.seed,
        threads=cfg.threads, T=cfg.T, window_batch=cfg.window_batch,
        windows_per_epoch=cfg.windows_per_epoch, stream_batch=cfg.stream_batch,
        trial_start=cfg.trial_start,
        seg_len=cfg.seg_len, chunk=cfg.chunk, burn_in=cfg.burn_in)


def _grafted(splits: Splits, cfg: FiLMTrainConfig, backbone: LSTMModel | None
             ) -> tuple[FiLMModel, list[dict[str, float]]]:
    """Stage ``graft``: the given LSTM, or one trained by Table I's recipe, with identity FiLM."""
    history: list[dict[str, float]] = []
    if backbone is None:
        from training.trainer import train

        res = train(splits, lstm_recipe(cfg))
        backbone = res.model  # type: ignore[assignment]
        history = [{"epoch": e.epoch, "val_mse": e.val_loss, "val_rmse_adc": e.val_rmse_adc,
                    "seconds": e.seconds} for e in res.history]
    assert backbone is not None
    model = graft_film(backbone, FiLMConfig(d_z=cfg.d_z, d_h=backbone.d_h), seed=cfg.seed)
    model.eval()
    if not history:  # a given backbone: score it on the inner split for the record
        _, stop = inner_split(splits.train, cfg.inner_val_fraction, cfg.seed)
        mse = val_mse(model, stop)
        history = [{"epoch": 0, "val_mse": mse,
                    "val_rmse_adc": math.sqrt(mse) * splits.norm.y_std, "seconds": 0.0}]
    log.info("FiLM grafted on the LSTM (identity at z₀): inner-split RMSE %.2f %s",
             min(h["val_rmse_adc"] for h in history), label_unit(getattr(splits, "schema", SWAB)))
    return model, history


def save_film_checkpoint(path: str | Path, model: FiLMModel, splits: Splits,
                         cfg: FiLMTrainConfig, extra: dict[str, Any] | None = None) -> Path:
    """Save ``{state_dict, config, arch, normalisation, features, ...}`` (no pickled module)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    bb: LSTMModel = model.backbone  # type: ignore[assignment]
    from training.checkpoint import code_version

    torch.save({"state_dict": model.state_dict(), "arch": ARCH, "T": 0,
                "code_version": code_version(),
                "config": {"lstm": asdict(bb.config), "film": model.config_dict()},
                "train_config": asdict(cfg), "normalisation": splits.norm.to_dict(),
                "features": list(splits.features), "data_digest": splits.digest,
                **_schema_entries(splits), **(extra or {})}, path)
    return path


def _schema_entries(splits: Splits) -> dict[str, Any]:
    """Return the checkpoint's schema and regime entries (none for duck-typed splits)."""
    schema = getattr(splits, "schema", None)
    if schema is None:
        return {}
    return {"signal_schema": schema.to_dict(), "context": dict(getattr(splits, "context", {}))}


def load_film_checkpoint(path: str | Path) -> tuple[FiLMModel, dict[str, Any]]:
    """Load a FiLM checkpoint written by ``save_film_checkpoint``."""
    doc = torch.load(path, map_location="cpu", weights_only=True)
    if doc.get("arch") != ARCH:
        raise ValueError(f"{path}: arch {doc.get('arch')!r}, expected {ARCH!r} (a FiLM "
                         "checkpoint from `pretrain_film`)")
    bb = LSTMModel(LSTMConfig(**doc["config"]["lstm"]))
    model = FiLMModel(bb, FiLMConfig(**doc["config"]["film"]))
    model.load_state_dict(doc["state_dict"])
    model.eval()
    return model, doc


def tbptt_epoch(model: FiLMModel, batches: Any, opt: torch.optim.Optimizer, *, chunk: int,
                grad_clip: float) -> None:
    """Run one epoch of truncated BPTT: state carried across chunks, gradients cut between."""
    for x, y in batches:
        state = None
        for xc, yc in fm.tbptt_chunks(x, y, chunk):
            out, st = model.forward_seq(xc, state)
            state = ((st[0][0].detach(), st[0][1].detach()),
                     (st[1][0].detach(), st[1][1].detach()))
            loss = fm.masked_mse(out, yc)
            if loss is None:
                continue
            opt.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
            opt.step()
