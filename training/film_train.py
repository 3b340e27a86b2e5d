"""Pretrain a FiLM model on the baseline regime: backbone, projectors, head and z₀ jointly.

Uses the recurrent ``stream`` formulation of training/formulations.py (segments of whole
trials, state carried across chunks, a loss at every labelled step), the way the LSTM
backbone is trained and the server runs. Optionally starts from a trained LSTM
checkpoint, so FiLM pretraining costs a short fine-tune instead of a full run.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from training import formulations as fm
from training.data import Splits, TrialData
from training.film import FiLMConfig, FiLMModel
from training.models.lstm import LSTMConfig, LSTMModel

log = logging.getLogger(__name__)

ARCH = "lstm_film"


@dataclass
class FiLMTrainConfig:
    """Pretraining settings (recorded in the checkpoint)."""

    d_z: int = 8
    lr: float = 2e-3
    max_epochs: int = 30
    patience: int = 5
    max_minutes: float | None = None
    seed: int = 0
    threads: int = 1  # one core per run: two runs share the 2-core machine
    stream_batch: int = 16
    seg_len: int = 3000
    chunk: int = 300
    burn_in: int = 300
    grad_clip: float = 1.0


def val_mse(model: FiLMModel, trials: list[TrialData]) -> float:
    """Return the pooled normalised MSE of streamed predictions under z₀."""
    preds = fm.predict_stream(model, trials)
    err = np.concatenate([p.y_norm - tr.y[p.t] for p, tr in zip(preds, trials, strict=True)])
    return float(np.mean(err.astype(np.float64) ** 2))


def pretrain_film(splits: Splits, cfg: FiLMTrainConfig, *,
                  backbone: LSTMModel | None = None) -> tuple[FiLMModel, list[dict[str, float]]]:
    """Train backbone + FiLM + z₀ on ``splits.train`` with early stopping on ``splits.val``."""
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    bb = copy.deepcopy(backbone) if backbone is not None else LSTMModel(
        LSTMConfig(n_features=len(splits.features)))
    model = FiLMModel(bb, FiLMConfig(d_z=cfg.d_z, d_h=bb.d_h))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    best = (math.inf, 0, copy.deepcopy(model.state_dict()))
    history: list[dict[str, float]] = []
    start = time.perf_counter()
    for epoch in range(1, cfg.max_epochs + 1):
        model.train()
        batches = fm.stream_batches(splits.train, batch=cfg.stream_batch, seg_len=cfg.seg_len,
                                    chunk=cfg.chunk, burn_in=cfg.burn_in, rng=rng)
        tbptt_epoch(model, batches, opt, chunk=cfg.chunk, grad_clip=cfg.grad_clip)
        model.eval()
        mse = val_mse(model, splits.val)
        secs = time.perf_counter() - start
        history.append({"epoch": epoch, "val_mse": mse,
                        "val_rmse_adc": math.sqrt(mse) * splits.norm.y_std, "seconds": secs})
        log.info("FiLM pretraining epoch %d: val RMSE %.2f ADC, %.0f s", epoch,
                 history[-1]["val_rmse_adc"], secs)
        if mse < best[0]:
            best = (mse, epoch, copy.deepcopy(model.state_dict()))
        if epoch - best[1] >= cfg.patience or (cfg.max_minutes and secs > 60 * cfg.max_minutes):
            break
    model.load_state_dict(best[2])
    model.eval()
    log.info("FiLM pretraining: best epoch %d, val RMSE %.2f ADC", best[1],
             math.sqrt(best[0]) * splits.norm.y_std)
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
                **(extra or {})}, path)
    return path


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
