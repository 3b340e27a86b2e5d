"""The support draws and reference rows of a Table IV on recorded data (``real_table4``).

A row's few-shot methods are compared with an affine recalibration of the base model,
the in-sample ceiling of any context of the backbone, and full fine-tuning of every weight
on the same support trials.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from runtime.adapt import AdaptConfig, Support, combine, fit_context
from runtime.onnx_runtime import Runtime
from signals.splits import stratified_holdout
from signals.trial import Trial
from training.config import TrainConfig
from training.data import Splits, prepare


def grid_cells(trials: Sequence[Trial]) -> list[tuple[int, int]]:
    """Return each trial's (other grid indices, load index) cell for a stratified split."""
    out = []
    for i, t in enumerate(trials):
        grid = dict(t.meta.get("grid") or {})
        load = int(grid.pop("load", i))
        row = sum(int(v) * 10 ** k for k, v in enumerate(sorted(grid.values())))
        out.append((row, load))
    return out


def affine_fit(pred: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Return gain and offset that map the base model's output onto the labels (LS)."""
    a = np.column_stack([pred, np.ones_like(pred)])
    (gain, offset), *_ = np.linalg.lstsq(a, y, rcond=None)
    return float(gain), float(offset)


def support_draws(pool: Sequence[int], k: int, n: int, seed: int, ci: int,
           cells: Sequence[tuple[int, int]] | None = None) -> list[list[int]]:
    """Return n support draws of k pool trials, spread over the grid when ``cells`` are given.

    A lab picks its few support trials to cover the new condition (each stop position,
    several loads), not k at random; the spread draw does the same, seeded.
    """
    k = min(k, len(pool))
    rng = np.random.default_rng([seed, ci, k, 0xD4A])
    if cells is None or k >= len(pool) or k < 1:
        return [sorted(int(i) for i in rng.choice(pool, size=k, replace=False))
                for _ in range(n)]
    sub = [cells[i] for i in pool]
    out = []
    for _ in range(n):
        pick = stratified_holdout(sub, k / len(pool), int(rng.integers(2**31)))[:k]
        out.append(sorted(int(pool[j]) for j in pick))
    return out


def context_ceiling(rt: Runtime, trials: Sequence[Trial], parts: Sequence[Support],
                    max_rows: int) -> dict[str, Any]:
    """Fit z + readout on ALL of a condition's trials and score it on them (in sample).

    No few-shot context of this backbone can do better on the condition: it bounds what
    adaptation can reach. Where the condition's grid has stop positions, the same per
    stop position tells whether the stops, not the few shots, set the bound.
    """
    head = rt.head

    def fit_all(sel: Sequence[Support]) -> list[np.ndarray]:
        res = fit_context(head, combine(sel, 2 * max_rows),
                          AdaptConfig(k=len(sel), mode="z+readout", max_rows=2 * max_rows))
        return [p.y_adc - head.predict(p.features, res.z, res.readout) for p in sel]

    out: dict[str, Any] = {"rmse": float(np.sqrt(np.mean(np.concatenate(fit_all(parts)) ** 2)))}
    stops = [int((t.meta.get("grid") or {}).get("stop", -1)) for t in trials]
    if len(set(stops)) > 1:
        res = [r for s in sorted(set(stops))
               for r in fit_all([p for p, st in zip(parts, stops, strict=True) if st == s])]
        out |= {"per_stop_rmse": float(np.sqrt(np.mean(np.concatenate(res) ** 2))),
                "stops": len(set(stops))}
    return out


def finetune(model: Any, support: Sequence[Trial], splits: Splits, recipe: TrainConfig, *,
             epochs: int, windows: int, seed: int) -> Any:
    """Return a copy of the FiLM model with every weight trained on the support trials."""
    import copy

    import torch

    from training.data import Windows
    from training.steps import fit_epoch, seqwin_items

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    tuned = copy.deepcopy(model)
    for p in tuned.parameters():
        p.requires_grad_(True)
    td = prepare(list(support), [f"s{i}" for i in range(len(support))], splits.features,
                 splits.norm)
    pc = recipe
    win = Windows(td, pc.T + pc.labels_per_window)
    opt = torch.optim.Adam(tuned.parameters(), lr=pc.lr)
    tuned.train()
    for _ in range(epochs):
        items = seqwin_items(win, batch=pc.window_batch, labels=pc.labels_per_window, rng=rng,
                             limit=windows, zero_start=True)
        fit_epoch(tuned, items, opt, tmode="seqwin", grad_clip=pc.grad_clip)
    tuned.eval()
    return tuned


def stream_rmse(model: Any, trials: Sequence[Trial], splits: Splits) -> float:
    """Return the RMSE of a recurrent model run through each whole trial (label units)."""
    from training.tables.table4_refs import stream_score

    td = prepare(list(trials), [f"t{i}" for i in range(len(trials))], splits.features,
                 splits.norm)
    return stream_score(model, td, splits.norm).rmse
