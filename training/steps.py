"""An epoch's work items and the one optimiser step of ``training/`` (``fit_epoch``).

Every run that updates weights goes through ``fit_epoch``: training an architecture
(``trainer.train``, joint FiLM pretraining included) and Table IV's full fine-tuning
references (``tables/table4_refs.py``, ``tables/real_table4.py``). A work item is
``(inputs, labels, fresh)``; ``fresh`` drops the carried recurrent state (the start of a
stream segment), and ``tmode`` says how outputs line up with labels.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

from training import formulations as fm
from training.data import TrialData, Windows

if TYPE_CHECKING:
    from training.budget import Budget
    from training.config import TrainConfig

Item = tuple[torch.Tensor, torch.Tensor, bool]


def epoch_items(model: Any, fit: list[TrialData], cfg: TrainConfig, tmode: str,
                rng: np.random.Generator, cache: dict[str, Windows], zero_start: bool = False
                ) -> Iterator[Item]:
    """Yield the (inputs, labels, fresh) work items of one epoch of ``cfg``'s recipe."""
    if tmode == "seqwin":
        # The windows (a view over the trials, concatenated once) are cached for the run.
        if "seq" not in cache:
            cache["seq"] = Windows(fit, cfg.T + cfg.labels_per_window)
        yield from seqwin_items(cache["seq"], batch=cfg.window_batch,
                                labels=cfg.labels_per_window, rng=rng,
                                limit=cfg.windows_per_epoch, zero_start=zero_start)
    elif tmode == "stream":
        yield from stream_items(fm.stream_batches(fit, batch=cfg.stream_batch,
                                                  seg_len=cfg.seg_len, chunk=cfg.chunk,
                                                  burn_in=cfg.burn_in, rng=rng), cfg.chunk)
    elif tmode == "conv":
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


def seqwin_items(windows: Windows, *, batch: int, labels: int, rng: np.random.Generator,
                 limit: int | None, zero_start: bool = False) -> Iterator[Item]:
    """Yield window batches of T + K samples, each a fresh sequence (the shared recipe)."""
    for x, y in fm.seq_window_batches(windows, batch=batch, labels=labels, rng=rng,
                                      limit=limit, zero_start=zero_start):
        yield x, y, True


def stream_items(batches: Iterable[tuple[torch.Tensor, torch.Tensor]], chunk: int
                 ) -> Iterator[Item]:
    """Yield the TBPTT chunks of stream segments; the state restarts with each segment."""
    for x, y in batches:
        for k, (xc, yc) in enumerate(fm.tbptt_chunks(x, y, chunk)):
            yield xc, yc, k == 0


def forward(model: Any, x: torch.Tensor, y: torch.Tensor, tmode: str, state: Any
            ) -> tuple[torch.Tensor, Any]:
    """Return the outputs aligned with the labels y (and the carried state in stream mode)."""
    if tmode == "stream":
        out, state = model.forward_seq(x, state)
        return out, tuple((h.detach(), c.detach()) for h, c in state)
    if tmode == "seqwin":
        seq = model.forward_seq(x)
        seq = seq[0] if isinstance(seq, tuple) else seq  # the LSTM also returns its state
        return seq[:, -y.shape[1]:], None
    if tmode == "conv":
        return model.forward_seq(x)[:, -y.shape[1]:], None
    return model(x), None


def fit_epoch(model: Any, items: Iterable[Item], opt: torch.optim.Optimizer, *, tmode: str,
              grad_clip: float, budget: Budget | None = None) -> tuple[float, int]:
    """Take one Adam step per work item; return (summed loss · labels, labels), stop on budget."""
    total, n_samples, state = 0.0, 0, None
    for x, y, fresh in items:
        if fresh:
            state = None
        out, state = forward(model, x, y, tmode, state)
        loss = fm.masked_mse(out, y)
        if loss is None:
            continue
        opt.zero_grad(set_to_none=True)
        loss.backward()  # type: ignore[no-untyped-call]
        nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
        opt.step()
        n = int(torch.isfinite(y).sum())
        total += float(loss.detach()) * n
        n_samples += n
        if budget is not None and budget.exceeded:
            break
    return total, n_samples
