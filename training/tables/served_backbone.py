"""The served backbone against Table I: the FiLM LSTM under z₀, trained like Table I's LSTM.

The server hosts the FiLM model (``training/film_train.py``), not the plain LSTM of
Table I. This trains it with the same recipe, the same per-run cap and the same seeds
on the same data, scores it streamed under z₀ on the same validation trials (pooled,
like Table I), and compares it with the LSTM row of a Table I run (``table1.json``),
per trial with a Wilcoxon signed-rank test.

    python -m training.tables.served_backbone --data DIR --table1 DIR/table1.json \
        --seeds 5 --jobs 2 --minutes-per-run 5 --out docs/results/training/paper
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from training.metrics import wilcoxon_p
from training.tables.runs import summarise


def _one(data: str, seed: int, minutes: float | None, warm: bool = False,
         lstm_minutes: float | None = None, stage: str = "graft",
         checkpoint: str | None = None) -> dict[str, Any]:
    """Train (or load) and score one seed (runs in a worker process).

    ``warm``: first train Table I's LSTM (same recipe, cap and seed), then the FiLM model
    from it (the LSTM is its backbone; z₀ = 0 starts near identity), each with the cap;
    ``lstm_minutes`` caps the LSTM stage instead (equal compute: the two caps add up to
    Table I's). ``stage="graft"``: Table I's LSTM with identity FiLM grafted on (one cap).
    ``checkpoint``: score this FiLM checkpoint (e.g. a Table IV run's) instead of training.
    """
    from training import formulations as fm
    from training.data import load_splits
    from training.film_train import STAGE_INIT, film_recipe, load_film_checkpoint, pretrain_film

    splits = load_splits(data)
    # a warm start is the joint stage run from a trained LSTM (a graft would add nothing)
    cfg = film_recipe(seed=seed, max_minutes=minutes,
                      init_from=STAGE_INIT["joint" if warm else stage])
    t0 = time.perf_counter()
    backbone, lstm_rmse = None, None
    if checkpoint:
        model, ck = load_film_checkpoint(checkpoint)
        if ck["data_digest"] != splits.digest:
            raise ValueError(f"{checkpoint} was trained on other data than {data}")
        history, train_cfg = ck.get("history") or [], ck.get("train_config", {})
    else:
        if warm:
            from dataclasses import replace

            from training.tables.runs import run_one
            from training.trainer import backbone_recipe

            rec, _, res = run_one(splits, replace(backbone_recipe(cfg), max_minutes=(
                minutes if lstm_minutes is None else lstm_minutes)), eval_stride=1)
            backbone, lstm_rmse = res.model, rec["rmse"]
        model, history = pretrain_film(splits, cfg, backbone=backbone)
        train_cfg = dict(vars(cfg))
    seconds = time.perf_counter() - t0
    preds = fm.predict_stream(model, splits.val)
    # the backbone alone (its own head, no FiLM): how far z₀'s modulation is from identity
    plain = fm.predict_stream(model.backbone, splits.val)
    std = splits.norm.y_std
    errs = [(p.y_norm - tr.y[p.t]).astype(np.float64) * std
            for p, tr in zip(preds, splits.val, strict=True)]
    pooled = np.concatenate(errs)
    labels = np.concatenate([tr.y[p.t].astype(np.float64) * std + splits.norm.y_mean
                             for p, tr in zip(preds, splits.val, strict=True)])
    rmse = float(np.sqrt(np.mean(pooled ** 2)))
    gap = max(float(np.max(np.abs(p.y_norm.astype(np.float64) - q.y_norm))) * std
              for p, q in zip(preds, plain, strict=True))
    best = (int(np.argmin([h["val_mse"] for h in history])) + 1) if history else 0
    return {"seed": seed, "rmse": rmse, "nrmse": rmse / float(np.std(labels)),
            "per_trial_rmse": [float(np.sqrt(np.mean(e ** 2))) for e in errs],
            "epochs": len(history), "best_epoch": best, "train_seconds": seconds,
            "config": train_cfg, "checkpoint": checkpoint,
            "warm_start": warm, "lstm_minutes": lstm_minutes if warm else None,
            "lstm_rmse_same_seed": lstm_rmse, "max_abs_vs_backbone_adc": gap}


def run(data: Path, table1: Path, seeds: int, jobs: int, minutes: float | None,
        warm: bool = False, lstm_minutes: float | None = None, stage: str = "graft",
        checkpoints: str | None = None) -> dict[str, Any]:
    """Train the seeds (``jobs`` at a time) and compare with Table I's LSTM row.

    ``checkpoints``: a FiLM checkpoint path per seed ("{seed}" is replaced) to score
    instead of training.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    t1 = json.loads(table1.read_text())
    lstm = t1["rows"]["lstm"]
    paths = [checkpoints.format(seed=s) if checkpoints else None for s in range(seeds)]
    with ProcessPoolExecutor(max_workers=jobs,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(_one, [str(data)] * seeds, range(seeds), [minutes] * seeds,
                             [warm] * seeds, [lstm_minutes] * seeds, [stage] * seeds, paths))
    per_trial = list(np.mean([r["per_trial_rmse"] for r in runs], axis=0))
    stage = _stage(runs[0]["config"])
    if checkpoints:
        minutes = runs[0]["config"].get("max_minutes")
    return {"data": str(data), "table1": str(table1), "data_digest": t1.get("data_digest"),
            "film": {**summarise(runs, ("rmse", "nrmse")), "runs": runs,
                     "per_trial_rmse_mean": per_trial},
            "lstm": {"rmse": lstm["rmse"], "nrmse": lstm.get("nrmse"),
                     "n_seeds": lstm["n_seeds"],
                     "runs": [{k: r.get(k) for k in ("seed", "rmse", "epochs", "best_epoch")}
                              for r in lstm.get("runs", [])]},
            "p": wilcoxon_p(per_trial, lstm["per_trial_rmse_mean"]),
            "max_trial_diff_adc": float(np.max(np.abs(
                np.subtract(per_trial, lstm["per_trial_rmse_mean"])))),
            "recipe_cap_minutes": minutes, "warm_start": warm,
            "lstm_minutes": lstm_minutes if warm else None, "stage": stage,
            "checkpoints": checkpoints}


def _stage(config: dict[str, Any]) -> str:
    """Return a run's stage name: from ``init_from``, or an older config's ``stage``."""
    from training.film_train import STAGE_INIT

    if "init_from" in config:
        return {init: stage for stage, init in STAGE_INIT.items()}[config["init_from"]]
    return str(config.get("stage", "joint"))


def _warm_line(doc: dict[str, Any]) -> str:
    if doc.get("stage") == "graft":
        return (" **Graft:** each seed trains Table I's LSTM (same recipe, cap and seed) "
                "and grafts FiLM that is the identity at z₀ on it (`training/film.py` "
                "`graft_film`): one cap, Table I's compute."
                + (f" Scored from the checkpoints `{doc['checkpoints']}`."
                   if doc.get("checkpoints") else ""))
    if not doc.get("warm_start"):
        return ""
    cap, lstm = doc["recipe_cap_minutes"], doc.get("lstm_minutes")
    if lstm is None:
        return (" **Warm start:** each seed first trains Table I's LSTM (same recipe, cap "
                "and seed), then the FiLM model from it with the cap again (twice the "
                "compute of a Table I run).")
    return (f" **Warm start:** each seed first trains Table I's LSTM (same recipe and "
            f"seed) for {lstm:g} CPU minutes, then the FiLM model from it for {cap:g} "
            f"({lstm + cap:g} in all; a Table I run has one cap).")


#: Per-trial agreement (ADC) below which the two rows are the same models, and a signed-rank
#: test would only rank float rounding.
SAME_MODELS_ADC = 0.01


def _per_trial_line(doc: dict[str, Any]) -> str:
    diff = doc.get("max_trial_diff_adc")
    if diff is not None and diff < SAME_MODELS_ADC:
        return (f"Per validation trial the two rows agree to within {diff:.1g} ADC: the "
                "same models (no test on rounding differences).")
    return (f"Per validation trial (RMSE averaged over seeds), Wilcoxon signed-rank p = "
            f"{doc['p']:.3g}.")


def _per_seed(doc: dict[str, Any]) -> list[str]:
    """Seed by seed: Table I's LSTM run against the served model (when Table I has runs)."""
    t1 = {r["seed"]: r for r in doc["lstm"].get("runs", [])}
    rows = [(r, t1[r["seed"]]) for r in doc["film"]["runs"] if r["seed"] in t1]
    if not rows:
        return []
    return ["", "| seed | Table I LSTM: RMSE (epochs, best) | served: RMSE (epochs, best) |",
            "|---|---|---|",
            *(f"| {r['seed']} | {t['rmse']:.2f} ({t['epochs']}, {t['best_epoch']}) | "
              f"{r['rmse']:.2f} ({r['epochs']}, {r['best_epoch']}) |" for r, t in rows)]


def markdown(doc: dict[str, Any], command: str) -> str:
    """Return the report."""
    f, m = doc["film"], doc["lstm"]
    same = doc.get("max_trial_diff_adc", float("inf")) < SAME_MODELS_ADC
    ok = f["rmse"]["mean"] <= m["rmse"]["mean"] or same
    lstm_nrmse = f"{m['nrmse']['mean']:.3f}" if m.get("nrmse") else "–"
    return "\n".join([
        "# The served backbone against Table I's LSTM",
        "",
        "> **Simulated data.** Measured on the tipforce simulator's benchmark.",
        "",
        f"Command: `{command}`",
        "",
        f"Data: `{doc['data']}` (digest `{str(doc['data_digest'])[:12]}`); Table I: "
        f"`{doc['table1']}`. The FiLM LSTM (the model `tipforce serve` hosts) is trained "
        "with Table I's recipe and per-run cap "
        f"({doc['recipe_cap_minutes']} CPU minutes per thread), scored streamed under z₀ "
        "on the same validation trials, pooled."
        + _warm_line(doc),
        "",
        "| model | seeds | RMSE (ADC) | nRMSE |",
        "|---|---|---|---|",
        f"| LSTM (Table I) | {m['n_seeds']} | {m['rmse']['mean']:.2f} ± {m['rmse']['std']:.2f} "
        f"| {lstm_nrmse} |",
        f"| FiLM LSTM, z₀ (served) | {f['n_seeds']} | {f['rmse']['mean']:.2f} ± "
        f"{f['rmse']['std']:.2f} | {f['nrmse']['mean']:.3f} |",
        "",
        _per_trial_line(doc) + " Served backbone at most the Table I LSTM's RMSE: "
        f"**{'yes' if ok else 'no'}**.",
        "",
        "Epochs reached (FiLM): " + ", ".join(f"seed {r['seed']}: {r['epochs']}"
                                            for r in f["runs"]) + ".",
        *_per_seed(doc),
        "",
        "Largest difference between the served model under z₀ and its own backbone with "
        "its head alone (no FiLM), over every validation sample: " + ", ".join(
            f"seed {r['seed']}: {r['max_abs_vs_backbone_adc']:.2g}" for r in f["runs"])
        + " ADC.",
        *([("Same seed, the LSTM it started from → FiLM: " + ", ".join(
            f"seed {r['seed']}: {r['lstm_rmse_same_seed']:.2f} → {r['rmse']:.2f}"
            for r in f["runs"]) + " ADC.")] if doc.get("warm_start") else []),
        ""])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--table1", type=Path, required=True)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--minutes-per-run", type=float, default=None)
    ap.add_argument("--warm-start", action="store_true",
                    help="train Table I's LSTM first and the FiLM model from it (joint stage)")
    ap.add_argument("--lstm-minutes", type=float, default=None,
                    help="with --warm-start: the LSTM stage's cap (default: the run's cap)")
    ap.add_argument("--stage", choices=("joint", "graft"), default="graft",
                    help="FiLM pretraining stage (training/film_train.py)")
    ap.add_argument("--checkpoints",
                    help="score these FiLM checkpoints ({seed} is replaced) instead of training")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    command = "python -m training.tables.served_backbone " + " ".join(
        shlex.quote(a) for a in sys.argv[1:])
    doc = run(args.data, args.table1, args.seeds, args.jobs, args.minutes_per_run,
              args.warm_start, args.lstm_minutes, args.stage, args.checkpoints)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "served_backbone.json").write_text(json.dumps(doc, indent=1) + "\n")
    md = markdown(doc, command)
    (args.out / "served_backbone.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
