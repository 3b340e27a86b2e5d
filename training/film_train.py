"""Pretrain the served FiLM model (``lstm_film``) by the one loop, and keep its checkpoints.

``film_recipe()`` is the shared recipe (``training/config.py TrainConfig``) for
``arch="lstm_film"``; its ``init_from`` picks how it starts:

- ``"graft"`` (the default, what the server hosts): train Table I's LSTM with its recipe,
  cap and seed, then wrap it in FiLM that is the identity at z₀ = 0 (``graft_film``).
  Under z₀ the served model predicts what that LSTM predicts, so serving the FiLM model
  costs nothing against Table I. The projectors keep random full-rank weights.
- ``"scratch"`` (the paper's Sec. III: "for the baseline surface, the context vector is
  learned jointly with θ during pretraining"): backbone, projectors, head and z₀ trained
  together. With one context the projectors and z₀ only re-parametrise the head (an
  element-wise affine map before its first linear layer), and under the same CPU cap
  they cost accuracy: 10.0 against 9.5 ADC on Table IV's baseline row, 10.1 against
  9.1 in docs/results/training/paper/served_backbone*.md.

Both go through ``training/trainer.py train`` (windows of T + K samples from random
training trials, a loss on the last K steps, the same Adam settings, batch, schedule and
early stopping on an inner split of the training trials; the validation trials are only
scored). ``max_minutes`` is a budget checked after every batch, on the clock
``budget_clock`` names (``training/budget.py``; the demo uses wall-clock time).
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from signals.swab import SWAB, label_unit
from training import formulations as fm
from training.checkpoint import load_checkpoint_doc, model_from_doc, save_checkpoint
from training.config import TrainConfig
from training.data import Splits, TrialData
from training.film import FiLMModel
from training.models.lstm_film import LSTMFiLMConfig
from training.trainer import train

log = logging.getLogger(__name__)

ARCH = "lstm_film"
#: The tables' ``--stage`` names for ``init_from`` ("joint" is the paper's joint pretraining).
STAGE_INIT = {"joint": "scratch", "graft": "graft"}


def film_recipe(**settings: Any) -> TrainConfig:
    """Return the shared recipe for the served model (``lstm_film``, grafted by default)."""
    return TrainConfig(**{"arch": ARCH, "init_from": "graft", **settings})


def val_mse(model: FiLMModel, trials: list[TrialData]) -> float:
    """Return the pooled normalised MSE of streamed predictions under z₀."""
    preds = fm.predict_stream(model, trials)
    err = np.concatenate([p.y_norm - tr.y[p.t] for p, tr in zip(preds, trials, strict=True)])
    return float(np.mean(err.astype(np.float64) ** 2))


def pretrain_film(splits: Splits, cfg: TrainConfig, *, backbone: nn.Module | None = None
                  ) -> tuple[FiLMModel, list[dict[str, float]]]:
    """Train ``cfg`` (an ``lstm_film`` recipe) on ``splits.train`` by the one loop.

    History entries: ``val_rmse_adc`` is the early-stopping (inner-split) RMSE; the
    validation trials in ``splits.val`` are never used here.
    """
    if cfg.arch != ARCH:
        raise ValueError(f"pretrain_film trains {ARCH}, not {cfg.arch!r}: use film_recipe()")
    res = train(splits, cfg, backbone=backbone)
    model: FiLMModel = res.model  # type: ignore[assignment]
    history = [{"epoch": e.epoch, "val_mse": e.val_loss, "val_rmse_adc": e.val_rmse_adc,
                "seconds": e.seconds} for e in res.history]
    log.info("FiLM (%s): best epoch %d, inner-split RMSE %.2f %s", cfg.init_from,
             res.best_epoch, min(h["val_rmse_adc"] for h in history),
             label_unit(getattr(splits, "schema", SWAB)))
    return model, history


def save_film_checkpoint(path: str | Path, model: FiLMModel, splits: Splits,
                         cfg: TrainConfig, extra: dict[str, Any] | None = None) -> Path:
    """Save the FiLM model in the one checkpoint format (``training/checkpoint.py``)."""
    return save_checkpoint(path, model=model, arch=ARCH, config=LSTMFiLMConfig.of(model),
                           normalisation=splits.norm, features=list(splits.features), T=0,
                           data_digest=splits.digest, train_config=dataclasses.asdict(cfg),
                           **_schema_entries(splits), **(extra or {}))


def _schema_entries(splits: Splits) -> dict[str, Any]:
    """Return the checkpoint's schema and regime entries (none for duck-typed splits)."""
    schema = getattr(splits, "schema", None)
    if schema is None:
        return {}
    return {"signal_schema": schema.to_dict(), "context": dict(getattr(splits, "context", {}))}


def load_film_checkpoint(path: str | Path) -> tuple[FiLMModel, dict[str, Any]]:
    """Load a FiLM checkpoint (this format or the older ``{lstm, film}`` one) and its entries."""
    doc = load_checkpoint_doc(path)
    if doc["arch"] != ARCH:
        raise ValueError(f"{path}: arch {doc['arch']!r}, expected {ARCH!r} (a FiLM "
                         "checkpoint from `tipforce train --arch lstm_film`)")
    model: FiLMModel = model_from_doc(doc)  # type: ignore[assignment]
    return model, doc
