"""A table's training runs: train and score one model, run many (in processes), summarise.

``training/tables/reproduce.py`` builds the tasks of Tables I–III from these; the served
backbone's comparison (``served_backbone.py``) uses ``run_one`` and ``summarise`` too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from training.data import Splits, load_splits
from training.evaluate import trial_predictions
from training.metrics import TrialPrediction, evaluate
from training.trainer import TrainConfig, model_mode, train


class RunSettings(Protocol):
    """What ``run_tasks`` reads of a table's config (``ReproduceConfig``)."""

    jobs: int
    eval_stride: int
    progress: bool


def run_one(splits: Splits, tcfg: TrainConfig, *, eval_stride: int, progress: bool = False,
            windows_too: bool = False) -> tuple[dict[str, Any], list[TrialPrediction], Any]:
    """Train one model and score it on the validation trials (and as windows if asked)."""
    res = train(splits, tcfg, progress=progress)
    mode = model_mode(tcfg)
    preds = trial_predictions(res.model, splits.val, splits.norm, mode=mode, T=tcfg.T,
                              stride=eval_stride if mode == "window" else 1)
    ev = evaluate(preds)
    rec: dict[str, Any] = {
        "arch": tcfg.arch, "seed": tcfg.seed, "mode": mode, "params": res.n_params,
        "train_seconds": res.seconds, "best_epoch": res.best_epoch,
        "epochs": len(res.history), **ev["pooled"],
        "per_trial_rmse": [t["rmse"] for t in ev["per_trial"]],
        "newton_source": ev["newton_source"],
        "unit": _unit(splits),
    }
    if windows_too and mode == "stream":
        wpreds = trial_predictions(res.model, splits.val, splits.norm, mode="window",
                                   T=tcfg.T, stride=eval_stride)
        wev = evaluate(wpreds)
        rec["windows"] = {**wev["pooled"],
                          "per_trial_rmse": [t["rmse"] for t in wev["per_trial"]]}
    return rec, preds, res


def _unit(splits: Splits) -> str:
    """Return the label's unit for messages (``ADC`` for the swab, as the tables print it)."""
    from signals.swab import SWAB, label_unit

    return label_unit(getattr(splits, "schema", SWAB))


@dataclass(frozen=True)
class Task:
    """One training run of a table: how to load its splits, and its config."""

    tcfg: TrainConfig
    split: tuple[tuple[str, Any], ...] = ()  # keyword arguments of load_splits
    windows_too: bool = False


@dataclass
class Done:
    """A finished Task: its record, validation predictions, model and training-set size."""

    rec: dict[str, Any]
    preds: list[TrialPrediction]
    model: Any
    n_train: int


_SPLITS: dict[tuple[str, tuple[tuple[str, Any], ...]], Splits] = {}


def _execute(data: Path, task: Task, eval_stride: int, progress: bool) -> Done:
    key = (str(data), task.split)
    if key not in _SPLITS:  # a worker process loads each split once
        _SPLITS[key] = load_splits(data, **dict(task.split))
    splits = _SPLITS[key]
    rec, preds, res = run_one(splits, task.tcfg, eval_stride=eval_stride, progress=progress,
                              windows_too=task.windows_too)
    return Done(rec, preds, res.model, len(splits.train))


def run_tasks(data: Path, tasks: Sequence[Task], cfg: RunSettings) -> list[Done]:
    """Run a table's training runs, ``cfg.jobs`` at a time; results in the order given.

    Each run sets its own seed and thread count, so a run's result does not depend on
    which process ran it. With jobs > 1 the runs go to spawned processes (forking a
    process that already runs torch threads can deadlock) and a bar counts finished runs.
    """
    if cfg.jobs <= 1:
        return [_execute(data, t, cfg.eval_stride, cfg.progress) for t in tasks]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from rich.progress import Progress

    out: list[Done | None] = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=cfg.jobs,
                             mp_context=multiprocessing.get_context("spawn")) as pool, \
            Progress(disable=not cfg.progress) as bar:
        todo = bar.add_task(f"{len(tasks)} training runs, {cfg.jobs} at a time", total=len(tasks))
        futures = {pool.submit(_execute, data, t, cfg.eval_stride, False): i
                   for i, t in enumerate(tasks)}
        for fut in as_completed(futures):
            i = futures[fut]
            done = out[i] = fut.result()
            r = done.rec
            bar.console.print(f"{r['arch']} seed {r['seed']}: {r['rmse']:.2f} {r['unit']}, "
                              f"{r['epochs']} epochs, {r['train_seconds']:.0f} s")
            bar.advance(todo)
    return [d for d in out if d is not None]


def summarise(records: Sequence[dict[str, Any]], keys: Sequence[str] = ("rmse", "nrmse", "mae",
              "r2", "rmse_n")) -> dict[str, Any]:
    """Return mean and std over seeds of the given pooled scores."""
    out: dict[str, Any] = {"n_seeds": len(records)}
    for k in keys:
        if any(k not in r for r in records):
            continue
        vals = np.array([r[k] for r in records], np.float64)
        out[k] = {"mean": float(vals.mean()), "std": float(vals.std(ddof=1)) if len(vals) > 1
                  else 0.0}
    return out


def _trial_means(records: Sequence[dict[str, Any]], key: str = "per_trial_rmse") -> list[float]:
    return list(np.mean(np.array([r[key] for r in records]), axis=0))
