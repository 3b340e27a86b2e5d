"""Table IV: zero-shot vs few-shot context adaptation over the nine regimes, and more.

Per seed: pretrain the FiLM model on the baseline regime (``TrainConfig.init_from``),
export the ONNX artifact set, then, from the artifacts only like the service, adapt one
context per shifted regime from K support trials and score it on its test trials. The
baseline's predictions are re-computed after all adaptations and must be bit-identical
(asserted). Reference rows: whole-network fine-tuning on the same K trials (forgetting)
and an in-domain oracle; a support-size sweep; label-free context selection with an OOD
flag; per-context conformal intervals with their measured coverage.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from physics.dataset import Dataset
from physics.trial import BASELINE, Trial, regime_name
from runtime.adapt import AdaptConfig, Support, combine, encode_each, fit_context, trial_arrays
from runtime.artifacts import load_spec
from runtime.conformal import conformal_quantile, coverage, interval_half_width
from runtime.onnx_runtime import Runtime
from training.config import TrainConfig
from training.data import Splits, load_splits, prepare
from training.export import export_artifacts
from training.film import FiLMModel
from training.film_train import (
    ARCH,
    film_recipe,
    load_film_checkpoint,
    pretrain_film,
    save_film_checkpoint,
)
from training.tables import table4_refs as refs
from training.tables.table4_gate import gated_row
from training.tables.table4_selection import desc, desc_each, selection

log = logging.getLogger(__name__)
BASE = regime_name(*BASELINE)


class ForgettingError(AssertionError):
    """The baseline regime's predictions changed after adapting other contexts."""


@dataclass
class Table4Config:
    """What a Table IV run does (recorded in table4.json)."""

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    k: int = 5
    k_sweep: tuple[int, ...] = (1, 2, 3, 5, 10)
    modes: tuple[str, ...] = ("z", "z+readout")
    pretrain: TrainConfig = field(default_factory=film_recipe)
    window: int = 100
    max_rows: int = 2000
    finetune_epochs: int = 20  # 0 skips the fine-tuning reference
    refs_seeds: int | None = None  # run fine-tune/oracle rows for the first N seeds (None: all)
    oracle: bool = True  # when the dataset has an `oracle` split
    oracle_minutes: float = 2.0
    oracle_epochs: int = 40
    # "scratch": an LSTM trained on the oracle trials alone (trainer.py); "finetune": the
    # pretrained network fine-tuned on them (a cheaper upper bound on a busy machine).
    oracle_mode: str = "scratch"
    oracle_trials: int | None = None  # use at most this many oracle trials
    selection_seconds: float = 2.0
    selection_kind: str = "raw"  # descriptor of runtime/context_select.py
    alpha: float = 0.1
    # A checkpoint per seed ("{seed}" is replaced): a FiLM checkpoint (film_train.py) is
    # used as is; an `lstm` one (training/checkpoint.py) is grafted or trained on (stage).
    backbone: str | None = None
    jobs: int = 1  # seeds at once (one process each; pretraining uses its own thread count)


def _score(y: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    return asdict(refs.score(y, pred))


def _regime_of(ds: Dataset, regime: str, split: str) -> list[Trial]:
    surface, tool = regime.split("__")
    return ds.load(ds.select(surface=surface, tool=tool, split=split))


def _fit(rt: Runtime, parts: list[Support], mode: str, cfg: Table4Config,
         test: Support) -> tuple[dict[str, Any], Any]:
    acfg = AdaptConfig(k=len(parts), mode=mode, max_rows=cfg.max_rows)  # type: ignore[arg-type]
    res = fit_context(rt.head, combine(parts, cfg.max_rows), acfg)
    pred = rt.head.predict(test.features, res.z, res.readout)
    out = {**_score(test.y_adc, pred), "support_rmse": res.support_rmse,
           "seconds": res.seconds, "n_iter": res.n_iter}
    return out, (res, pred, acfg)


def evaluate_seed(ds: Dataset, splits: Splits, seed: int, cfg: Table4Config,
                  work: Path) -> dict[str, Any]:
    """Run every Table IV measurement for one seed; return plain numbers."""
    model, hist = _pretrained(cfg, seed, splits)
    save_film_checkpoint(work / f"film_seed{seed}.pt", model, splits, cfg.pretrain,
                         {"history": hist})
    art = work / f"artifacts_seed{seed}"
    export_artifacts(model, splits.norm, art, window=cfg.window, feature_names=splits.features,
                     source={"data_digest": splits.digest, "seed": seed, "encoding": "stream"})
    rt = Runtime(art)
    head, acfg = rt.head, AdaptConfig(k=cfg.k, max_rows=cfg.max_rows)
    val = _regime_of(ds, BASE, "val")
    val_parts = encode_each(rt, val, acfg)
    before = [head.predict(p.features, head.z0) for p in val_parts]
    val_all = combine(val_parts)
    half = max(1, len(val_parts) // 2)
    q0 = conformal_quantile(np.concatenate(
        [p.y_adc - b for p, b in zip(val_parts[:half], before[:half], strict=True)]), cfg.alpha)
    out: dict[str, Any] = {
        "seed": seed, "pretrain": hist[-1] | {"best_val_rmse_adc": min(
            h["val_rmse_adc"] for h in hist)},
        "baseline": _score(val_all.y_adc, np.concatenate(before)) | {
            "interval": q0, "coverage": coverage(
                np.concatenate([p.y_adc for p in val_parts[half:]]),
                np.concatenate(before[half:]), q0) if len(val_parts) > 1 else float("nan")},
        "regimes": {}}
    val_td = prepare(val, [f"val_{i}" for i in range(len(val))], splits.features, splits.norm)
    bank_desc = {BASE: desc(rt, ds.load(ds.select(surface=BASELINE[0], tool=BASELINE[1],
                                                   split="train")), cfg)}
    query_desc = {BASE: desc_each(rt, val, cfg)}
    rng = np.random.default_rng(seed)
    with_refs = cfg.refs_seeds is None or seed in cfg.seeds[: cfg.refs_seeds]
    for regime in [r for r in ds.regimes() if r != BASE]:
        support, test = _regime_of(ds, regime, "support"), _regime_of(ds, regime, "test")
        if len(support) < 1 or not test:
            log.warning("%s: no support/test trials, skipped", regime)
            continue
        sup_parts = encode_each(rt, support, acfg)
        test_sup = combine(encode_each(rt, test, acfg))
        order = rng.permutation(len(support))
        k = min(cfg.k, len(support))
        chosen = [sup_parts[i] for i in order[:k]]
        oracle = _regime_of(ds, regime, "oracle")
        # The benchmark has 5 support trials per regime; K > 5 in the sweep draws the extra
        # trials from the regime's labelled `oracle` split (never from its test trials).
        pool = [sup_parts[i] for i in order] + encode_each(rt, oracle, acfg)
        row: dict[str, Any] = {
            "k": k, "n_support": len(support), "n_pool": len(pool),
            "zero_shot": _score(test_sup.y_adc, head.predict(test_sup.features, head.z0)),
            "few_shot": {}, "sweep": {}}
        for mode in cfg.modes:
            few, (_, pred, mcfg) = _fit(rt, chosen, mode, cfg, test_sup)
            if k >= 2:
                q = interval_half_width(head, chosen, mcfg, cfg.alpha)
                few |= {"interval": q, "coverage": coverage(test_sup.y_adc, pred, q)}
            row["few_shot"][mode] = few
            row["sweep"][mode] = {
                str(kk): _fit(rt, pool[:kk], mode, cfg, test_sup)[0]["rmse"]
                for kk in cfg.k_sweep if kk <= len(pool)}
        row["gated"] = gated_row(rt, [support[i] for i in order[:k]], test_sup, cfg.max_rows)
        if with_refs and cfg.finetune_epochs:
            row["finetune"] = refs.finetune_row(model, [support[i] for i in order[:k]], test,
                                                val_td, splits, cfg, seed)
        if with_refs and cfg.oracle and len(oracle) >= 2:
            row["oracle"] = refs.oracle_row(model, oracle[: cfg.oracle_trials], test, splits,
                                            cfg, seed)
        out["regimes"][regime] = row
        bank_desc[regime] = desc(rt, support, cfg)
        query_desc[regime] = desc_each(rt, test, cfg)
    out["retained"] = _check_retained(rt, art, val, before, acfg)
    out["selection"] = selection(bank_desc, query_desc)
    return out


def _pretrained(cfg: Table4Config, seed: int, splits: Splits
                ) -> tuple[FiLMModel, list[dict[str, float]]]:
    """Return this seed's FiLM model: from a FiLM checkpoint, or pretrained here."""
    path = cfg.backbone.format(seed=seed) if cfg.backbone else None
    if path and torch.load(path, map_location="cpu", weights_only=True).get("arch") == ARCH:
        model, doc = load_film_checkpoint(path)
        if list(doc["features"]) != list(splits.features):
            raise ValueError(f"{path}: trained on features {doc['features']}, the benchmark "
                             f"gives {splits.features}")
        if doc["data_digest"] != splits.digest:
            log.warning("FiLM checkpoint %s was trained on other data", path)
        return model, list(doc.get("history") or [{"val_rmse_adc": float("nan")}])
    return pretrain_film(splits, replace(cfg.pretrain, seed=seed),
                         backbone=_backbone(path, splits))


def _backbone(path: str | None, splits: Splits) -> Any:
    """Load the trained LSTM to start from, checking it saw the same inputs."""
    if not path:
        return None
    from training.checkpoint import load_checkpoint

    ck = load_checkpoint(path)
    if ck.arch != "lstm" or list(ck.features) != list(splits.features):
        raise ValueError(f"{path}: need an `lstm` checkpoint trained on the features "
                         f"{splits.features}; got arch {ck.arch!r} with {ck.features}")
    if ck.data_digest != splits.digest:
        log.warning("backbone %s was trained on other data (digest %s, ours %s)",
                    path, ck.data_digest[:12], splits.digest[:12])
    return ck.model


def _check_retained(rt: Runtime, art: Path, val: list[Trial], before: list[np.ndarray],
                    acfg: AdaptConfig) -> dict[str, Any]:
    """Re-encode the baseline from scratch and demand bit-identical predictions."""
    load_spec(art)  # fails closed if any artifact byte changed
    fresh = Runtime(art)
    after = [fresh.head.predict(p.features, fresh.head.z0) for p in encode_each(fresh, val, acfg)]
    same = all(np.array_equal(a, b) for a, b in zip(after, before, strict=True))
    if not same:
        raise ForgettingError("baseline predictions changed after adaptation: a shared weight "
                              "or the baseline context was modified — this must never happen")
    y = np.concatenate([trial_arrays(t, rt.spec.feature_names)[1] for t in val])
    y = y[np.isfinite(y)]
    return _score(y, np.concatenate(after)) | {"bit_identical": same}


def _seed_job(data: str, seed: int, cfg: Table4Config, work: Path) -> dict[str, Any]:
    """One seed's measurements, from the data folder (a worker process's entry point)."""
    log.info("Table IV: seed %d", seed)
    return evaluate_seed(Dataset(data), load_splits(data), seed, cfg, work)


def _seeds(data: str, cfg: Table4Config, work: Path) -> Iterator[dict[str, Any]]:
    """Yield every seed's result as it finishes, ``cfg.jobs`` seeds at a time."""
    if cfg.jobs <= 1 or len(cfg.seeds) <= 1:
        for seed in cfg.seeds:
            yield _seed_job(data, seed, cfg, work)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, not fork: torch and ONNX Runtime threads do not survive a fork
    with ProcessPoolExecutor(max_workers=min(cfg.jobs, len(cfg.seeds)),
                             mp_context=multiprocessing.get_context("spawn"),
                             initializer=_worker_logging, initargs=(log.getEffectiveLevel(),)
                             ) as pool:
        futures = [pool.submit(_seed_job, data, seed, cfg, work) for seed in cfg.seeds]
        for fut in as_completed(futures):
            result = fut.result()
            log.info("Table IV: seed %s done", result["seed"])
            yield result


def _worker_logging(level: int) -> None:
    """A spawned worker logs its progress (pretraining epochs) like the parent."""
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(message)s")


def run_table4(data: str | Path, out: str | Path, cfg: Table4Config | None = None, *,
               command: str = "", notes: list[str] | None = None,
               work: str | Path | None = None) -> dict[str, Any]:
    """Run Table IV over cfg.seeds and write table4.json, table4.md and figures to out.

    Checkpoints and artifacts of every seed go to ``work`` (default ``out/work``): keep it
    outside a committed report folder.
    """
    from training.tables.table4_report import write_report

    cfg = cfg or Table4Config()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = Dataset(data)
    work_dir = Path(work) if work else out / "work"
    per_seed: list[dict[str, Any]] = []
    for result in _seeds(str(data), cfg, work_dir):
        per_seed = sorted([*per_seed, result], key=lambda r: int(r["seed"]))
        (out / "table4.json").write_text(json.dumps(  # partial: what a stopped run keeps
            {"config": asdict(cfg), "data_digest": ds.digest, "seeds": per_seed},
            indent=1, default=float) + "\n")
    doc = {"config": asdict(cfg), "data_digest": ds.digest, "data": str(data),
           "command": command or "run_table4(...)", "notes": list(notes or []),
           "dataset_info": {k: v for k, v in ds.doc.items() if k != "trials"},
           "seeds": per_seed}
    (out / "table4.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    write_report(doc, out)
    return doc
