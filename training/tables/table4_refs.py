"""Reference rows of Table IV that the paper lacks: full fine-tuning and an in-domain oracle.

* Fine-tuning: every weight of the pretrained FiLM model is trained on the same K
  support trials (stream formulation, Adam, fixed epochs — there is no in-domain
  validation set in a few-shot setting). It shows what the frozen-backbone method
  avoids: the fine-tuned network forgets the baseline regime.
* Oracle: an LSTM trained from scratch on the regime's own ``oracle`` split (upper
  bound), with the trainer of training/trainer.py.
"""

from __future__ import annotations

import copy
import hashlib
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from physics.trial import Trial
from training import formulations as fm
from training.config import TrainConfig
from training.data import Normalisation, Splits, TrialData, prepare, raw_arrays
from training.film import FiLMModel
from training.steps import fit_epoch, stream_items


class RefsConfig(Protocol):
    """What the reference rows read of a Table IV config (``table4.Table4Config`` is one).

    A protocol, not that class: table4 imports this module, and this one never imports it.
    """

    @property
    def pretrain(self) -> TrainConfig: ...

    @property
    def finetune_epochs(self) -> int: ...

    @property
    def oracle_mode(self) -> str: ...

    @property
    def oracle_epochs(self) -> int: ...

    @property
    def oracle_minutes(self) -> float: ...


@dataclass
class Score:
    """RMSE and R² in ADC over pooled labelled samples."""

    rmse: float
    r2: float


def score(y: np.ndarray, pred: np.ndarray) -> Score:
    """Return pooled RMSE and R² (ADC) of predictions against labels."""
    y, pred = np.asarray(y, np.float64), np.asarray(pred, np.float64)
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return Score(math.sqrt(ss_res / max(y.size, 1)), 1 - ss_res / ss_tot if ss_tot else math.nan)


def stream_score(model: nn.Module, trials: Sequence[TrialData], norm: Normalisation) -> Score:
    """Score a recurrent model run through each whole trial from a zero state."""
    preds = fm.predict_stream(model, trials)
    y = np.concatenate([tr.y_adc[p.t] for p, tr in zip(preds, trials, strict=True)])
    yhat = np.concatenate([norm.adc(p.y_norm) for p in preds])
    return score(y, yhat)


def finetune_full(model: FiLMModel, support: Sequence[TrialData], *, epochs: int = 20,
                  lr: float = 1e-3, seed: int = 0, batch: int = 8, seg_len: int = 3000,
                  chunk: int = 300, burn_in: int = 300) -> FiLMModel:
    """Return a copy of the model with every parameter fine-tuned on the support trials."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    tuned = copy.deepcopy(model)
    for p in tuned.parameters():
        p.requires_grad_(True)
    opt = torch.optim.Adam(tuned.parameters(), lr=lr)
    tuned.train()
    for _ in range(epochs):
        batches = fm.stream_batches(support, batch=batch, seg_len=seg_len, chunk=chunk,
                                    burn_in=burn_in, rng=rng)
        fit_epoch(tuned, stream_items(batches, chunk), opt, tmode="stream", grad_clip=1.0)
    tuned.eval()
    return tuned


def oracle_splits(train: Sequence[Trial], val: Sequence[Trial], features: Sequence[str]
                  ) -> Splits:
    """Build trainer splits from a regime's oracle trials (normalisation from train only)."""
    arrays = [raw_arrays(t, features) for t in train]
    norm = Normalisation.fit([a[0] for a in arrays], [a[1] for a in arrays])
    names = [f"oracle_{i}" for i in range(len(train))]
    digest = hashlib.sha256("|".join(str(t.meta.get("seed")) for t in train).encode())
    return Splits(train=prepare(train, names, features, norm),
                  val=prepare(val, [f"oracle_val_{i}" for i in range(len(val))], features,
                              norm),
                  norm=norm, features=list(features), digest=digest.hexdigest())


def oracle_score(train: Sequence[Trial], val: Sequence[Trial], test: Sequence[Trial],
                 features: Sequence[str], *, seed: int, max_minutes: float,
                 max_epochs: int = 40) -> Score:
    """Train the LSTM on in-domain oracle trials and score it on the regime's test trials."""
    from training.trainer import TrainConfig
    from training.trainer import train as train_model

    splits = oracle_splits(train, val, features)
    cfg = TrainConfig(arch="lstm", seed=seed, max_minutes=max_minutes, max_epochs=max_epochs,
                      threads=1)
    result = train_model(splits, cfg)
    test_data = prepare(test, [f"test_{i}" for i in range(len(test))], features, splits.norm)
    return stream_score(result.model, test_data, splits.norm)


def finetune_row(model: Any, support: list[Trial], test: list[Trial], val_td: Any,
                 splits: Splits, cfg: RefsConfig, seed: int) -> dict[str, float]:
    """Whole-network fine-tuning on the support trials: its own and the baseline's score."""
    sup_td = prepare(support, [f"s{i}" for i in range(len(support))], splits.features,
                     splits.norm)
    test_td = prepare(test, [f"t{i}" for i in range(len(test))], splits.features, splits.norm)
    tuned = finetune_full(model, sup_td, epochs=cfg.finetune_epochs, seed=seed,
                          chunk=cfg.pretrain.chunk, burn_in=cfg.pretrain.burn_in)
    own, wood = stream_score(tuned, test_td, splits.norm), stream_score(
        tuned, val_td, splits.norm)
    return {"rmse": own.rmse, "r2": own.r2, "wood_rmse": wood.rmse, "wood_r2": wood.r2}


def oracle_row(model: Any, oracle: list[Trial], test: list[Trial], splits: Splits,
               cfg: RefsConfig, seed: int) -> dict[str, Any]:
    """The in-domain oracle: trained on the regime's own trials (scratch or fine-tuned)."""
    if cfg.oracle_mode == "finetune":
        td = prepare(oracle, [f"o{i}" for i in range(len(oracle))], splits.features, splits.norm)
        test_td = prepare(test, [f"t{i}" for i in range(len(test))], splits.features,
                          splits.norm)
        tuned = finetune_full(model, td, epochs=cfg.oracle_epochs, seed=seed,
                              chunk=cfg.pretrain.chunk, burn_in=cfg.pretrain.burn_in)
        return asdict(stream_score(tuned, test_td, splits.norm)) | {
            "mode": "finetune", "n_trials": len(oracle)}
    if cfg.oracle_mode != "scratch":
        raise ValueError(f"unknown oracle_mode {cfg.oracle_mode!r}; expected scratch|finetune")
    n_val = max(1, len(oracle) // 5)
    return asdict(oracle_score(
        oracle[:-n_val], oracle[-n_val:], test, splits.features, seed=seed,
        max_minutes=cfg.oracle_minutes, max_epochs=cfg.oracle_epochs)) | {
        "mode": "scratch", "n_trials": len(oracle)}
