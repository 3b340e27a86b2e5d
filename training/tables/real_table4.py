"""Table IV on recorded data: few-shot adaptation to every shifted condition, gate included.

Per seed: pretrain the FiLM backbone on the base condition (Table I's LSTM with FiLM
grafted as the identity at z₀), export the ONNX artifact set and, from the artifacts only
like the service, adapt to each other condition of the dataset. Each shifted condition's
trials are split once (stratified over its grid, the same for every seed) into held-out
test trials and a pool; for K ∈ ``ks`` and several support draws from the pool:

* ``zero_shot`` — the base model under z₀;
* ``affine`` — z₀'s output recalibrated by a gain and offset fitted on the support
  trials (the cheapest thing a practitioner would try);
* ``z`` and ``z+readout`` — the context (and a readout copy) fitted, always used;
* ``served`` — what the service serves after its validation-gated job (``adapt_context``,
  mode auto): the fitted context when the gate accepts it, else z₀;
* ``finetune`` — every weight trained on the support trials (first draw at the headline
  K), with the base condition's score after it (forgetting).

Support draws are spread over the condition's grid (each stop position and load level
where K allows), as a lab picks its few support trials, not K at random.

After all adaptations the base condition's predictions are recomputed from the artifacts
and must be bit-identical. Numbers are measured on real recordings.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from physics.dataset import Dataset
from runtime.adapt import (
    DEFAULT_MARGIN,
    AdaptConfig,
    Support,
    adapt_context,
    combine,
    encode_each,
    fit_context,
)
from runtime.artifacts import load_spec
from runtime.onnx_runtime import Runtime
from signals.splits import stratified_holdout
from signals.trial import Trial
from training.config import TrainConfig
from training.data import load_splits
from training.film_train import film_recipe, pretrain_film, save_film_checkpoint
from training.tables.real_refs import (
    affine_fit,
    context_ceiling,
    finetune,
    grid_cells,
    stream_rmse,
    support_draws,
)

log = logging.getLogger(__name__)
METHODS = ("zero_shot", "affine", "z", "z+readout", "served")


class ForgettingError(AssertionError):
    """The base condition's predictions changed after adapting other contexts."""


@dataclass
class RealTable4Config:
    """What a real-data Table IV run does (recorded in table4.json)."""

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    ks: tuple[int, ...] = (1, 2, 3, 5)
    k: int = 5  # the headline support size
    draws: int = 5  # support draws per K
    test_fraction: float = 0.4  # of each shifted condition's trials, held out
    pretrain: TrainConfig = field(default_factory=lambda: film_recipe(
        T=100, labels_per_window=100, max_epochs=30, windows_per_epoch=5000))
    window: int = 100
    max_rows: int = 2000
    margin: float = DEFAULT_MARGIN
    finetune_epochs: int = 15  # 0 skips the fine-tuning reference
    finetune_windows: int = 600  # windows per fine-tuning epoch
    jobs: int = 1


def _rmse(y: np.ndarray, p: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(p, np.float64) - y) ** 2)))


def _one_draw(rt: Runtime, trials: Sequence[Trial], parts: Sequence[Support], support: list[int],
              test: Support, cfg: RealTable4Config) -> dict[str, Any]:
    """Score every method for one support draw on the condition's held-out trials."""
    head = rt.head
    sup = combine([parts[i] for i in support], cfg.max_rows)
    z0_test = head.predict(test.features, head.z0)
    gain, offset = affine_fit(head.predict(sup.features, head.z0), sup.y_adc)
    out: dict[str, Any] = {"support": support, "zero_shot": _rmse(test.y_adc, z0_test),
                           "affine": _rmse(test.y_adc, gain * z0_test + offset),
                           "affine_params": [gain, offset]}
    for mode in ("z", "z+readout"):
        res = fit_context(head, sup, AdaptConfig(k=len(support), mode=mode,  # type: ignore[arg-type]
                                                 max_rows=cfg.max_rows))
        out[mode] = _rmse(test.y_adc, head.predict(test.features, res.z, res.readout))
    gated = adapt_context(rt, [trials[i] for i in support], mode="auto", margin=cfg.margin,
                          cfg=AdaptConfig(max_rows=cfg.max_rows))
    if gated.accepted:
        readout = (None if gated.readout is None
                   else (np.asarray(gated.readout[0]), gated.readout[1]))
        served = head.predict(test.features, np.asarray(gated.z), readout)
    else:
        served = z0_test
    out.update({"served": _rmse(test.y_adc, served), "decision": gated.decision,
                "mode": gated.mode, "cv": gated.validation.as_dict()})
    return out


def evaluate_seed(data: str, seed: int, cfg: RealTable4Config, work: Path) -> dict[str, Any]:
    """Run every measurement of one seed (a worker process's entry point)."""
    ds = Dataset(data)
    splits = load_splits(data)
    start = time.perf_counter()
    model, hist = pretrain_film(splits, dataclasses.replace(cfg.pretrain, seed=seed))
    pretrain_s = time.perf_counter() - start
    work.mkdir(parents=True, exist_ok=True)
    save_film_checkpoint(work / f"film_seed{seed}.pt", model, splits, cfg.pretrain,
                         {"history": hist})
    art = work / f"artifacts_seed{seed}"
    from training.export import export_artifacts

    export_artifacts(model, splits.norm, art, window=cfg.window, feature_names=splits.features,
                     schema=splits.schema, base_context=splits.context,
                     source={"data_digest": splits.digest, "seed": seed, "encoding": "stream"})
    rt = Runtime(art)
    head = rt.head
    val = ds.load(ds.select(context=splits.context, split="val"))
    val_parts = encode_each(rt, val, AdaptConfig())
    before = [head.predict(p.features, head.z0) for p in val_parts]
    y_val = np.concatenate([p.y_adc for p in val_parts])
    out: dict[str, Any] = {"seed": seed, "pretrain_seconds": pretrain_s,
                           "pretrain": hist[-1] if hist else {},
                           "base": {"rmse": _rmse(y_val, np.concatenate(before)),
                                    "n_trials": len(val)}, "conditions": {}}
    base_key = ds.schema.context_key(splits.context)
    others = [c for c in ds.contexts() if ds.schema.context_key(c) != base_key]
    for ci, ctx in enumerate(others):
        name = " ".join(f"{v}" for k, v in ctx.items() if k == ds.schema.context_labels[-1])
        trials = ds.load(ds.select(context=ctx))
        if len(trials) < 3:
            log.warning("%s: %d trials, skipped", ctx, len(trials))
            continue
        cells = grid_cells(trials)
        test_idx = stratified_holdout(cells, cfg.test_fraction, seed=ci)
        pool = [i for i in range(len(trials)) if i not in test_idx]
        parts = encode_each(rt, trials, AdaptConfig())
        test = combine([parts[i] for i in test_idx])
        row: dict[str, Any] = {"context": ctx, "n_trials": len(trials), "test": test_idx,
                               "ceiling": context_ceiling(rt, trials, parts, cfg.max_rows),
                               "zero_shot": _rmse(test.y_adc, head.predict(test.features,
                                                                           head.z0)),
                               "by_k": {}}
        for k in cfg.ks:
            row["by_k"][str(k)] = [_one_draw(rt, trials, parts, d, test, cfg)
                                   for d in support_draws(pool, k, cfg.draws, seed, ci, cells)]
        if cfg.finetune_epochs:
            first = support_draws(pool, cfg.k, 1, seed, ci, cells)[0]
            tuned = finetune(model, [trials[i] for i in first], splits, cfg.pretrain,
                             epochs=cfg.finetune_epochs, windows=cfg.finetune_windows,
                             seed=seed)
            row["finetune"] = {"support": first,
                               "rmse": stream_rmse(tuned, [trials[i] for i in test_idx],
                                                    splits),
                               "base_rmse_after": stream_rmse(tuned, val, splits)}
        log.info("seed %d %s: z₀ %.2f, served %.2f (K=%d)", seed, name, row["zero_shot"],
                 float(np.mean([d["served"] for d in row["by_k"][str(cfg.k)]])), cfg.k)
        out["conditions"][ds.schema.context_key(ctx)] = row
    out["retained"] = _retained(art, val, before)
    return out


def _retained(art: Path, val: Sequence[Trial], before: Sequence[np.ndarray]) -> dict[str, Any]:
    """Re-encode the base condition from the artifacts; demand bit-identical predictions."""
    load_spec(art)  # fails closed if any artifact byte changed
    fresh = Runtime(art)
    after = [fresh.head.predict(p.features, fresh.head.z0)
             for p in encode_each(fresh, val, AdaptConfig())]
    same = all(np.array_equal(a, b) for a, b in zip(after, before, strict=True))
    if not same:
        raise ForgettingError("base-condition predictions changed after adaptation: a shared "
                              "weight or the baseline context was modified")
    return {"bit_identical": same}


def run_real_table4(data: str | Path, out: str | Path, cfg: RealTable4Config, *,
                    command: str = "", work: str | Path | None = None) -> dict[str, Any]:
    """Run Table IV on a recorded dataset and write table4.json, table4.md and figures."""
    from training.tables.real_report4 import write_table4
    from training.tables.table4 import _worker_logging

    data, out = Path(data), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = Dataset(data)
    # Checkpoints and ONNX artifacts stay out of the (committed) report folder.
    work_dir = Path(work) if work else Path("runs") / f"table4-{ds.digest[:12]}"
    start = time.perf_counter()
    seeds: list[dict[str, Any]] = []
    if cfg.jobs <= 1:
        seeds = [evaluate_seed(str(data), s, cfg, work_dir) for s in cfg.seeds]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=cfg.jobs,
                                 mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_worker_logging,
                                 initargs=(log.getEffectiveLevel(),)) as pool:
            seeds = list(pool.map(evaluate_seed, [str(data)] * len(cfg.seeds), cfg.seeds,
                                  [cfg] * len(cfg.seeds), [work_dir] * len(cfg.seeds)))
    doc = {"table": "4", "kind": "real", "command": command, "data": str(data),
           "data_digest": ds.digest, "schema": ds.schema.to_dict(),
           "config": dataclasses.asdict(cfg), "seeds": seeds,
           "wall_seconds": time.perf_counter() - start}
    (out / "table4.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    write_table4(doc, out)
    return doc


def add_ceilings(data: str | Path, table: str | Path, work: str | Path | None = None
                 ) -> dict[str, Any]:
    """Add the context ceiling to every seed and condition of a finished table4.json.

    Recomputed from each seed's exported artifacts (``work``, default the run's ``runs/``
    folder), without retraining; the report is rewritten.
    """
    from training.tables.real_report4 import write_table4

    table = Path(table)
    doc: dict[str, Any] = json.loads((table / "table4.json").read_text())
    ds = Dataset(data)
    if doc["data_digest"] != ds.digest:
        raise ValueError(f"{table}: made on data {doc['data_digest'][:12]}, {data} is "
                         f"{ds.digest[:12]}")
    work_dir = Path(work) if work else Path("runs") / f"table4-{ds.digest[:12]}"
    max_rows = int(doc["config"]["max_rows"])
    for seed in doc["seeds"]:
        rt = Runtime(work_dir / f"artifacts_seed{seed['seed']}")
        for key, row in seed["conditions"].items():
            trials = ds.load(ds.select(context=row["context"]))
            row["ceiling"] = context_ceiling(rt, trials, encode_each(rt, trials, AdaptConfig()),
                                             max_rows)
            log.info("seed %s %s: ceiling %s", seed["seed"], key, row["ceiling"])
    (table / "table4.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    write_table4(doc, table)
    return doc


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(prog="python -m training.tables.real_table4",
                                 description="Add the context ceiling to a finished real-data "
                                             "Table IV and rewrite its report.")
    ap.add_argument("--data", required=True)
    ap.add_argument("--table", required=True)
    ap.add_argument("--work")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    add_ceilings(args.data, args.table, args.work)
